"""Give parser checkpoints written before the program prior their training examples (docs/parser.md).

    python scripts/add_exemplars.py checkpoints/mini [checkpoints/mini/seed1 ...] [--dataset data/mini]

Since the program prior (:class:`nsman.models.components.exemplars.ExemplarPrior`), the ``parser`` stage
writes the abstract query and program of each of its supervised records into its checkpoint
(``module.exemplars``), and ``parser_manip`` adds its pairs and replayed questions. A checkpoint from
before has none, and decodes without the prior. This rebuilds the same records from each checkpoint's
own stored data-module config (``parser.ckpt``: the parser stage's sample; ``reinforce.ckpt``: its
parser's, the same; ``parser_manip.ckpt``: those plus its pairs and replayed questions), with the
dataset at ``--dataset`` (the stored path may be another checkout's), and writes them into the
checkpoint in place (weights untouched). A checkpoint that already has examples is left as it is.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from nsman.checkpoint import CONFIG_KEY, read_checkpoint  # noqa: E402
from nsman.models.lit_parser import exemplars_of  # noqa: E402


def records_of(dm_cfg: dict, dataset: str) -> list[dict]:
    """The training records the data module of a stored config gives (its ``dataset_dir`` replaced)."""
    from hydra.utils import instantiate
    from omegaconf import OmegaConf

    dm = instantiate(OmegaConf.create({**dm_cfg, "dataset_dir": dataset}))
    dm.setup("fit")
    return list(dm.train_records)


def _parser_cfg(cfg: dict) -> dict:
    mod = cfg["module"]
    return mod["parser_module"] if "parser_module" in mod else mod


def _write(path: Path, ckpt: dict, exemplars: list[list[str]]) -> None:
    cfg = ckpt[CONFIG_KEY]
    _parser_cfg(cfg)["exemplars"] = exemplars
    hp = ckpt.get("hyper_parameters")
    if isinstance(hp, dict) and "in_vocab" in hp:  # the parser stage's own hyper-parameters
        hp["exemplars"] = exemplars
    tmp = path.with_suffix(".ckpt.tmp")
    torch.save(ckpt, tmp)
    tmp.replace(path)


def add(ckpt_dir: Path, dataset: str) -> None:
    parser_path = ckpt_dir / "parser.ckpt"
    if not parser_path.exists():
        raise SystemExit(f"{parser_path}: no parser checkpoint (train it: python train.py stage=parser)")
    parser = read_checkpoint(parser_path)
    base = _parser_cfg(parser[CONFIG_KEY]).get("exemplars")
    if not base:
        base = exemplars_of(records_of(parser[CONFIG_KEY]["datamodule"], dataset))
        _write(parser_path, parser, base)
        print(f"{parser_path}: {len(base)} examples")
    else:
        print(f"{parser_path}: has {len(base)} examples, left as it is")
    for name, extra in (("reinforce.ckpt", False), ("parser_manip.ckpt", True)):
        path = ckpt_dir / name
        if not path.exists():
            continue
        ckpt = read_checkpoint(path)
        if _parser_cfg(ckpt[CONFIG_KEY]).get("exemplars"):
            print(f"{path}: has examples, left as it is")
            continue
        ex = exemplars_of(records_of(ckpt[CONFIG_KEY]["datamodule"], dataset), base) if extra else base
        _write(path, ckpt, ex)
        print(f"{path}: {len(ex)} examples")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("ckpt_dirs", nargs="+", type=Path)
    ap.add_argument("--dataset", default="data/mini", help="the dataset the checkpoints were trained on")
    a = ap.parse_args(argv)
    for d in a.ckpt_dirs:
        add(d, a.dataset)


if __name__ == "__main__":
    main()
