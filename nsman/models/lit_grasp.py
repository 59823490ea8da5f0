"""Stage ``grasp``: GR-ConvNet on per-object heightmaps, supervised by the analytic grasp maps
(``python train.py stage=grasp``). Validation: rectangle-metric accuracy (``val/acc``) on feasible
annotations."""

from __future__ import annotations

import numpy as np
import torch
from torch.nn import functional as F

from nsman.models.base import NSManModule
from nsman.perception.grconvnet import GRConvNet


class LitGrasp(NSManModule):
    def __init__(self, channels: int = 32, n_res: int = 5, dropout: float = 0.1, lr: float = 1e-3, cell: float = 0.004,
                 crop: int = 48, height_scale: float = 0.3, flip_augment: bool = True, pos_weight: float = 20.0):
        super().__init__()
        self.save_hyperparameters()
        self.net = GRConvNet(1, channels, n_res, dropout)

    def forward(self, heightmaps: torch.Tensor) -> dict[str, torch.Tensor]:
        return self.net((heightmaps / self.hparams.height_scale)[:, None])

    def _loss(self, out, t):
        q = F.binary_cross_entropy_with_logits(out["quality"], t[:, 0], pos_weight=torch.tensor(self.hparams.pos_weight))
        m = t[:, 0] > 0
        reg = sum(F.smooth_l1_loss(out[k][m], t[:, i][m]) for i, k in ((1, "cos"), (2, "sin"), (3, "width"))) if m.any() else 0.0
        return q + reg

    def training_step(self, batch, _):
        h, t, _, _ = batch
        if self.hparams.flip_augment:
            from nsman.data.grasp_data import flip

            for axis in ("x", "y"):
                if torch.rand(()) < 0.5:
                    h, t = flip(h, t, axis)
        loss = self._loss(self(h), t)
        self.log("train/loss", loss, prog_bar=True)
        return loss

    def predict_world(self, heightmaps: torch.Tensor, boxes, workspace) -> np.ndarray:
        from nsman.perception.geometry import HeightmapSpec
        from nsman.perception.grasping import decode_to_world

        spec = HeightmapSpec(cell=self.hparams.cell, crop=self.hparams.crop)
        with torch.no_grad():
            return decode_to_world(self(heightmaps), np.asarray(boxes), workspace, spec)

    def validation_step(self, batch, _):
        from nsman.perception.grasping import rectangle_match
        from nsman.scene.graph import Workspace

        h, t, ann, boxes = batch
        out = self(h)
        self.log("val/loss", self._loss(out, t))
        pred = self.predict_world(h, boxes.numpy(), Workspace())
        ok = [rectangle_match(p, a) for p, a in zip(pred, ann.numpy()) if a[4] > 0]
        if ok:
            self.log("val/acc", float(np.mean(ok)), prog_bar=True, batch_size=len(ok))

    def configure_optimizers(self):
        return torch.optim.Adam(self.parameters(), lr=self.hparams.lr)
