"""The fixed RGB-D camera: pinhole intrinsics, pose, projection (OpenCV convention in meta.json).

Pure geometry (numpy only): perception projects and back-projects with it without importing the
simulator; the renderer (:mod:`nsman.world.render`) turns it into a MuJoCo camera.

World frame = robot-base frame (DESIGN.md section 5): x right, y away from the robot, z up from the
table top. The camera sits above and behind the robot base and looks forward-down at the table.
``cam_to_world`` maps OpenCV camera coordinates (x right, y down, z forward) to the world frame;
depth.png holds the z coordinate in that camera frame (millimetres).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Camera:
    width: int = 320
    height: int = 240
    pos: tuple[float, float, float] = (0.0, -0.15, 1.0)
    target: tuple[float, float, float] = (0.0, 0.35, 0.0)
    fovy: float = 48.0  # vertical field of view, degrees (whole workspace in view at 4:3)

    @property
    def fy(self) -> float:
        return self.height / 2 / math.tan(math.radians(self.fovy) / 2)

    @property
    def K(self) -> np.ndarray:
        f = self.fy
        return np.array([[f, 0, self.width / 2], [0, f, self.height / 2], [0, 0, 1.0]])

    @property
    def rotation(self) -> np.ndarray:
        """Columns: camera x (right), y (down), z (forward) in world coordinates (OpenCV). Read-only (cached
        per pose)."""
        return _rotation(np.asarray(self.pos, float).tobytes() + np.asarray(self.target, float).tobytes())

    @property
    def cam_to_world(self) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = self.rotation
        T[:3, 3] = self.pos
        return T

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World points (N, 3) -> pixel coordinates (N, 2) and depth along the optical axis (N,)."""
        p = (np.asarray(points, float) - np.asarray(self.pos)) @ self.rotation
        z = p[:, 2]
        uv = p[:, :2] / np.maximum(z[:, None], 1e-9) * self.fy + [self.width / 2, self.height / 2]
        return uv, z

    def backproject(self, depth_m: np.ndarray) -> np.ndarray:
        """(H, W) depth in metres -> (H, W, 3) world points (what a later issue uses to rebuild boxes)."""
        h, w = depth_m.shape
        rx, ry = _pixel_rays(self.width, self.height, self.fy, h, w)  # (u + 0.5 - cx) / f, (v + 0.5 - cy) / f
        cam = np.empty((h, w, 3), np.result_type(rx, depth_m))  # np.stack([rx * depth_m, ry * depth_m, depth_m], -1)
        np.multiply(rx, depth_m, out=cam[..., 0])
        np.multiply(ry, depth_m, out=cam[..., 1])
        cam[..., 2] = depth_m
        out = cam @ self.rotation.T
        for i, p in enumerate(np.asarray(self.pos)):  # + pos, column by column (a (3,) broadcast is slower)
            out[..., i] += p
        return out

    def to_meta(self) -> dict:
        K = self.K
        return {
            "width": self.width,
            "height": self.height,
            "fx": float(K[0, 0]), "fy": float(K[1, 1]), "cx": float(K[0, 2]), "cy": float(K[1, 2]),
            "fovy_deg": self.fovy,
            "position": list(map(float, self.pos)),
            "target": list(map(float, self.target)),
            "cam_to_world": [[round(float(v), 9) for v in row] for row in self.cam_to_world],
            "convention": "OpenCV camera frame (x right, y down, z forward); pixel centres at (u+0.5, v+0.5); "
                          "world = robot-base frame, z up from the table top; depth.png = camera z in mm, 0 = no return",
        }


@functools.lru_cache(maxsize=8)
def _rotation(pose: bytes) -> np.ndarray:
    """:attr:`Camera.rotation` of the float64 bytes of pos + target (exact key: no rounding, signed zeros kept)."""
    pos, target = np.frombuffer(pose, float).reshape(2, 3)
    fwd = target - pos
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(fwd, right)
    r = np.stack([right, down, fwd], 1)
    r.setflags(write=False)
    return r


@functools.lru_cache(maxsize=8)
def _pixel_rays(width, height, fy: float, h: int, w: int) -> tuple[np.ndarray, np.ndarray]:
    """(h, w) float64 x / z and y / z of the pixel centres' rays (what :meth:`Camera.backproject` multiplies by
    the depth), computed once per camera and image size; read-only."""
    v, u = np.mgrid[0:h, 0:w] + 0.5
    rx, ry = (u - width / 2) / fy, (v - height / 2) / fy
    rx.setflags(write=False)
    ry.setflags(write=False)
    return rx, ry
