"""Run one evaluation task: ``configs/task/<name>.yaml`` names its function with ``_target_``.

A task function receives the whole composed config and prints its tables (Markdown); it returns a
dict of the numbers it printed, so scripts reproducing the paper's tables can collect them.
"""

from __future__ import annotations

import sys

from hydra.utils import get_method
from omegaconf import DictConfig


def run(cfg: DictConfig) -> dict:
    from nsman.checkpoint import input_error_in

    fn = get_method(cfg.task._target_)
    try:
        return fn(cfg)
    except Exception as e:  # a missing checkpoint or cache (maybe inside Hydra's instantiate): say which and how to make it
        err = input_error_in(e)
        if err is None:
            raise
        print(f"error: {err}", file=sys.stderr)
        raise SystemExit(2) from None
