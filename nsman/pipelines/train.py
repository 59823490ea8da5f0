"""Train one curriculum stage from a composed Hydra config.

The stage config provides ``module`` and ``datamodule`` (instantiated with Hydra), the trainer,
loggers and callbacks come from their config groups. After fitting, the stage's self-describing
checkpoint (weights + resolved config) is written to ``<paths.ckpt_dir>/<stage_name>.ckpt``, the
path later stages name in their config (``init_from`` or a stage-specific ``*_ckpt`` key).
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path

import lightning.pytorch as pl
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

log = logging.getLogger(__name__)


def _instantiate_group(cfg: DictConfig | None) -> list:
    if not cfg:
        return []
    return [instantiate(c) for c in cfg.values() if c is not None and "_target_" in c]


def run(cfg: DictConfig) -> dict:
    """Fit the stage; returns the final metrics and the checkpoint path.

    A missing or malformed input (checkpoint of an earlier stage, feature cache, scene file) ends the run
    with one line naming it and the command that makes it, and exit code 2.
    """
    from nsman.models.base import user_input_errors

    try:
        return _run(cfg)
    except user_input_errors() as e:
        print(f"error: {e}", file=sys.stderr)
        raise SystemExit(2) from None


def _run(cfg: DictConfig) -> dict:
    pl.seed_everything(cfg.seed, workers=True)
    resolved = OmegaConf.to_container(cfg, resolve=True)
    datamodule = instantiate(cfg.datamodule)
    module = instantiate(cfg.module)
    if hasattr(module, "attach_run_config"):
        module.attach_run_config(resolved)
    if cfg.get("init_from"):
        from nsman.models.base import load_weights_into

        load_weights_into(module, cfg.init_from)
        log.info("initialised %s from %s", cfg.stage_name, cfg.init_from)
    trainer: pl.Trainer = instantiate(
        cfg.trainer, logger=_instantiate_group(cfg.get("logger")) or False, callbacks=_instantiate_group(cfg.get("callbacks"))
    )
    trainer.fit(module, datamodule=datamodule, ckpt_path=cfg.get("ckpt_path"))
    metrics = {k: float(v) for k, v in trainer.callback_metrics.items()}
    out = {"metrics": metrics}
    if not trainer.fast_dev_run:
        ckpt = Path(cfg.paths.ckpt_dir) / f"{cfg.stage_name}.ckpt"
        ckpt.parent.mkdir(parents=True, exist_ok=True)
        tmp = ckpt.with_suffix(".ckpt.tmp")
        trainer.save_checkpoint(tmp)
        tmp.replace(ckpt)
        out["checkpoint"] = str(ckpt)
        log.info("stage %s checkpoint: %s", cfg.stage_name, ckpt)
        print(f"checkpoint: {ckpt}")
    if metrics:
        print("final metrics: " + ", ".join(f"{k}={v:.4f}" for k, v in sorted(metrics.items())))
    return out
