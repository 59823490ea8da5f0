"""Feature caches per split (``python scripts/extract_features.py data=mini encoder=efficientnet_lite0``).

For each scene of each split: run the :class:`SceneEncoder` (segmentation, boxes, grasps, frozen
visual features), match detections to ground-truth objects by mask IoU (Hungarian, IoU >= 0.5;
-1 = unmatched), and write ``data/<name>/features/<encoder>-<segmentation>/<split>.pt`` in the
format of :mod:`nsman.data.features`.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Any

import torch
from omegaconf import OmegaConf

from nsman.checkpoint import exit_on_input_error
from nsman.data.features import FeatureCache, feature_cache_path, features_of, save_feature_cache
from nsman.perception.matching import gt_masks, match
from nsman.perception.scene_encoder import SceneEncoder
from nsman.scene.dataset import camera_from_meta, load_meta, read_rgbd, scene_dirs, workspace_from_meta
from nsman.scene.io import load_scene

log = logging.getLogger(__name__)


def encoder_config(cfg: Any) -> dict:
    """The SceneEncoder config from the flat extract/eval config keys."""
    seg = OmegaConf.to_container(cfg.segmentation_params, resolve=True) if cfg.get("segmentation_params") else {}
    return {
        "segmentation": {"name": cfg.segmentation, **(seg.get(cfg.segmentation) or {})},
        "encoder": {"name": cfg.encoder, "weights_path": cfg.get("encoder_weights"), "crop_size": cfg.get("crop_size"),
                    "bf16": bool(cfg.get("bf16", True))},
        "grasp": {"name": cfg.get("grasp", "analytic"), "ckpt": cfg.get("grasp_ckpt")},
        "heightmap": OmegaConf.to_container(cfg.heightmap, resolve=True) if cfg.get("heightmap") else {},
        "batch_size": int(cfg.get("batch_size", 64)),
    }


def extract_split(encoder: SceneEncoder, dataset_dir: Path, split: str, camera, meta: dict, progress: bool = True,
                  limit: int | None = None, dataset_meta: dict | None = None) -> FeatureCache:
    """The feature cache of one split; with ``dataset_meta`` (meta.json) a split missing a scene folder
    is refused (:func:`scene_dirs`) rather than cached short."""
    from tqdm import tqdm

    dirs = scene_dirs(dataset_dir, split, limit, meta=dataset_meta)
    scenes = {}
    for d in tqdm(dirs, desc=f"features {split}", disable=not progress, unit="scene"):
        rgb, depth, mask = read_rgbd(d, with_mask=True)
        gt = load_scene(d / "scene.json")
        s = encoder.encode(rgb, depth, camera, gt_mask=mask, scene_id=gt.scene_id or d.name)
        ids = [o.id for o in gt.objects]
        if s.gt_ids is not None:
            obj_ids = s.gt_ids.astype(int)
        else:
            obj_ids, _, _ = match(s.masks, gt_masks(mask, ids), ids)
        scenes[s.scene_id] = features_of(s, obj_ids)
    return FeatureCache(meta=meta, scenes=scenes)


def run(cfg: Any) -> dict[str, str]:
    """Entry point of ``scripts/extract_features.py``; a bad input (meta.json, a scene folder missing from
    a split, an unreadable image or scene.json) ends it with one line naming the file, exit 2."""
    with exit_on_input_error():
        return _run(cfg)


def _run(cfg: Any) -> dict[str, str]:
    torch.set_num_threads(int(cfg.get("threads", 1)))
    dataset_dir = Path(cfg.dataset_dir)
    meta_ds = load_meta(dataset_dir)
    camera = camera_from_meta(meta_ds)
    for split in cfg.splits:  # every split complete before any work
        scene_dirs(dataset_dir, split, meta=meta_ds)
    ecfg = encoder_config(cfg)
    encoder = SceneEncoder(ecfg, workspace=workspace_from_meta(meta_ds))
    out = {}
    for split in cfg.splits:
        t0 = time.time()
        meta = {"encoder": cfg.encoder, "dim": encoder.encoder.dim, "segmentation": cfg.segmentation,
                "dataset": meta_ds.get("name", dataset_dir.name), "split": split, "crop": encoder.encoder.crop_size,
                "grasp": ecfg["grasp"]["name"], "heightmap": {"cell": encoder.spec.cell, "crop": encoder.spec.crop},
                "match_iou": 0.5, "bf16": ecfg["encoder"]["bf16"]}
        cache = extract_split(encoder, dataset_dir, split, camera, meta, progress=bool(cfg.get("progress", True)),
                              limit=cfg.get("limit"), dataset_meta=meta_ds)
        path = feature_cache_path(dataset_dir, cfg.encoder, cfg.segmentation, split)
        save_feature_cache(cache, path)
        n_obj = sum(len(s) for s in cache.scenes.values())
        matched = sum(int((s.object_ids >= 0).sum()) for s in cache.scenes.values())
        print(f"{split}: {len(cache)} scenes, {n_obj} objects ({matched} matched) -> {path} ({time.time() - t0:.1f} s)")
        out[split] = str(path)
    return out
