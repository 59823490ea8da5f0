"""Run one evaluation task: ``configs/task/<name>.yaml`` names its function with ``_target_``.

A task function receives the whole composed config and prints its tables (Markdown); it returns a
dict of the numbers it printed, so scripts reproducing the paper's tables can collect them.
"""

from __future__ import annotations

import sys

from hydra.utils import get_method
from omegaconf import DictConfig


def run(cfg: DictConfig) -> dict:
    from nsman.checkpoint import InputError

    fn = get_method(cfg.task._target_)
    try:
        return fn(cfg)
    except InputError as e:  # a missing checkpoint or cache: say which and how to make it
        print(f"error: {e}", file=sys.stderr)
        raise SystemExit(2) from None
