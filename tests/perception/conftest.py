"""A tiny dataset rendered by code (MuJoCo, headless): 2 train + 1 val scenes, meta.json, no questions."""

from __future__ import annotations

import json
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402

# torchvision's detection models load triton's LLVM; loaded after MuJoCo's EGL (Mesa llvmpipe, its own
# LLVM) in one process it segfaults, so load it first (measured: the reverse order crashes at import).
import torchvision.models.detection  # noqa: E402, F401


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory):
    from nsman.scene.graph import Workspace
    from nsman.scene.sample import LayoutConfig, sample_layout
    from nsman.world.dataset import write_scene
    from nsman.world.render import RenderConfig, SceneRenderer

    root = tmp_path_factory.mktemp("tiny")
    r = SceneRenderer(RenderConfig(width=320, height=240))
    try:
        for split, seeds in (("train", (11, 12)), ("val", (13,))):
            for i, s in enumerate(seeds):
                lay = sample_layout(s, LayoutConfig(n_objects=5, mode="scattered"), scene_id=f"{split}_{i:06d}")
                write_scene(r.render(lay), root / "scenes" / split)
        ws = Workspace()
        meta = {"name": "tiny", "camera": r.camera.to_meta(),
                "workspace": {"width": ws.width, "depth": ws.depth, "height": ws.height}}
        (root / "meta.json").write_text(json.dumps(meta))
    finally:
        r.close()
    return root
