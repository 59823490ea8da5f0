"""Run one evaluation task: ``configs/task/<name>.yaml`` names its function with ``_target_``.

A task function receives the whole composed config and prints its tables (Markdown); it returns a
dict of the numbers it printed, so scripts reproducing the paper's tables can collect them.
"""

from __future__ import annotations

from hydra.utils import get_method
from omegaconf import DictConfig


def run(cfg: DictConfig) -> dict:
    from nsman.checkpoint import exit_on_input_error
    from nsman.pipelines.train import check_override_types

    fn = get_method(cfg.task._target_)
    with exit_on_input_error():  # a missing checkpoint or cache, a mistyped setting: say which and how to fix it
        check_override_types(cfg, "eval")
        return fn(cfg)
