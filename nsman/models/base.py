"""Self-describing checkpoints shared by every stage's LightningModule.

A module that subclasses :class:`NSManModule` stores the resolved run config (and whatever the
stage adds, e.g. its vocabulary) inside every checkpoint, so ``load_module(path)`` rebuilds the
module with no other file: ``python eval.py ckpt_path=...`` needs nothing else.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import lightning.pytorch as pl
import torch
from hydra.utils import instantiate
from omegaconf import OmegaConf

CONFIG_KEY = "nsman_config"


class CheckpointError(RuntimeError):
    """A checkpoint is missing, unreadable or not an NS-MAN checkpoint; the message names the file."""


class MissingInput(FileNotFoundError):
    """A checkpoint or feature cache that a step needs does not exist; the message says what makes it."""


def user_input_errors() -> tuple[type[Exception], ...]:
    """Errors that mean "a file the user must make or fix": entry points print them in one line, no traceback."""
    from nsman.data.features import FeatureCacheError
    from nsman.scene.io import SceneValidationError

    return (MissingInput, CheckpointError, FeatureCacheError, SceneValidationError)


def require_file(path: str | Path | None, key: str | None, make: str) -> str:
    """``path`` when it is a file; else MissingInput "<key>: <path> does not exist; <make>"."""
    if not path or not Path(path).is_file():
        raise MissingInput(f"{key + ': ' if key else ''}{path} does not exist; {make}")
    return str(path)


class NSManModule(pl.LightningModule):
    run_config: dict[str, Any] | None = None

    def attach_run_config(self, cfg: dict[str, Any]) -> None:
        self.run_config = cfg

    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        if self.run_config is not None:
            checkpoint[CONFIG_KEY] = self.run_config


def read_checkpoint(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: no such checkpoint")
    try:
        return torch.load(path, map_location="cpu", weights_only=False)
    except Exception as e:  # noqa: BLE001 - any unpickling error means a corrupt file
        raise CheckpointError(f"{path}: cannot read checkpoint ({type(e).__name__}: {e})") from None


def load_module(path: str | Path) -> NSManModule:
    """Rebuild a stage's module from its checkpoint alone (config + weights)."""
    ckpt = read_checkpoint(path)
    cfg = ckpt.get(CONFIG_KEY)
    if cfg is None or "module" not in cfg:
        raise CheckpointError(f"{path}: not a self-describing NS-MAN checkpoint (no '{CONFIG_KEY}.module')")
    module = instantiate(OmegaConf.create(cfg["module"]))
    module.load_state_dict(ckpt["state_dict"])
    module.attach_run_config(cfg)
    module.eval()
    return module


def load_weights_into(module: torch.nn.Module, path: str | Path, strict: bool = False) -> None:
    """Initialise ``module`` from an earlier stage's checkpoint (matching parameter names only)."""
    state = read_checkpoint(path)["state_dict"]
    own = module.state_dict()
    matched = {k: v for k, v in state.items() if k in own and own[k].shape == v.shape}
    if not matched:
        raise CheckpointError(f"{path}: no parameter matches {type(module).__name__}")
    module.load_state_dict(matched, strict=strict)
