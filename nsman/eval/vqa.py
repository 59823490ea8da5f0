"""``python eval.py data=mini split=val|gen_test`` (task ``vqa``, eval.yaml's default): the whole NS-MAN model.

(With ``model=san|rn|film|nsvqa`` the same task scores that baseline instead: :mod:`nsman.eval.baselines`.)

Full neural pipeline: every question is parsed (tagger -> seq2seq -> binder) and its program runs on
the NeuralBackend over the split's cached detections (:class:`nsman.models.nsman.NSMAN`); REF /
Grasp answers are object ids, and a detection's id is the ground-truth id it was matched to
(``detection_scene``), so they compare with the gold answer directly. Printed (Markdown):

- ``split=val``: Table 2 (Count, Exist, Compare Number, Compare Attribute, Query, REF, Overall) for
  the full pipeline and, below it, the same parsed programs on ground-truth scenes ("GT perception");
- ``split=gen_test``: also Table 4 (held-out category, colour, material, open, Overall) with the two
  ablations "GT perception" (SymbolicBackend on the GT scene graphs, parsed programs) and
  "GT perception + GT tags" (the record's tags instead of the tagger's), scored by
  :func:`nsman.eval.parser.score` (the parser evaluation's own code).

Also the tagger's entity F1 on the split's questions (``tagger_f1``, %: the decoding the pipeline ran).

Returns the numbers as a dict.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig

from nsman.checkpoint import ConfigError, MissingInput, load_module, require_file
from nsman.data.features import feature_cache_path, load_feature_cache
from nsman.dsl.backends.symbolic import SymbolicBackend
from nsman.eval.parser import _table, make_parser, parser_name, run_parsed, score
from nsman.eval.question_types import TABLE2_COLUMNS, TABLE4_COLUMNS, tally
from nsman.models.components.tags import EntityF1
from nsman.models.lit_grounders import LitGrounders
from nsman.models.neural_backend import NeuralBackend
from nsman.models.nsman import NSMAN
from nsman.models.parser import Parser
from nsman.scene.dataset import load_questions, load_scenes

VQA_CONFIG = Path(__file__).resolve().parents[2] / "configs" / "task" / "vqa.yaml"

TRAIN_HINT = {
    "tagger_ckpt": "python train.py stage=tagger",
    "parser_ckpt": "python train.py stage=reinforce (or task.parser_ckpt=<ckpt_dir>/parser.ckpt for the supervised parser)",
    "grounders_ckpt": "python train.py stage=grounders",
}


def need(path: str, key: str, data_name: str) -> str:
    return require_file(path, key, f"train it first: {TRAIN_HINT[key]} data={data_name}")


def eval_beam(default: int | None = None) -> int:
    """The beam width ``eval.py`` decodes with (``configs/task/vqa.yaml``'s ``task.n_best``); ``default`` where
    the repository's configs are not at hand (an installed package), else that is a MissingInput."""
    if not VQA_CONFIG.is_file():
        if default is None:
            raise MissingInput(f"{VQA_CONFIG} does not exist; run from a checkout of the repository")
        return int(default)
    from omegaconf import OmegaConf

    return int(OmegaConf.load(VQA_CONFIG).task.n_best)


def neural_model(grounders_ckpt, dataset_dir, split: str, data_name: str, make_parser, n_best: int = 1,
                 encoder: str | None = None, segmentation: str | None = None, use_floor: bool = True,
                 relax_unique: bool = True, unseen: str = "snap", readings: int = 3) -> tuple[NSMAN, str]:
    """(NSMAN over the NeuralBackend on ``split``'s feature cache, the cache's name ``<encoder>-<segmentation>``):
    the grounders of ``grounders_ckpt`` on the features they were trained on (unless ``encoder`` /
    ``segmentation``), the parser ``make_parser()`` builds (called once both files are found). A missing file
    is a MissingInput naming it and the command that makes it."""
    grounders = load_module(need(grounders_ckpt, "grounders_ckpt", data_name), expect=LitGrounders,
                            make=f"task.grounders_ckpt names the grounders stage's checkpoint ({TRAIN_HINT['grounders_ckpt']})")
    encoder, segmentation = grounders.feature_source(encoder, segmentation)
    path = feature_cache_path(dataset_dir, encoder, segmentation, split)
    require_file(path, None, f"extract it first: python scripts/extract_features.py "
                 f"data={data_name} encoder={encoder} segmentation={segmentation}")
    cache = load_feature_cache(path)
    try:
        backend = NeuralBackend(grounders.model, cache.scenes, use_floor=use_floor, relax_unique=relax_unique,
                                unseen=unseen, readings=readings)
    except ValueError as e:  # task.unseen / task.readings out of range: one line naming the setting
        raise ConfigError(f"task.{e}") from None
    return NSMAN(make_parser(), backend, cache.scenes, n_best=n_best), f"{encoder}-{segmentation}"


def build_model(cfg: DictConfig, split: str):
    """(NSMAN over the split's feature cache, the cache's name) from the checkpoints named in ``task``."""
    t, data = cfg.task, cfg.data.name
    return neural_model(
        t.grounders_ckpt, cfg.paths.dataset_dir, split, data,
        lambda: make_parser(cfg, lambda: Parser.from_checkpoints(need(t.tagger_ckpt, "tagger_ckpt", data),
                                                                 need(t.parser_ckpt, "parser_ckpt", data),
                                                                 tag_cache=bool(t.get("tag_cache", True)))),
        n_best=int(t.get("n_best", 1)), encoder=t.get("encoder"), segmentation=t.get("segmentation"),
        use_floor=bool(t.get("use_floor", True)), relax_unique=bool(t.get("relax_unique", True)),
        unseen=str(t.get("unseen", "snap")), readings=int(t.get("readings", 3)))


def run(cfg: DictConfig) -> dict[str, Any]:
    if cfg.get("model") is not None:  # eval.py task=vqa model=san|rn|film|nsvqa: a baseline's rows
        from nsman.eval.baselines import run_model

        return run_model(cfg)
    torch.set_num_threads(int(cfg.task.get("num_threads", 1)))
    split, data = cfg.split, cfg.data.name
    model, feats_name = build_model(cfg, split)  # a missing / wrong checkpoint: one line (pipelines.evaluate.run)
    records = load_questions(cfg.paths.dataset_dir, split)
    if cfg.task.get("n_questions"):
        records = records[: int(cfg.task.n_questions)]
    words = [r["words"] for r in records]

    t0 = time.perf_counter()
    parsed = model.parse_batch(words)
    t_parse = time.perf_counter() - t0
    tag_f1 = EntityF1()
    tag_f1.update([list(p.tags) for p in parsed], [r["tags"] for r in records])
    t0 = time.perf_counter()
    correct, failed = run_parsed(model, records, parsed)  # execution-guided, the split's cached detections
    t_exec = time.perf_counter() - t0
    main = tally(records, correct)

    gt_scenes = load_scenes(cfg.paths.dataset_dir, split, {r["scene_id"] for r in records})
    gt_model = model.with_backend(SymbolicBackend.default())  # GT perception: parsed programs on GT scene graphs
    gt = score(records, parsed, gt_scenes, gt_model)
    out: dict[str, Any] = {"split": split, "n": len(records), "table2": main["table2"], "failed": failed,
                           "gt_perception": {"table2": gt["table2"], "table4": gt["table4"]},
                           "tagger_f1": round(100.0 * float(tag_f1.compute()), 2),
                           "parse_seconds": t_parse, "execute_seconds": t_exec}
    rows2 = [("NS-MAN (full neural)", main["table2"]), ("GT perception", gt["table2"])]
    gt_tags = None
    if split == "gen_test" or cfg.task.get("gt_tags_ablation", False):
        greedy = model.with_backend(SymbolicBackend.default(), n_best=1)  # GT tags: greedy decoding, as in eval task=parser
        gt_tags = score(records, greedy.parse_batch(words, tags=[r["tags"] for r in records]), gt_scenes, greedy)
        rows2.append(("GT perception + GT tags", gt_tags["table2"]))
        out["gt_perception_gt_tags"] = {"table2": gt_tags["table2"], "table4": gt_tags["table4"]}

    print(f"\n## NS-MAN on {data}/{split} ({len(records)} questions; {feats_name} detections, "
          f"parser {parser_name(cfg)})\n")
    print(_table("Table 2 (accuracy %)", rows2, (*TABLE2_COLUMNS, "Overall")))
    print(f"\nfull pipeline: no answer (parse or execution failure) for {failed} of {len(records)}; "
          f"tagger entity F1 {out['tagger_f1']:.2f}%; parse {t_parse:.1f} s, execute {t_exec:.1f} s")
    if split == "gen_test":
        out["table4"] = main["table4"]
        rows4 = [("NS-MAN (full neural)", main["table4"]), ("GT perception", gt["table4"]),
                 ("GT perception + GT tags", gt_tags["table4"])]
        print()
        print(_table("Table 4 (accuracy %)", rows4, (*TABLE4_COLUMNS, "Overall")))
    if cfg.task.get("out_json"):
        write_json(cfg.task.out_json, {**out, "data": data, "seed": int(cfg.get("seed", 0)),
                                       "checkpoints": {k: str(cfg.task[k]) for k in TRAIN_HINT}})
    return out


def write_json(path: str | Path, numbers: dict) -> None:
    """The numbers an evaluation returned, as JSON (NaN as null), written atomically."""
    import json
    import math

    from nsman.scene.io import atomic_write_text

    def clean(v):
        if isinstance(v, float) and math.isnan(v):
            return None
        if isinstance(v, dict):
            return {str(k): clean(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [clean(x) for x in v]
        return v

    atomic_write_text(path, json.dumps(clean(numbers), indent=2) + "\n")
