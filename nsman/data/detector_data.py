"""Mask R-CNN training data: RGB images with the simulator's instance masks (one class: object)."""

from __future__ import annotations

from pathlib import Path

import lightning.pytorch as pl
import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset

from nsman.scene.dataset import read_rgbd


class InstanceDataset(Dataset):
    def __init__(self, dataset_dir: str | Path, split: str, limit: int | None = None, min_area: int = 20, hflip: bool = False):
        from nsman.scene.dataset import scene_dirs

        self.dirs = scene_dirs(Path(dataset_dir), split, limit)
        self.min_area, self.hflip = min_area, hflip

    def __len__(self) -> int:
        return len(self.dirs)

    def __getitem__(self, i):
        rgb, _, mask = read_rgbd(self.dirs[i], with_mask=True)
        if self.hflip and torch.rand(()) < 0.5:
            rgb, mask = rgb[:, ::-1].copy(), mask[:, ::-1].copy()
        ids = [k for k in np.unique(mask).tolist() if k and (mask == k).sum() >= self.min_area]
        masks = np.stack([mask == k for k in ids]) if ids else np.zeros((0, *mask.shape), bool)
        boxes = []
        for m in masks:
            ys, xs = np.nonzero(m)
            boxes.append([xs.min(), ys.min(), xs.max() + 1, ys.max() + 1])
        target = {"boxes": torch.tensor(boxes, dtype=torch.float32).reshape(-1, 4),
                  "labels": torch.ones(len(ids), dtype=torch.int64),
                  "masks": torch.from_numpy(masks.astype(np.uint8))}
        return torch.from_numpy(rgb).permute(2, 0, 1).float() / 255.0, target


def _collate(batch):
    return tuple(zip(*batch))


class DetectorDataModule(pl.LightningDataModule):
    def __init__(self, dataset_dir: str, batch_size: int = 2, limit_train: int | None = None, limit_val: int | None = 10,
                 num_workers: int = 0, threads: int | None = None):
        super().__init__()
        self.save_hyperparameters()
        if threads:
            torch.set_num_threads(int(threads))  # CPU machines shared by several jobs

    def setup(self, stage=None):
        hp = self.hparams
        self.train_set = InstanceDataset(hp.dataset_dir, "train", hp.limit_train, hflip=True)
        self.val_set = InstanceDataset(hp.dataset_dir, "val", hp.limit_val)

    def train_dataloader(self):
        return DataLoader(self.train_set, batch_size=self.hparams.batch_size, shuffle=True, collate_fn=_collate,
                          num_workers=self.hparams.num_workers)

    def val_dataloader(self):
        return DataLoader(self.val_set, batch_size=2, collate_fn=_collate, num_workers=self.hparams.num_workers)
