"""Scene graph: objects with attributes, workspace-normalised 3D boxes, 2D boxes and grasps.

Frame (DESIGN.md section 5): the robot base sits at the middle of the table's near edge; x points to
the robot's right, y away from the robot, z up. A box ``(x, y, z, lx, ly, lz)`` is normalised by the
workspace extents, so the table spans x in [-0.5, 0.5], y in [0, 1], z in [0, 1].
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from nsman.domain.spatial import HYPER_RELATIONS, RELATIONS


@dataclass(frozen=True)
class Workspace:
    """Table extents in metres: width along x, depth along y, height along z above the table top."""

    width: float = 1.0
    depth: float = 0.7
    height: float = 0.3

    @property
    def scale(self) -> np.ndarray:
        return np.array([self.width, self.depth, self.height])

    def normalise_box(self, centre_m, size_m) -> tuple[float, ...]:
        """Metric centre (robot-base frame, z above the table top) and size -> normalised box."""
        c = np.asarray(centre_m, float) / self.scale
        s = np.asarray(size_m, float) / self.scale
        return tuple(float(v) for v in (*c, *s))

    def metric_box(self, box) -> tuple[np.ndarray, np.ndarray]:
        b = np.asarray(box, float)
        return b[:3] * self.scale, b[3:] * self.scale


@dataclass(frozen=True)
class Grasp:
    """Top-down antipodal grasp: image centre (u, v) in pixels, angle (rad, image plane), width (m),
    quality in [0, 1], and optionally the grasp centre in the robot-base frame (metres)."""

    u: float
    v: float
    angle: float
    width: float
    quality: float
    position: tuple[float, float, float] | None = None


UNKNOWN = "?"  # the attribute of a perceived object (no label): a model grounds it


def pixel_box(mask: np.ndarray) -> tuple[float, float, float, float]:
    """The ``bbox2d`` of a non-empty (H, W) bool mask: (u0, v0, u1, v1) pixels, u1 / v1 one past the last pixel."""
    vs, us = np.flatnonzero(mask.any(1)), np.flatnonzero(mask.any(0))  # the rows / columns with a pixel
    if len(vs) == 0:
        raise ValueError("pixel_box: empty mask")
    return float(us[0]), float(vs[0]), float(us[-1] + 1), float(vs[-1] + 1)


@dataclass(frozen=True)
class SceneObject:
    id: int  # instance id, as in mask.png (0 is background)
    instance: str
    category: str
    color: str
    material: str
    box: tuple[float, float, float, float, float, float]  # normalised (x, y, z, lx, ly, lz)
    pose: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)  # metres (x, y, z) + yaw (rad)
    bbox2d: tuple[float, float, float, float] | None = None  # pixels (u0, v0, u1, v1)
    grasp: Grasp | None = None

    def attribute(self, name: str) -> str:
        return getattr(self, name)


@dataclass(frozen=True)
class SceneGraph:
    objects: tuple[SceneObject, ...]
    workspace: Workspace = field(default_factory=Workspace)
    scene_id: str = ""

    def __len__(self) -> int:
        return len(self.objects)

    @cached_property
    def boxes(self) -> np.ndarray:
        """(N, 6) normalised boxes."""
        return np.array([o.box for o in self.objects], dtype=float).reshape(len(self.objects), 6)

    @cached_property
    def ids(self) -> np.ndarray:
        return np.array([o.id for o in self.objects], dtype=int)

    @cached_property
    def index_of(self) -> dict[int, int]:
        """Object id -> row index."""
        return {o.id: i for i, o in enumerate(self.objects)}

    @cached_property
    def relations(self) -> np.ndarray:
        """(R, N, N) bool: ``relations[r, n, m]`` is "n is RELATIONS[r] of m"."""
        from nsman.scene.relations import relation_tensor

        return relation_tensor(self.boxes)

    @cached_property
    def hyper_relations(self) -> np.ndarray:
        """(H, N, N, N) bool: ``hyper[h, n, m, k]`` is "n is HYPER_RELATIONS[h] m than k"."""
        from nsman.scene.relations import hyper_relation_tensor

        return hyper_relation_tensor(self.boxes)

    def relation(self, name: str) -> np.ndarray:
        return self.relations[RELATIONS.index(name)]

    def hyper_relation(self, name: str) -> np.ndarray:
        return self.hyper_relations[HYPER_RELATIONS.index(name)]

    @cached_property
    def attribute_arrays(self) -> dict[str, np.ndarray]:
        """Per attribute (category, color, material, instance), the value of each object as an array."""
        return {
            a: np.array([getattr(o, a) for o in self.objects], dtype=object)
            for a in ("category", "color", "material", "instance")
        }
