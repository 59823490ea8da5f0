"""Compose the project's Hydra configs for tests, on temporary paths (DESIGN.md convention 8)."""

from __future__ import annotations

from pathlib import Path

from hydra import compose, initialize_config_dir
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, open_dict

ROOT = Path(__file__).resolve().parents[1]


def compose_config(name: str, root: Path, *overrides: str, dataset: Path | None = None,
                   output_dir: Path | None = None, config_dir: Path | None = None,
                   keep_hydra: bool = False) -> DictConfig:
    """``configs/<name>.yaml`` with ``overrides``, its paths under ``root`` (outputs in ``root/out``).

    For ``train`` the logger is CSV and progress bars are off unless the overrides say otherwise.
    ``config_dir`` composes another config tree (default: the project's ``configs/``); ``keep_hydra``
    keeps the ``hydra`` node (its run directory, the chosen option of every group).
    """
    extra = []
    if name == "train":
        extra = ["callbacks.progress=null"] + ([] if any(o.startswith("logger=") for o in overrides) else ["logger=csv"])
    with initialize_config_dir(str(config_dir or ROOT / "configs"), version_base="1.3"):
        cfg = compose(name, overrides=[*extra, *overrides], return_hydra_config=True)
    HydraConfig.instance().set_config(cfg)
    with open_dict(cfg):
        if "paths" in cfg:
            cfg.paths.root_dir = str(root)
            cfg.paths.output_dir = str(output_dir or Path(root) / "out")
            if dataset is not None:
                cfg.paths.dataset_dir = str(dataset)
        if name == "train":
            cfg.trainer.enable_progress_bar = False
        if not keep_hydra:
            del cfg["hydra"]
    return cfg
