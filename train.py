"""Train one curriculum stage: ``python train.py stage=<name> [data=mini] [trainer=cpu] [overrides...]``.

Thin Hydra entry point; the work is :func:`nsman.pipelines.train.run`. The collector's thresholds:
:func:`nsman.pipelines.run_entry_point`.
"""

import hydra
from omegaconf import DictConfig


@hydra.main(config_path="configs", config_name="train", version_base="1.3")
def main(cfg: DictConfig) -> None:
    from nsman.pipelines.train import run

    run(cfg)


if __name__ == "__main__":
    from nsman.pipelines import run_entry_point

    run_entry_point(main)
