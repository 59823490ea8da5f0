"""Train a curriculum stage, or an experiment's stages one after another, from a composed Hydra config.

One stage (``python train.py stage=<name>``): the stage config (``configs/stage/<name>.yaml``) picks the
``model`` (``configs/model/``) and the ``datamodule`` (``configs/datamodule/``), both instantiated with
Hydra; the trainer, loggers and callbacks come from their config groups. After fitting, the stage's
self-describing checkpoint (weights + resolved config, :func:`saved_config`) is written to
``<paths.ckpt_dir>/<stage_name>.ckpt``, the path later stages name in their config (``init_from`` or a
``model.*_ckpt`` key).

An experiment (``python train.py experiment=<row>``, ``configs/experiment/``) sets ``stages``: the stage
names in order, each with the values it sets over that stage's config. :func:`run` composes
``train.yaml`` once per stage (``stage=<name>`` + the run's command line), merges those values, and
trains it as above. A stage is skipped when its checkpoint exists and was trained with the same
settings (model, datamodule, trainer, seed; paths aside) on the same dataset (its ``manifest.json``'s
sha256, stored in the checkpoint's config; a checkpoint from before that is taken as is), unless
``rerun=true`` or it reads the checkpoint of a stage this run trained; a checkpoint trained with other
settings stops the run, one trained on a regenerated dataset trains again.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path
from typing import Any

import lightning.pytorch as pl
from hydra.utils import get_class, instantiate
from omegaconf import DictConfig, OmegaConf, open_dict

log = logging.getLogger(__name__)

CONFIG_DIR = Path(__file__).resolve().parents[2] / "configs"  # where train.py's @hydra.main reads them
COMPARED = ("module", "datamodule", "trainer", "seed")  # the settings a checkpoint must share to be reused
DATASET_KEY = "dataset_sha256"  # the stored config's dataset identity (nsman.world.dataset.dataset_id)


def _instantiate_group(cfg: DictConfig | None) -> list:
    if not cfg:
        return []
    return [instantiate(c) for c in cfg.values() if c is not None and "_target_" in c]


def run(cfg: DictConfig) -> dict:
    """Fit the stage (or every stage of ``cfg.stages``); returns the final metrics and the checkpoint path
    (for an experiment: ``{"stages": {name: that, or {"checkpoint": path, "skipped": True}}}``).

    A missing or malformed input (checkpoint of an earlier stage, feature cache, scene file) ends the run
    with one line naming it and the command that makes it, and exit code 2.
    """
    from nsman.checkpoint import exit_on_input_error

    with exit_on_input_error():  # an InputError, or one Hydra's instantiate wrapped: one line, exit 2
        check_override_types(cfg)
        return _run_stages(cfg) if cfg.get("stages") else _run(cfg)


def saved_config(cfg: DictConfig) -> dict[str, Any]:
    """The resolved run config a checkpoint stores; the model's config under ``module``, the key
    :func:`nsman.checkpoint.load_module` instantiates (and the name every checkpoint has used)."""
    resolved = OmegaConf.to_container(cfg, resolve=True)
    resolved["module"] = resolved.pop("model")
    dataset_dir = (resolved.get("paths") or {}).get("dataset_dir")
    if dataset_dir:  # the data it trains on (train.py's experiments redo a stage when it changed)
        from nsman.world.dataset import dataset_id

        resolved[DATASET_KEY] = dataset_id(dataset_dir)
    return resolved


# Settings whose default is a number but that Lightning also takes as text (devices=auto, precision=bf16-mixed,
# val_check_interval / limit_*_batches as a fraction or count, ...): the override type check leaves them alone.
TEXT_OR_NUMBER = frozenset({"devices", "precision", "num_nodes", "val_check_interval", "check_val_every_n_epoch",
                            "limit_train_batches", "limit_val_batches", "limit_test_batches", "limit_predict_batches",
                            "gradient_clip_val", "accumulate_grad_batches", "max_time", "fast_dev_run",
                            "overfit_batches", "log_every_n_steps"})


def check_override_types(cfg: DictConfig, config_name: str = "train") -> None:
    """A command-line ``key=value`` whose default is a number (``trainer.max_epochs=abc``, ``model.lr=abc``,
    ``seed=abc``; eval.py's ``task.n_best=abc``) is a ConfigError naming the key, its value and the default, before anything is built
    (Lightning would end in a bare AssertionError, a module's optimiser in a TypeError mid-fit)."""
    from hydra.core.hydra_config import HydraConfig

    from nsman.checkpoint import ConfigError

    if not HydraConfig.initialized():
        return
    hc = HydraConfig.get()
    groups = set(hc.runtime.get("choices") or {})
    choose, values = [], []
    for o in hc.overrides.task:
        key = o.split("=", 1)[0].lstrip("+~")
        (choose if key in groups or "/" in key or o.startswith("~") else values).append((key, o))
    if not values:
        return
    searchpath = [o for o in hc.overrides.hydra if o.lstrip("+~").startswith("hydra.searchpath")]
    base = _compose(hc.job.get("config_name") or config_name, searchpath + [o for _, o in choose])
    for key, o in values:
        default, value = OmegaConf.select(base, key, default=None), OmegaConf.select(cfg, key, default=None)
        if key.rsplit(".", 1)[-1] in TEXT_OR_NUMBER or isinstance(default, bool) or not isinstance(default, (int, float)):
            continue
        if isinstance(value, str) or isinstance(value, bool) or (isinstance(default, int) and isinstance(value, float)):
            want = "an integer" if isinstance(default, int) else "a number"
            raise ConfigError(f"{o}: {key} expects {want} (default {default!r}), got {value!r}")


def _compose(config_name: str, overrides: list[str]) -> DictConfig:
    """``configs/<config_name>.yaml`` composed with ``overrides``, inside train.py's @hydra.main or not."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    if GlobalHydra.instance().is_initialized():  # inside train.py's @hydra.main
        return compose(config_name, overrides=overrides)
    with initialize_config_dir(str(CONFIG_DIR), version_base="1.3"):  # composed by hand (tests/compose.py)
        return compose(config_name, overrides=overrides)


def _run(cfg: DictConfig) -> dict:
    if cfg.get("ckpt_path"):
        from nsman.checkpoint import read_checkpoint

        read_checkpoint(cfg.ckpt_path)  # a missing or unreadable file: named now, not after the datamodule is built
    pl.seed_everything(cfg.seed, workers=True)
    resolved = saved_config(cfg)
    datamodule = instantiate(cfg.datamodule)
    module = instantiate(cfg.model)
    if hasattr(module, "attach_run_config"):
        module.attach_run_config(resolved)
    if cfg.get("init_from"):
        from nsman.checkpoint import load_weights_into

        if hasattr(module, "load_init"):  # a module that builds itself lazily loads its whole init checkpoint
            module.load_init(cfg.init_from)
        else:
            load_weights_into(module, cfg.init_from)
        log.info("initialised %s from %s", cfg.stage_name, cfg.init_from)
    trainer: pl.Trainer = instantiate(
        cfg.trainer, logger=_instantiate_group(cfg.get("logger")) or False, callbacks=_instantiate_group(cfg.get("callbacks"))
    )
    try:
        trainer.fit(module, datamodule=datamodule, ckpt_path=cfg.get("ckpt_path"))
    finally:
        finish_wandb_runs(trainer)
    metrics = {k: float(v) for k, v in trainer.callback_metrics.items()}
    out = {"metrics": metrics}
    if not trainer.fast_dev_run:
        ckpt = Path(cfg.paths.ckpt_dir) / f"{cfg.stage_name}.ckpt"
        hand_over_checkpoint(trainer, ckpt)
        out["checkpoint"] = str(ckpt)
        log.info("stage %s checkpoint: %s", cfg.stage_name, ckpt)
        print(f"checkpoint: {ckpt}")
    if metrics:
        print("final metrics: " + ", ".join(f"{k}={v:.4f}" for k, v in sorted(metrics.items())))
    return out


def finish_wandb_runs(trainer: pl.Trainer) -> None:
    """End the stage's wandb run (``logger=wandb``), which writes its summary (``files/wandb-summary.json``).

    Lightning's WandbLogger leaves the run open and reuses an open run for the next logger, so without
    this every stage of an experiment, and every job of an in-process multirun, would log into the first
    stage's run."""
    from lightning.pytorch.loggers import WandbLogger

    for lg in trainer.loggers:
        if isinstance(lg, WandbLogger) and trainer.is_global_zero and lg._experiment is not None:
            lg._experiment.finish()


def hand_over_checkpoint(trainer: pl.Trainer, ckpt: Path) -> None:
    """Write the stage's checkpoint to ``ckpt`` atomically, under DDP too.

    ``trainer.save_checkpoint`` is collective: every rank calls it and Lightning writes the file on rank 0
    only. So rank 0 alone renames its temporary, whose name is unique to this process (two concurrent runs
    of one stage never write the same temporary), and the other ranks wait at a barrier until the checkpoint
    is in place."""
    import uuid

    ckpt.parent.mkdir(parents=True, exist_ok=True)
    tmp = ckpt.parent / f".{ckpt.name}.{os.getpid()}-{uuid.uuid4().hex[:8]}.tmp"
    try:
        trainer.save_checkpoint(tmp)
        if trainer.is_global_zero:
            os.replace(tmp, ckpt)
    finally:
        if trainer.is_global_zero:
            tmp.unlink(missing_ok=True)
    trainer.strategy.barrier("nsman_checkpoint_hand_over")


# ---------------------------------------------------------------------- experiments: stages in order
def _run_stages(cfg: DictConfig) -> dict:
    trained: set[str] = set()  # checkpoints this run wrote
    out: dict[str, dict] = {}
    for name in cfg.stages:
        stage_cfg = compose_stage(cfg, name)
        ckpt = Path(stage_cfg.paths.ckpt_dir) / f"{stage_cfg.stage_name}.ckpt"
        why = _reason_to_train(stage_cfg, ckpt, trained, bool(cfg.get("rerun")))
        if why is None:
            print(f"stage {name}: skipped, {ckpt} exists with these settings (rerun=true retrains it)", flush=True)
            out[name] = {"checkpoint": str(ckpt), "skipped": True}
            continue
        print(f"stage {name}: training ({why})", flush=True)
        out[name] = _run(stage_cfg)
        if "checkpoint" in out[name]:
            trained.add(out[name]["checkpoint"])
    return {"stages": out}


def compose_stage(cfg: DictConfig, name: str) -> DictConfig:
    """``train.yaml`` with ``stage=<name>`` and this run's command line (its ``stage=`` aside), the
    experiment's values for that stage merged in, the run's paths, outputs under ``<output_dir>/<name>``."""
    from hydra.core.hydra_config import HydraConfig

    if not HydraConfig.initialized():
        raise ValueError("stages: an experiment runs from a Hydra-composed config (python train.py experiment=...)")
    hc = HydraConfig.get()
    overrides = [o for o in hc.overrides.hydra if o.lstrip("+~").startswith("hydra.searchpath")]
    overrides += [o for o in hc.overrides.task if not o.lstrip("+~").startswith("stage=")] + [f"stage={name}"]
    stage_cfg = _compose(hc.job.get("config_name") or "train", overrides)
    with open_dict(stage_cfg):
        stage_cfg.paths = OmegaConf.to_container(cfg.paths, resolve=True)
        stage_cfg.paths.output_dir = str(Path(cfg.paths.output_dir) / name)
        stage_cfg.stages = None  # the checkpoint describes this stage's run
    try:
        return OmegaConf.merge(stage_cfg, cfg.stages[name] or {})
    except Exception as e:  # an unknown key: name it where the user wrote it
        raise ValueError(f"stages.{name}: {e}") from None


def _reason_to_train(stage_cfg: DictConfig, ckpt: Path, trained: set[str], rerun: bool) -> str | None:
    """Why the stage must train (None: its checkpoint can be reused)."""
    if rerun:
        return "rerun=true"
    if not ckpt.exists():
        return f"no {ckpt} yet"
    reads = sorted(trained & set(_strings(OmegaConf.to_container(stage_cfg, resolve=True))))
    if reads:
        return f"it reads {', '.join(reads)}, trained above"
    from nsman.checkpoint import CONFIG_KEY, InputError, read_checkpoint

    current, stored = saved_config(stage_cfg), read_checkpoint(ckpt).get(CONFIG_KEY) or {}
    if stored.get(DATASET_KEY) and stored.get(DATASET_KEY) != current.get(DATASET_KEY):
        return f"the dataset changed since it was trained ({Path(stage_cfg.paths.dataset_dir) / 'manifest.json'})"
    changed = settings_changed(current, stored)
    if changed:
        raise InputError(f"{ckpt} was trained with other settings ({'; '.join(changed[:6])}"
                         f"{'; ...' if len(changed) > 6 else ''}): rerun=true retrains it (or move it away)")
    return None


def _strings(node: Any) -> list[str]:
    if isinstance(node, dict):
        return [s for v in node.values() for s in _strings(v)]
    if isinstance(node, list):
        return [s for v in node for s in _strings(v)]
    return [node] if isinstance(node, str) else []


def _is_path(key: str) -> bool:
    return key.endswith(("_dir", "_ckpt")) or key == "init_from"


def _added_later(target: str | None) -> dict[str, Any]:
    """The module class's ``DECODING_DEFAULTS``: decoding settings added after some checkpoints were trained, with
    the value such a checkpoint runs with when it lacks them (empty when the class has none or does not import)."""
    if not target:
        return {}
    try:
        return dict(getattr(get_class(target), "DECODING_DEFAULTS", {}))
    except Exception:  # noqa: BLE001 (an unknown target is the instantiation's error to report, not this one's)
        return {}


def settings_changed(new: dict[str, Any], old: dict[str, Any]) -> list[str]:
    """``model.lr: 0.002 -> 0.001`` for every setting of ``new`` (a :func:`saved_config`) that a
    checkpoint's stored config ``old`` lacks or holds otherwise; paths aside, keys only ``old`` has
    (what a module adds when it trains, e.g. its vocabulary) too. A decoding setting the module class lists in
    ``DECODING_DEFAULTS`` that ``old`` lacks counts as unchanged when ``new`` asks for the value such a
    checkpoint runs with (``model.compound_gate`` of the tagger)."""
    out: list[str] = []
    later = _added_later((new.get("module") or {}).get("_target_"))

    def walk(a: Any, b: Any, path: str) -> None:
        if isinstance(a, dict) and isinstance(b, dict):
            for k, v in a.items():
                if _is_path(str(k)) or (path == "model" and k not in b and k in later and later[k] == v):
                    continue
                walk(v, b.get(k, "(absent)"), f"{path}.{k}")
        elif a != b or (type(a) is not type(b) and not {type(a), type(b)} <= {int, float}):
            out.append(f"{path}: {b!r} -> {a!r}")

    for section in COMPARED:
        walk(new.get(section), old.get(section, "(absent)"), "model" if section == "module" else section)
    return out
