"""Self-describing checkpoints and input errors: the base of the stack (every layer may import it).

A stage's LightningModule (:class:`nsman.models.base.NSManModule`) stores the resolved run config
(and whatever the stage adds, e.g. its vocabulary) inside every checkpoint under
:data:`CONFIG_KEY`, so :func:`load_module` rebuilds the module with no other file:
``python eval.py ckpt_path=...`` needs nothing else. Perception loads its trained parts (GR-ConvNet,
Mask R-CNN) through the same function without importing the model layer. torch is imported only
when a checkpoint is read, so the light layers (scene files, the DSL) can raise these errors cheaply.

Every error that means "a file the user must make or fix" derives from :class:`InputError`
(here: :class:`MissingInput`, :class:`CheckpointError`, :class:`ConfigError` for a bad setting; the feature
cache's and the scene files' validation errors too), so entry points print it in one line, with no traceback
(:func:`exit_on_input_error`).
"""

from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import torch

CONFIG_KEY = "nsman_config"


class InputError(Exception):
    """A file the user must make or fix; the message names it (and, where known, what makes it)."""


class CheckpointError(InputError, RuntimeError):
    """A checkpoint is missing, unreadable or not an NS-MAN checkpoint; the message names the file."""


class MissingInput(InputError, FileNotFoundError):
    """A checkpoint or feature cache that a step needs does not exist; the message says what makes it."""


class ConfigError(InputError, ValueError):
    """A setting (a config value or command-line override) the user must fix; the message names it."""


def input_error_in(e: BaseException) -> InputError | None:
    """The InputError ``e`` is or was raised from (Hydra's ``instantiate`` wraps what a constructor raises
    in an InstantiationException), else None: what entry points print in one line."""
    seen: set[int] = set()
    cur: BaseException | None = e
    while cur is not None and id(cur) not in seen:
        if isinstance(cur, InputError):
            return cur
        seen.add(id(cur))
        cur = cur.__cause__ or cur.__context__
    return None


@contextmanager
def exit_on_input_error() -> Iterator[None]:
    """Around an entry point's work: an InputError (:func:`input_error_in`) prints ``error: <message>``,
    one line on stderr, and exits with code 2; any other exception propagates."""
    try:
        yield
    except Exception as e:
        err = input_error_in(e)
        if err is None:
            raise
        print(f"error: {err}", file=sys.stderr)
        raise SystemExit(2) from None


# The parser checkpoint a whole-system run reads when none is named: the first of these stages present
# (parser_manip, the manipulation fine-tune, is a drop-in parser that also knows pick_and_place / sort).
PARSER_STAGES = ("parser_manip", "reinforce", "parser")


def default_parser_checkpoint(ckpt_dir: str | Path) -> Path:
    """``<ckpt_dir>/<stage>.ckpt`` of the first of :data:`PARSER_STAGES` that exists (``parser.ckpt``'s path
    when none does, so the missing-file message names the supervised stage)."""
    d = Path(ckpt_dir)
    return next((d / f"{s}.ckpt" for s in PARSER_STAGES if (d / f"{s}.ckpt").is_file()), d / "parser.ckpt")


def require_file(path: str | Path | None, key: str | None, make: str) -> str:
    """``path`` when it is a file; else MissingInput "<key>: <path> does not exist; <make>"."""
    if not path or not Path(path).is_file():
        raise MissingInput(f"{key + ': ' if key else ''}{path} does not exist; {make}")
    return str(path)


def load_torch_file(path: str | Path, error: type[InputError], missing: str, what: str = "") -> Any:
    """The object ``torch.save`` wrote at ``path`` (on the CPU); ``error`` "<path>: <missing>" when there is
    no such file, "<path>: cannot read [<what>] (<exception>)" when it does not unpickle."""
    import torch

    path = Path(path)
    if not path.is_file():
        raise error(f"{path}: {missing}")
    try:
        return torch.load(path, map_location="cpu", weights_only=False)
    except Exception as e:  # noqa: BLE001 - any unpickling error means a corrupt file
        raise error(f"{path}: cannot read{' ' + what if what else ''} ({type(e).__name__}: {e})") from None


def atomic_torch_save(obj: Any, path: str | Path) -> None:
    """``torch.save`` to a temporary file beside ``path``, then renamed over it: a reader never sees half a
    file, and two processes writing the same path do not share a temporary."""
    import os

    import torch

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        torch.save(obj, tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def read_checkpoint(path: str | Path) -> dict[str, Any]:
    ckpt = load_torch_file(path, CheckpointError, "no such checkpoint", "checkpoint")
    if not isinstance(ckpt, dict) or not isinstance(ckpt.get("state_dict"), dict):
        raise CheckpointError(f"{path}: not a training checkpoint (a {type(ckpt).__name__} without a 'state_dict'); "
                              "name the <stage>.ckpt that python train.py wrote")
    return ckpt


def load_module(path: str | Path, expect: type | None = None, make: str | None = None) -> torch.nn.Module:
    """Rebuild a stage's module from its checkpoint alone (config + weights). ``expect``: the module class
    the caller needs (a checkpoint of another stage is a CheckpointError naming both, and ``make``)."""
    from hydra.utils import instantiate
    from omegaconf import OmegaConf

    ckpt = read_checkpoint(path)
    cfg = ckpt.get(CONFIG_KEY)
    if not isinstance(cfg, dict) or "module" not in cfg:
        raise CheckpointError(f"{path}: not a self-describing NS-MAN checkpoint (no '{CONFIG_KEY}.module')")
    module = instantiate(OmegaConf.create(cfg["module"]))
    if expect is not None and not isinstance(module, expect):
        raise CheckpointError(f"{path}: a {cfg.get('stage_name') or '?'} checkpoint ({type(module).__name__}), "
                              f"expected {expect.__name__}{'; ' + make if make else ''}")
    try:
        module.load_state_dict(ckpt["state_dict"])
    except RuntimeError as e:  # missing / unexpected keys, shape mismatches
        first = str(e).strip().splitlines()
        raise CheckpointError(f"{path}: weights do not fit {type(module).__name__} as its stored config builds it "
                              f"({' '.join(x.strip() for x in first[:2])[:300]})") from None
    if hasattr(module, "attach_run_config"):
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


__all__ = ["CONFIG_KEY", "CheckpointError", "ConfigError", "InputError", "MissingInput", "load_module", "load_weights_into",
           "exit_on_input_error", "input_error_in", "read_checkpoint", "require_file"]
