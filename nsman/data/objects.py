"""Per-detection attribute labels over a feature cache: the NS-VQA scene parser's training data.

:class:`ObjectAttributeDataModule` reads the split's feature cache
(``data/<name>/features/<encoder>-<segmentation>/<split>.pt``, the detections NS-MAN's grounders see)
and the ground-truth scene graphs; every detection matched to a ground-truth object (``object_ids`` >= 0)
becomes one example: input ``[visual ; box]``, labels the matched object's instance, category, colour
and material. The label vocabularies are the values met in the training split (sorted); the model
stores them in its checkpoint.
"""

from __future__ import annotations

import lightning.pytorch as pl
import torch
from torch.utils.data import DataLoader, TensorDataset

from nsman.checkpoint import require_file
from nsman.data.features import feature_cache_path, load_feature_cache
from nsman.scene.dataset import load_scenes

ATTRIBUTES: tuple[str, ...] = ("instance", "category", "color", "material")


def detection_inputs(feats) -> torch.Tensor:
    """(N, D + 6): a scene's detections as the attribute net reads them."""
    return torch.cat([feats.visual.float(), feats.boxes.float()], 1)


class ObjectAttributeDataModule(pl.LightningDataModule):
    def __init__(self, dataset_dir: str, encoder: str = "efficientnet_lite0", segmentation: str = "depth",
                 batch_size: int = 256, train_split: str = "train", eval_splits=("val",),
                 attributes=ATTRIBUTES, max_scenes: int | None = None):
        super().__init__()
        self.dataset_dir, self.encoder, self.segmentation = dataset_dir, encoder, segmentation
        self.batch_size, self.train_split, self.eval_splits = batch_size, train_split, tuple(eval_splits)
        self.attributes, self.max_scenes = tuple(attributes), max_scenes
        self.labels: dict[str, list[str]] = {}
        self.data: dict[str, TensorDataset] = {}

    def examples(self, split: str) -> tuple[torch.Tensor, dict[str, list[str]]]:
        """(inputs (M, D + 6), attribute values per matched detection) of a split."""
        path = feature_cache_path(self.dataset_dir, self.encoder, self.segmentation, split)
        require_file(path, None, f"extract it first: python scripts/extract_features.py encoder={self.encoder} "
                     f"segmentation={self.segmentation}")
        cache = load_feature_cache(path)
        sids = sorted(cache.scenes)[: self.max_scenes] if split == self.train_split and self.max_scenes else sorted(cache.scenes)
        scenes = load_scenes(self.dataset_dir, split, sids)
        xs, values = [], {a: [] for a in self.attributes}
        for sid in sids:
            f, gt = cache.scenes[sid], scenes[sid]
            by_id = {o.id: o for o in gt.objects}
            keep = [j for j, oid in enumerate(f.object_ids.tolist()) if oid in by_id]
            if not keep:
                continue
            xs.append(detection_inputs(f)[keep])
            for j in keep:
                obj = by_id[int(f.object_ids[j])]
                for a in self.attributes:
                    values[a].append(str(obj.instance if a == "instance" else obj.attribute(a)))
        return (torch.cat(xs) if xs else torch.zeros(0, cache.dim + 6)), values

    def setup(self, stage: str | None = None) -> None:
        if self.data:
            return
        x, vals = self.examples(self.train_split)
        self.labels = {a: sorted(set(v)) for a, v in vals.items()}
        self.input_dim = int(x.shape[1])
        self.data[self.train_split] = self._dataset(x, vals)
        for split in self.eval_splits:
            self.data[split] = self._dataset(*self.examples(split))

    def _dataset(self, x: torch.Tensor, vals: dict[str, list[str]]) -> TensorDataset:
        index = {a: {v: i for i, v in enumerate(self.labels[a])} for a in self.attributes}
        ys = [torch.tensor([index[a].get(v, -1) for v in vals[a]], dtype=torch.long) for a in self.attributes]
        return TensorDataset(x, *ys)

    def train_dataloader(self) -> DataLoader:
        return DataLoader(self.data[self.train_split], batch_size=self.batch_size, shuffle=True)

    def val_dataloader(self) -> list[DataLoader]:
        return [DataLoader(self.data[s], batch_size=4096) for s in self.eval_splits]
