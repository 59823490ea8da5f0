"""Per-split caches of scene-encoder outputs: the tensors the grounders train and run on.

One file per (dataset, encoder, segmentation, split):
``data/<name>/features/<encoder>-<segmentation>/<split>.pt``. It holds, per scene, the detected
objects' frozen visual features, their workspace-normalised 3D boxes estimated from depth, their
grasps, and the id of the ground-truth object each detection was matched to (-1: unmatched), so
that training labels and evaluation can be read off the ground-truth scene graph.

Writers are atomic (temp file + rename); :func:`load_feature_cache` validates and names the file
and field of any problem.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from nsman.checkpoint import InputError, atomic_torch_save, load_torch_file
from nsman.scene.graph import UNKNOWN, SceneGraph, SceneObject

FORMAT_VERSION = 1


class FeatureCacheError(InputError, ValueError):
    """A feature cache is missing or malformed; the message names the file and field."""


@dataclass
class SceneFeatures:
    scene_id: str
    object_ids: torch.Tensor  # (N,) long: matched ground-truth object id, -1 when unmatched
    visual: torch.Tensor  # (N, D) float: frozen visual features of the object crops
    boxes: torch.Tensor  # (N, 6) float: normalised 3D boxes (x, y, z, lx, ly, lz)
    grasps: torch.Tensor | None = None  # (N, 5) float: u_world, v_world, angle, width, quality

    def __len__(self) -> int:
        return int(self.object_ids.shape[0])


@dataclass
class FeatureCache:
    meta: dict[str, Any]  # encoder, dim, segmentation, dataset, split, crop, ...
    scenes: dict[str, SceneFeatures] = field(default_factory=dict)

    @property
    def dim(self) -> int:
        return int(self.meta["dim"])

    def __len__(self) -> int:
        return len(self.scenes)

    def __getitem__(self, scene_id: str) -> SceneFeatures:
        try:
            return self.scenes[scene_id]
        except KeyError:
            raise KeyError(f"scene {scene_id!r} is not in the feature cache ({self.meta.get('split')})") from None


def feature_cache_path(dataset_dir: str | Path, encoder: str, segmentation: str, split: str) -> Path:
    return Path(dataset_dir) / "features" / f"{encoder}-{segmentation}" / f"{split}.pt"


def save_feature_cache(cache: FeatureCache, path: str | Path) -> None:
    payload = {
        "version": FORMAT_VERSION,
        "meta": cache.meta,
        "scenes": {
            sid: {
                "object_ids": s.object_ids.long(),
                "visual": s.visual.to(torch.float16),
                "boxes": s.boxes.float(),
                "grasps": None if s.grasps is None else s.grasps.float(),
            }
            for sid, s in cache.scenes.items()
        },
    }
    atomic_torch_save(payload, path)


def load_feature_cache(path: str | Path) -> FeatureCache:
    path = Path(path)
    raw = load_torch_file(path, FeatureCacheError, "no such feature cache (run scripts/extract_features.py first)")
    version = raw.get("version") if isinstance(raw, dict) else None
    if type(version) is not int or version != FORMAT_VERSION:  # (a tensor's != is a tensor)
        raise FeatureCacheError(f"{path}: version: expected {FORMAT_VERSION}, got "
                                f"{f'{version!r:.40}' if isinstance(raw, dict) else type(raw).__name__}")
    meta = raw.get("meta")
    if not isinstance(meta, dict) or "dim" not in meta:
        raise FeatureCacheError(f"{path}: meta.dim: missing")
    dim = meta["dim"]
    if isinstance(dim, bool) or not isinstance(dim, int) or dim < 1:  # 'abc', nan: ValueError from int()
        raise FeatureCacheError(f"{path}: meta.dim: expected a positive integer, got {dim!r:.40}")
    raw_scenes = raw.get("scenes", {})
    if not isinstance(raw_scenes, dict):  # a list, None: AttributeError 'items'
        raise FeatureCacheError(f"{path}: scenes: expected a mapping scene id -> tensors, got {type(raw_scenes).__name__}")
    scenes = {}
    for sid, s in raw_scenes.items():
        where = f"{path}: scenes[{sid!r:.60}]"
        if not isinstance(s, dict) or not {"object_ids", "visual", "boxes"} <= s.keys():
            raise FeatureCacheError(f"{where}: needs object_ids, visual and boxes")
        ids, vis, boxes, grasps = s["object_ids"], s["visual"], s["boxes"], s.get("grasps")
        for name, t, ndim in (("object_ids", ids, 1), ("visual", vis, 2), ("boxes", boxes, 2), ("grasps", grasps, 2)):
            if name == "grasps" and t is None:
                continue
            if not isinstance(t, torch.Tensor) or t.dim() != ndim:  # a list, None, a 0-d tensor: AttributeError / IndexError
                got = f"a {t.dim()}-d tensor" if isinstance(t, torch.Tensor) else type(t).__name__
                raise FeatureCacheError(f"{where}.{name}: expected a {ndim}-d tensor, got {got}")
        n = ids.shape[0]
        if vis.shape != (n, dim):
            raise FeatureCacheError(f"{where}.visual: shape {tuple(vis.shape)}, expected ({n}, {dim})")
        if boxes.shape != (n, 6):
            raise FeatureCacheError(f"{where}.boxes: shape {tuple(boxes.shape)}, expected ({n}, 6)")
        if grasps is not None and grasps.shape != (n, 5):
            raise FeatureCacheError(f"{where}.grasps: shape {tuple(grasps.shape)}, expected ({n}, 5)")
        scenes[sid] = SceneFeatures(sid, ids.long(), vis.float(), boxes.float(), None if grasps is None else grasps.float())
    return FeatureCache(meta=meta, scenes=scenes)


def features_of(scene: SceneGraph, object_ids=None) -> SceneFeatures:
    """The feature row of a perceived scene (``SceneEncoder.encode``'s :class:`PerceivedScene`: a scene
    graph whose ``visual`` / ``grasps`` tensors travel with it): the one adapter from perception's
    output to what the grounders read. ``object_ids``: the ground-truth id each detection was matched
    to (feature caches; -1 unmatched); by default the scene's own ids (1..N in detection order)."""
    n = len(scene)
    ids = scene.ids if object_ids is None else object_ids
    visual = getattr(scene, "visual", None)
    grasps = getattr(scene, "grasps", None)
    return SceneFeatures(
        scene_id=scene.scene_id,
        object_ids=torch.as_tensor(ids, dtype=torch.long).reshape(n),
        visual=visual.float() if visual is not None else torch.zeros(n, 0),
        boxes=torch.as_tensor(scene.boxes, dtype=torch.float32).reshape(n, 6),
        grasps=None if grasps is None else torch.as_tensor(grasps, dtype=torch.float32).reshape(n, 5),
    )


UNMATCHED_ID0 = 1000  # ids of unmatched detections: 1000 + row (never a ground-truth id)


def detection_scene(feats: SceneFeatures, scene_id: str | None = None) -> SceneGraph:
    """The scene graph of cached detections: ids = matched ground-truth ids, boxes = estimated boxes.
    Attributes are unknown ("?"): only a NeuralBackend grounds this scene."""
    objs = []
    for j, (oid, box) in enumerate(zip(feats.object_ids.tolist(), feats.boxes.tolist())):
        oid = int(oid) if oid >= 0 else UNMATCHED_ID0 + j
        objs.append(SceneObject(id=oid, instance=UNKNOWN, category=UNKNOWN, color=UNKNOWN, material=UNKNOWN, box=tuple(box)))
    return SceneGraph(objects=tuple(objs), scene_id=scene_id or feats.scene_id)
