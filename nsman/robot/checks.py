"""Physical outcome checks, read from the simulator (trials and tests only; never the controller).

- grasp: the target rose >= ``lift`` (5 cm) above its resting height and stayed up for ``hold`` (1 s);
- pick_and_place: in the settled scene the appendix relation holds between the moved object and the
  reference (:func:`nsman.scene.relations.relation_tensor` on boxes re-measured from the meshes);
- sort: every object of the set rests inside the container.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from nsman.domain.spatial import RELATIONS
from nsman.scene.graph import SceneGraph
from nsman.scene.relations import relation_tensor

LIFT = 0.05
HOLD = 1.0


def measure(world, scene: SceneGraph) -> SceneGraph:
    """The ground-truth scene graph re-measured from the current simulator state (same ids)."""
    ws = world.workspace
    objs = []
    for o in scene.objects:
        k = world.index[o.instance]
        v = world.world_vertices(k)
        lo, hi = v.min(0), v.max(0)
        objs.append(replace(o, box=ws.normalise_box((lo + hi) / 2, hi - lo)))
    return SceneGraph(objects=tuple(objs), workspace=ws, scene_id=scene.scene_id)


class LiftMonitor:
    """Samples an object's height while the arm holds it; ``ok`` once it stayed >= lift for hold seconds."""

    def __init__(self, world, instance: str, lift: float = LIFT, hold: float = HOLD):
        self.world, self.k = world, world.index[instance]
        self.z0 = float(world.object_pos(self.k)[2])
        self.lift, self.hold = lift, hold
        self.samples: list[float] = []

    def sample(self) -> None:
        self.samples.append(float(self.world.object_pos(self.k)[2]) - self.z0)

    def held_for(self, period: float) -> float:
        """Longest run (seconds) of samples at >= lift, counting from the end."""
        n = 0
        for dz in reversed(self.samples):
            if dz < self.lift:
                break
            n += 1
        return n * period

    @property
    def height(self) -> float:
        return self.samples[-1] if self.samples else 0.0


def relation_holds(scene: SceneGraph, obj_id: int, ref_id: int, relation: str) -> bool:
    i, j = scene.index_of[obj_id], scene.index_of[ref_id]
    return bool(relation_tensor(scene.boxes)[RELATIONS.index(relation), i, j])


def in_container(world, instances) -> list[bool]:
    """Each object rests in the container: its mesh's centre inside the walls, its lowest point below the rim."""
    out = []
    for name in instances:
        v = world.world_vertices(world.index[name])
        lo, hi = v.min(0), v.max(0)
        out.append(world.container.contains((lo + hi) / 2, bottom=lo[2]))
    return out


def settle(world, seconds: float = 0.5) -> None:
    world.step(max(1, int(round(seconds / world.model.opt.timestep))))


def max_object_speed(world, scene: SceneGraph) -> float:
    v = 0.0
    for o in scene.objects:
        k = world.index[o.instance]
        v = max(v, float(np.linalg.norm(world.data.qvel[world.dadr[k]: world.dadr[k] + 3])))
    return v
