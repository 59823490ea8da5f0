"""Generate a dataset: ``python scripts/generate_data.py data=mini|synhots [workers=2]``.

Thin Hydra entry point; the work is ``nsman.world.dataset.run``. Resumable: rerun the same command
after an interruption and only the missing scenes are rendered.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("MUJOCO_GL", "egl")

import hydra  # noqa: E402
from omegaconf import DictConfig, OmegaConf  # noqa: E402


@hydra.main(config_path="../configs", config_name="generate", version_base="1.3")
def main(cfg: DictConfig) -> None:
    from nsman.world.dataset import run

    run(OmegaConf.to_container(cfg, resolve=True))


if __name__ == "__main__":
    main()
