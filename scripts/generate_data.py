"""Generate a dataset: ``python scripts/generate_data.py data=mini|synhots|hots_sim [workers=2]``.

Thin Hydra entry point; the work is ``nsman.world.dataset.run``. Resumable: rerun the same command
after an interruption and only the missing scenes are rendered. A preset with ``export: hots``
(``data=hots_sim``) then writes ``<out_dir>/HOTS_v1`` in the released HOTS layout
(``nsman.data.hots_export``), which ``nsman.data.hots`` reads.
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
    from nsman.checkpoint import exit_on_input_error
    from nsman.world.dataset import run

    container = OmegaConf.to_container(cfg, resolve=True)
    info = run(container)
    if (container.get("data") or {}).get("export"):
        from nsman.data.hots_export import export_from_config

        with exit_on_input_error():
            export_from_config(container, info)


if __name__ == "__main__":
    main()
