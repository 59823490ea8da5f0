"""Grasp synthesis backends: object -> g_n = (x_world, y_world, phi, width, quality) (paper, "Grasp Synthesis").

- ``grconvnet``: GR-ConvNet (:mod:`nsman.perception.grconvnet`, trained with ``python train.py
  stage=grasp``) on the object's masked top-down heightmap; the best-quality cell, mapped to the world.
- ``analytic``: the top-down antipodal search of :func:`nsman.world.grasp.plan_topdown` on the object's
  back-projected depth points (the annotation generator, on visible points only): the fallback.
- ``none``: no grasps.

phi is the closing direction in the world xy-plane, in [0, pi); width in metres; positions in metres.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from nsman.perception.geometry import HeightmapSpec, crop_cell_to_world, world_grasp_angle
from nsman.scene.graph import Workspace

WIDTH_SCALE = 0.1  # GR-ConvNet width maps hold width / WIDTH_SCALE (metres)


class AnalyticGrasps:
    name = "analytic"

    def __call__(self, object_points: list[np.ndarray], heightmaps: np.ndarray, boxes: np.ndarray, workspace: Workspace) -> np.ndarray:
        from nsman.world.grasp import plan_topdown

        out = np.zeros((len(object_points), 5), np.float32)
        for i, p in enumerate(object_points):
            if len(p) == 0:
                continue
            g = plan_topdown(p)
            out[i] = (g.x, g.y, g.angle, g.width, g.quality)
        return out


class GRConvNetGrasps:
    name = "grconvnet"

    def __init__(self, ckpt: str | None = None, spec: HeightmapSpec | None = None):
        if not ckpt or not Path(ckpt).is_file():
            raise FileNotFoundError(f"{ckpt}: no GR-ConvNet checkpoint; train it with `python train.py stage=grasp data=<name>` "
                                    "(or use grasp=analytic)")
        from nsman.checkpoint import load_module

        self.module = load_module(ckpt)
        self.spec = spec = spec or HeightmapSpec()
        crop = getattr(self.module.hparams, "crop", spec.crop)
        if crop != spec.crop:
            raise ValueError(f"{ckpt}: trained on {crop}-cell crops, the encoder uses {spec.crop}")

    @torch.no_grad()
    def __call__(self, object_points, heightmaps: np.ndarray, boxes: np.ndarray, workspace: Workspace) -> np.ndarray:
        if len(heightmaps) == 0:
            return np.zeros((0, 5), np.float32)
        return self.module.predict_world(torch.from_numpy(np.asarray(heightmaps, np.float32)), boxes, workspace)


def decode_to_world(out: dict[str, torch.Tensor], boxes: np.ndarray, workspace: Workspace, spec: HeightmapSpec) -> np.ndarray:
    from nsman.perception.grconvnet import GRConvNet

    r, c, phi, w, q = GRConvNet.decode(out)
    res = np.zeros((len(r), 5), np.float32)
    for i in range(len(r)):
        x, y = crop_cell_to_world(float(r[i]), float(c[i]), boxes[i], workspace, spec)
        res[i] = (x, y, float(phi[i]), max(float(w[i]), 0.0) * WIDTH_SCALE, float(q[i]))
    return res


class NoGrasps:
    name = "none"

    def __call__(self, object_points, heightmaps, boxes, workspace):
        return None


GRASPERS = {"grconvnet": GRConvNetGrasps, "analytic": AnalyticGrasps, "none": NoGrasps}


def make_grasper(name: str, **kwargs):
    if name not in GRASPERS:
        raise ValueError(f"grasp: unknown backend {name!r}; choose one of {', '.join(GRASPERS)}")
    if name != "grconvnet":
        kwargs = {}
    return GRASPERS[name](**kwargs)


# -- the rectangle metric --------------------------------------------------------------------------

def grasp_rectangle(x: float, y: float, phi: float, width: float, jaw: float | None = None) -> np.ndarray:
    """Corners (4, 2) of a grasp rectangle: ``width`` along the closing direction phi, ``jaw`` across
    (default: width / 2, the Cornell convention)."""
    jaw = width / 2 if jaw is None else jaw
    d = np.array([np.cos(phi), np.sin(phi)])
    n = np.array([-d[1], d[0]])
    c = np.array([x, y])
    return np.array([c + s * d * width / 2 + t * n * jaw / 2 for s, t in ((-1, -1), (1, -1), (1, 1), (-1, 1))])


def rectangle_iou(a: np.ndarray, b: np.ndarray) -> float:
    import cv2

    a32, b32 = a.astype(np.float32), b.astype(np.float32)
    inter, _ = cv2.intersectConvexConvex(a32, b32)
    ua = cv2.contourArea(a32) + cv2.contourArea(b32) - inter
    return float(inter / ua) if ua > 0 else 0.0


def rectangle_match(pred, gt, iou_threshold: float = 0.25, angle_threshold: float = np.deg2rad(30)) -> bool:
    """Rectangle metric: IoU > 0.25 and angle difference (mod pi) under 30 degrees. pred/gt: (x, y, phi, width, ...)."""
    dphi = abs((pred[2] - gt[2] + np.pi / 2) % np.pi - np.pi / 2)
    if dphi >= angle_threshold:
        return False
    w_p, w_g = max(pred[3], 0.005), max(gt[3], 0.005)
    return rectangle_iou(grasp_rectangle(pred[0], pred[1], pred[2], w_p), grasp_rectangle(gt[0], gt[1], gt[2], w_g)) > iou_threshold


def annotated_grasp(camera, obj) -> np.ndarray | None:
    """The scene.json grasp as (x, y, phi_world, width, quality), or None when absent."""
    g = obj.grasp
    if g is None or g.position is None:
        return None
    phi = world_grasp_angle(camera, g.u, g.v, g.angle, g.position[2])
    return np.array([g.position[0], g.position[1], phi, g.width, g.quality])
