"""Robot fixtures: one RobotWorld per module (compiling the model takes ~1-2 s) and a SceneEncoder."""

from __future__ import annotations

import os

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture(scope="module")
def world():
    from nsman.robot.world import RobotConfig, RobotWorld

    w = RobotWorld(RobotConfig(shadows=False))
    yield w
    w.close()


@pytest.fixture(scope="module")
def encoder(world):
    from nsman.perception.scene_encoder import SceneEncoder

    return SceneEncoder({"encoder": "none"}, workspace=world.workspace)
