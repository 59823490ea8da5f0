"""Generate SynHOTS questions for a set of scenes (Hydra; config: configs/questions.yaml).

    python scripts/generate_questions.py scenes=data/synhots/scenes/train out=data/synhots/questions/train.jsonl
    python scripts/generate_questions.py scenes=sampled:200 split=gen_test out=data/sampled/questions/gen_test.jsonl
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import hydra
from omegaconf import DictConfig

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from nsman.checkpoint import exit_on_input_error  # noqa: E402
from nsman.questions.generate import generate_questions  # noqa: E402


@hydra.main(config_path="../configs", config_name="questions", version_base=None)
def main(cfg: DictConfig) -> None:
    with exit_on_input_error():  # a bad setting or scene file: one line, exit 2
        summary = generate_questions(str(cfg.scenes), cfg.out, per_scene=cfg.per_scene, seed=cfg.seed,
                                     split=cfg.split, progress=bool(cfg.progress),
                                     paraphrase=float(cfg.paraphrase))
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
