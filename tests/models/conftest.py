"""A tiny generated dataset (symbolic scenes from the layout sampler + question engine), built once."""

from __future__ import annotations

import pytest

from nsman.questions.generate import generate_questions, sampled_scenes
from nsman.scene.io import save_scene

SPLITS = {"train": 8, "val": 3, "gen_test": 3}


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("data") / "tiny"
    for split, n in SPLITS.items():
        for scene in sampled_scenes(n, split, seed=0):
            save_scene(scene, root / "scenes" / split / scene.scene_id / "scene.json")
        generate_questions(root / "scenes" / split, root / "questions" / f"{split}.jsonl", per_scene=66, seed=0, split=split)
    return root
