"""Robot fixtures: one RobotWorld per module (compiling the model takes ~1-2 s) and hand-placed layouts."""

from __future__ import annotations

import os

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")


def fixed_layout(objects, scene_id: str = "fixed"):
    """A layout from [(instance, x, y, yaw), ...] (catalogue instances, metres in the robot frame)."""
    from nsman.domain.catalogue import synhots
    from nsman.scene.graph import SceneGraph, SceneObject, Workspace

    cat = {i.name: i for i in synhots()}
    ws = Workspace()
    objs = []
    for k, (name, x, y, yaw) in enumerate(objects, 1):
        inst = cat[name]
        lx, ly, lz = inst.dims
        objs.append(SceneObject(id=k, instance=name, category=inst.category, color=inst.color, material=inst.material,
                                box=ws.normalise_box((x, y, lz / 2), (lx, ly, lz)), pose=(x, y, lz / 2, yaw)))
    return SceneGraph(objects=tuple(objs), workspace=ws, scene_id=scene_id)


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
