"""Cache frozen scene-encoder features per split: ``python scripts/extract_features.py data=mini encoder=efficientnet_lite0``.

Thin Hydra entry point; the work is :func:`nsman.data.extract.run`.
"""

import sys
from pathlib import Path

import hydra
from omegaconf import DictConfig

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


@hydra.main(config_path="../configs", config_name="extract_features", version_base="1.3")
def main(cfg: DictConfig) -> None:
    from nsman.data.extract import run

    run(cfg)


if __name__ == "__main__":
    main()
