"""GR-ConvNet training data: per-object masked top-down heightmaps (from depth, ground-truth masks)
with target maps drawn from the analytic grasp annotations of scene.json.

Targets (GR-ConvNet convention): quality 1 on a disk of ``radius`` cells around the annotated grasp
centre (all 0 when the annotation is infeasible, quality 0), cos 2phi / sin 2phi and width /
WIDTH_SCALE on the same disk, 0 elsewhere. Augmentation (train): flips along x and y (phi mirrored).
"""

from __future__ import annotations

from pathlib import Path

import lightning.pytorch as pl
import numpy as np
import torch
from torch.utils.data import DataLoader, TensorDataset

from nsman.perception.geometry import (
    HeightmapSpec,
    object_box,
    object_heightmap,
    scene_heightmap,
    world_points,
    world_to_crop_cell,
)
from nsman.perception.grasping import WIDTH_SCALE
from nsman.scene.dataset import camera_from_meta, load_meta, read_rgbd, workspace_from_meta
from nsman.scene.io import load_scene


def build_grasp_samples(dataset_dir: str | Path, split: str, spec: HeightmapSpec, limit: int | None = None,
                        radius: float = 2.0, progress: bool = True):
    """-> heightmaps (M, C, C), targets (M, 4, C, C) [quality, cos, sin, width], annotations (M, 5) world, boxes (M, 6)."""
    from tqdm import tqdm

    from nsman.perception.grasping import annotated_grasp
    from nsman.scene.dataset import scene_dirs

    dataset_dir = Path(dataset_dir)
    meta = load_meta(dataset_dir)
    camera, ws = camera_from_meta(meta), workspace_from_meta(meta)
    C = spec.crop
    rr, cc = np.mgrid[0:C, 0:C]
    hms, tgts, anns, boxes = [], [], [], []
    for d in tqdm(scene_dirs(dataset_dir, split, limit), desc=f"grasp samples {split}", disable=not progress, unit="scene"):
        _, depth, mask = read_rgbd(d, with_mask=True)
        gt = load_scene(d / "scene.json")
        pts, valid = world_points(depth, camera)
        hm, lab = scene_heightmap(pts, valid, ws, spec, labels=mask.astype(np.int32))
        for o in gt.objects:
            p = pts[(mask == o.id) & valid]
            ann = annotated_grasp(camera, o)
            if len(p) < 3 or ann is None:
                continue
            box = object_box(p, ws)
            h = object_heightmap(hm, lab, o.id, box, ws, spec)
            t = np.zeros((4, C, C), np.float32)
            if ann[4] > 0:
                r, c = world_to_crop_cell(ann[0], ann[1], box, ws, spec)
                disk = (rr - r) ** 2 + (cc - c) ** 2 <= radius**2
                t[0][disk] = 1.0
                t[1][disk] = np.cos(2 * ann[2])
                t[2][disk] = np.sin(2 * ann[2])
                t[3][disk] = ann[3] / WIDTH_SCALE
            hms.append(h)
            tgts.append(t)
            anns.append(ann)
            boxes.append(box)
    return (torch.from_numpy(np.stack(hms)), torch.from_numpy(np.stack(tgts)),
            torch.from_numpy(np.stack(anns).astype(np.float32)), torch.from_numpy(np.asarray(boxes, np.float32)))


def flip(h: torch.Tensor, t: torch.Tensor, axis: str):
    """Mirror heightmaps (B, C, C) and targets (B, 4, C, C) along x (columns) or y (rows): phi -> pi - phi, so sin 2phi flips sign."""
    dim = -1 if axis == "x" else -2
    h, t = h.flip(dim), t.flip(dim).clone()
    t[:, 2] = -t[:, 2]
    return h, t


class GraspDataModule(pl.LightningDataModule):
    def __init__(self, dataset_dir: str, cell: float = 0.004, crop: int = 48, batch_size: int = 32,
                 limit_train: int | None = None, limit_val: int | None = None, radius: float = 2.0, num_workers: int = 0, threads: int | None = None):
        super().__init__()
        self.save_hyperparameters()
        if threads:
            torch.set_num_threads(int(threads))  # CPU machines shared by several jobs: fewer threads are often faster
        self.spec = HeightmapSpec(cell=cell, crop=crop)

    def setup(self, stage=None):
        if getattr(self, "train_set", None) is not None:
            return
        hp = self.hparams
        h, t, a, b = build_grasp_samples(hp.dataset_dir, "train", self.spec, hp.limit_train, hp.radius)
        self.train_set = TensorDataset(h, t, a, b)
        h, t, a, b = build_grasp_samples(hp.dataset_dir, "val", self.spec, hp.limit_val, hp.radius)
        self.val_set = TensorDataset(h, t, a, b)

    def train_dataloader(self):
        return DataLoader(self.train_set, batch_size=self.hparams.batch_size, shuffle=True, num_workers=self.hparams.num_workers)

    def val_dataloader(self):
        return DataLoader(self.val_set, batch_size=128, num_workers=self.hparams.num_workers)
