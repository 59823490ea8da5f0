"""``SceneEncoder(cfg).encode(rgb, depth, camera) -> PerceivedScene`` (a SceneGraph with features alongside).

Pipeline (paper, "Scene Encoder"): segment -> back-project each mask to world points -> normalised 3D
box -> masked top-down heightmap per object -> grasp (GR-ConvNet or analytic) -> masked RGB crop ->
frozen visual feature. No labels are used: attributes are the placeholder :data:`UNKNOWN` (the
grounders predict them), object ids are 1..N in detection order.

Config (a dict or DictConfig; every key optional)::

    segmentation: {name: depth}           # gt | depth | maskrcnn (+ that backend's parameters, e.g. ckpt)
    encoder: {name: efficientnet_lite0, weights_path: null, crop_size: null, bf16: true}
    grasp: {name: analytic, ckpt: null}   # grconvnet | analytic | none
    heightmap: {cell: 0.004, crop: 48}
    batch_size: 64
    amodal_boxes: true                    # scene-graph boxes: visible extent + learned amodal correction
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from nsman.perception.crops import masked_crops
from nsman.perception.geometry import (
    HeightmapSpec,
    masked_points,
    object_boxes,
    object_heightmap,
    scene_heightmap,
    world_points,
)
from nsman.perception.segmentation import Segmentation, make_segmenter
from nsman.scene.camera import Camera
from nsman.scene.graph import UNKNOWN, Grasp, SceneGraph, SceneObject, Workspace, pixel_box


@dataclass(frozen=True)
class PerceivedScene(SceneGraph):
    """A SceneGraph built from RGB-D, with the encoder's tensors alongside (rows = objects)."""

    visual: torch.Tensor | None = None  # (N, D) frozen visual features (None when no encoder)
    grasps: np.ndarray | None = None  # (N, 5) x_world, y_world, phi, width, quality
    masks: np.ndarray | None = None  # (N, H, W) bool
    heightmaps: np.ndarray | None = None  # (N, crop, crop) float32 metres
    scores: np.ndarray | None = None  # (N,) segmentation confidence
    gt_ids: np.ndarray | None = None  # (N,) ids from segmentation=gt, else None


def _get(cfg: Any, key: str, default=None):
    if cfg is None:
        return default
    v = cfg.get(key, default) if hasattr(cfg, "get") else getattr(cfg, key, default)
    return default if v is None else v


def _plain(cfg: Any) -> dict | str:
    if cfg is None:
        return {}
    if isinstance(cfg, str):
        return cfg
    try:
        from omegaconf import DictConfig, OmegaConf

        if isinstance(cfg, DictConfig):
            return OmegaConf.to_container(cfg, resolve=True)
    except ImportError:  # pragma: no cover
        pass
    return dict(cfg)


def as_depth_m(depth: np.ndarray) -> np.ndarray:
    """uint16 millimetres (depth.png) or float metres -> float32 metres."""
    d = np.asarray(depth)
    return d.astype(np.float32) / 1000.0 if d.dtype == np.uint16 else d.astype(np.float32)


class SceneEncoder:
    def __init__(self, cfg: Any = None, workspace: Workspace | None = None):
        seg = _plain(_get(cfg, "segmentation", {"name": "depth"}))
        if isinstance(seg, str):
            seg = {"name": seg}
        self.workspace = workspace or Workspace()
        name = seg.pop("name", "depth")
        if name == "depth":
            seg.setdefault("workspace", self.workspace)
        self.segmenter = make_segmenter(name, **seg)
        hm = _plain(_get(cfg, "heightmap", {}))
        self.spec = HeightmapSpec(**hm)
        enc = _plain(_get(cfg, "encoder", {"name": "efficientnet_lite0"}))
        if isinstance(enc, str):
            enc = {"name": enc}
        self.encoder = None
        if enc.get("name") not in (None, "none"):
            from nsman.perception.encoders import make_encoder

            self.encoder = make_encoder(enc.pop("name"), **enc)
        gr = _plain(_get(cfg, "grasp", {"name": "analytic"}))
        if isinstance(gr, str):
            gr = {"name": gr}
        from nsman.perception.grasping import make_grasper

        gname = gr.pop("name", "analytic")
        if gname == "grconvnet":
            gr["spec"] = self.spec
        self.grasper = make_grasper(gname, **gr)
        self.batch_size = int(_get(cfg, "batch_size", 64))
        # scene-graph boxes completed amodally (geometry.BOX_CORRECTION); heightmaps / grasps keep the visible box
        self.amodal_boxes = bool(_get(cfg, "amodal_boxes", True))

    def segment(self, rgb, depth, camera: Camera, gt_mask=None) -> Segmentation:
        return self.segmenter(rgb, as_depth_m(depth), camera, gt_mask=gt_mask)

    def encode(self, rgb: np.ndarray, depth: np.ndarray, camera: Camera, gt_mask: np.ndarray | None = None,
               scene_id: str = "", segmentation: Segmentation | None = None) -> PerceivedScene:
        """RGB (H, W, 3) uint8, depth (H, W) uint16 mm or float m, the camera -> PerceivedScene.
        ``gt_mask`` is only read by ``segmentation=gt``."""
        depth_m = as_depth_m(depth)
        if rgb.shape[:2] != depth_m.shape or depth_m.shape != (camera.height, camera.width):
            raise ValueError(f"encode: rgb {rgb.shape[:2]}, depth {depth_m.shape} and camera "
                             f"{(camera.height, camera.width)} must have one size")
        pts, valid = world_points(depth_m, camera)
        if segmentation is not None:
            seg = segmentation
        elif getattr(self.segmenter, "accepts_points", False):  # it back-projects the same depth: give it the points
            seg = self.segmenter(rgb, depth_m, camera, gt_mask=gt_mask, points=(pts, valid))
        else:
            seg = self.segmenter(rgb, depth_m, camera, gt_mask=gt_mask)
        ws = self.workspace
        keep, boxes, vis_boxes, obj_pts = [], [], [], []
        for k, m in enumerate(seg.masks):
            p = masked_points(pts, m & valid)
            if len(p) < 3:
                continue  # no depth: cannot place it in 3D
            keep.append(k)
            # visible extent: heightmap crops / grasps (as in training); amodal: the scene graph's boxes
            vis, amodal = object_boxes(p, ws, camera_pos=camera.pos if self.amodal_boxes else None)
            vis_boxes.append(vis)
            boxes.append(amodal if self.amodal_boxes else vis)
            obj_pts.append(p)
        masks = seg.masks[keep]
        boxes_a = np.asarray(boxes, np.float64).reshape(-1, 6)
        vis_a = np.asarray(vis_boxes, np.float64).reshape(-1, 6)
        labels = np.zeros(depth_m.shape, np.int32)
        for i, m in enumerate(masks):
            labels[m] = i + 1
        hm, lab = scene_heightmap(pts, valid, ws, self.spec, labels=labels)
        heightmaps = np.stack([object_heightmap(hm, lab, i + 1, b, ws, self.spec) for i, b in enumerate(vis_a)]) \
            if len(vis_a) else np.zeros((0, self.spec.crop, self.spec.crop), np.float32)
        grasps = self.grasper(obj_pts, heightmaps, vis_a, ws)
        visual = None
        if self.encoder is not None:
            crops = masked_crops(rgb, masks, self.encoder.crop_size)
            visual = self.encoder.encode(crops, self.batch_size)
        objects = []
        for i, b in enumerate(boxes_a):
            (x, y, z), _ = ws.metric_box(b)
            g = None
            if grasps is not None:
                g = _image_grasp(camera, grasps[i], float(obj_pts[i][:, 2].max()))
            objects.append(SceneObject(id=i + 1, instance=UNKNOWN, category=UNKNOWN, color=UNKNOWN, material=UNKNOWN,
                                       box=tuple(float(v) for v in b), pose=(float(x), float(y), float(z), 0.0),
                                       bbox2d=pixel_box(masks[i]),
                                       grasp=g))
        gt_ids = seg.gt_ids[keep] if seg.gt_ids is not None else None
        return PerceivedScene(objects=tuple(objects), workspace=ws, scene_id=scene_id, visual=visual, grasps=grasps,
                              masks=masks, heightmaps=heightmaps, scores=seg.scores[keep], gt_ids=gt_ids)


def _image_grasp(camera: Camera, g: np.ndarray, top: float) -> Grasp:
    x, y, phi, w, q = (float(v) for v in g)
    z = max(top - min(0.02, 0.5 * top), 0.004)
    uv, _ = camera.project(np.array([[x, y, z], [x + 0.02 * math.cos(phi), y + 0.02 * math.sin(phi), z]]))
    ang = math.atan2(uv[1, 1] - uv[0, 1], uv[1, 0] - uv[0, 0])
    return Grasp(float(uv[0, 0]), float(uv[0, 1]), ang, w, q, (x, y, z))
