"""A tiny NS-MAN run made by code in seconds: a dataset (2 val scenes rendered by MuJoCo, symbolic
train / gen_test scenes, generated questions, a synthetic feature cache) and grounders / tagger /
parser checkpoints trained on it. CI has no demo checkpoints, so the tests that need a whole model
(the notebook walkthrough, the web app) train these; ``tests/conftest.py``'s session fixture
``tiny_run`` builds it once per test session."""

from __future__ import annotations

from pathlib import Path

import numpy as np

# Seconds of training each (2 shared CPU cores): enough for the parser to execute some val questions.
STAGES = (
    ("stage=grounders", "datamodule.encoder=synthetic", "datamodule.segmentation=gt", "model.text_model=hashing",
     "trainer.max_epochs=10"),
    ("stage=tagger", "model.arch=gru", "datamodule.n_samples=200", "datamodule.batch_size=16", "trainer.max_epochs=6",
     "datamodule.n_eval=20", "datamodule.manip_pairs=0"),  # no manipulation pairs in the tiny dataset
    ("stage=parser", "datamodule.n_samples=200", "trainer.max_epochs=8", "model.hidden=64", "model.embed=32",
     "datamodule.n_eval=20"),
)


def tiny_dataset(root: Path) -> Path:
    """``root``: scenes/{train,val,gen_test}, questions, features/synthetic-gt; the val scenes rendered."""
    from nsman.questions.generate import sampled_scenes
    from nsman.scene.io import load_scene, save_scene
    from nsman.world.dataset import write_scene
    from nsman.world.render import RenderConfig, SceneRenderer
    from tests.models.grounding_fixture import write_synthetic_split

    rng = np.random.default_rng(0)
    renderer = SceneRenderer(RenderConfig(width=320, height=240))
    try:
        for split, n in {"train": 10, "val": 2, "gen_test": 2}.items():
            scenes = []
            for scene in sampled_scenes(n, split, seed=0):
                if split == "val":  # rgb.png + depth.png + mask.png; the settled scene.json
                    write_scene(renderer.render(scene), root / "scenes" / split)
                    scene = load_scene(root / "scenes" / split / scene.scene_id / "scene.json")
                else:
                    save_scene(scene, root / "scenes" / split / scene.scene_id / "scene.json")
                scenes.append(scene)
            write_synthetic_split(root, split, scenes, rng)
    finally:
        renderer.close()
    return root


def build_tiny_run(root: Path) -> tuple[Path, Path, Path]:
    """(dataset dir, checkpoint dir, val feature cache path) under ``root``."""
    import torch

    from nsman.data.features import feature_cache_path
    from nsman.pipelines.train import run as train
    from tests.compose import compose_config

    torch.set_num_threads(1)
    data = tiny_dataset(root / "data" / "tiny")
    for overrides in STAGES:
        train(compose_config("train", root, "logger=none", *overrides, dataset=data))
    ckpts = root / "checkpoints" / "mini"
    assert {"grounders.ckpt", "tagger.ckpt", "parser.ckpt"} <= {p.name for p in ckpts.iterdir()}
    return data, ckpts, feature_cache_path(data, "synthetic", "gt", "val")
