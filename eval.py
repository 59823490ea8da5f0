"""Evaluate: ``python eval.py task=<vqa|parser|perception|grounders|majority|freeform> [data=mini] [split=val] [ckpt_path=...]``.

Thin Hydra entry point; the work is :func:`nsman.pipelines.evaluate.run`.

The collector's thresholds: :func:`nsman.pipelines.run_entry_point`.
"""

import hydra
from omegaconf import DictConfig


@hydra.main(config_path="configs", config_name="eval", version_base="1.3")
def main(cfg: DictConfig) -> None:
    from nsman.pipelines.evaluate import run

    run(cfg)


if __name__ == "__main__":
    from nsman.pipelines import run_entry_point

    run_entry_point(main)
