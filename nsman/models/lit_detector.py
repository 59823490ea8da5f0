"""Stage ``detector``: torchvision Mask R-CNN (one class, "object") trained from scratch on the synthetic
instance masks (``python train.py stage=detector``). ``backbone=resnet50`` is the paper's setting
(``maskrcnn_resnet50_fpn``, weights=None); ``resnet18`` (FPN) is the light CPU variant. Validation
logs mask recall/precision at IoU >= 0.5 (``val/recall``, ``val/precision``)."""

from __future__ import annotations

import numpy as np
import torch

from nsman.models.base import NSManModule


def build_maskrcnn(backbone: str = "resnet18", min_size: int = 240, max_size: int = 320, num_classes: int = 2,
                   detections: int = 30):
    from torchvision.models.detection import MaskRCNN, maskrcnn_resnet50_fpn
    from torchvision.models.detection.backbone_utils import resnet_fpn_backbone

    kw = dict(min_size=min_size, max_size=max_size, box_detections_per_img=detections)
    if backbone == "resnet50":
        return maskrcnn_resnet50_fpn(weights=None, weights_backbone=None, num_classes=num_classes, **kw)
    bb = resnet_fpn_backbone(backbone_name=backbone, weights=None, trainable_layers=5)
    return MaskRCNN(bb, num_classes=num_classes, **kw)


class LitDetector(NSManModule):
    def __init__(self, backbone: str = "resnet18", min_size: int = 240, max_size: int = 320, lr: float = 0.01,
                 momentum: float = 0.9, weight_decay: float = 1e-4, score_threshold: float = 0.5):
        super().__init__()
        self.save_hyperparameters()
        self.net = build_maskrcnn(backbone, min_size, max_size)

    def training_step(self, batch, _):
        images, targets = batch
        losses = self.net(list(images), list(targets))
        loss = sum(losses.values())
        self.log("train/loss", loss, prog_bar=True, batch_size=len(images))
        for k, v in losses.items():
            self.log(f"train/{k}", v, batch_size=len(images))
        return loss

    def validation_step(self, batch, _):
        from nsman.perception.matching import match

        images, targets = batch
        outs = self.net(list(images))
        tp = n_pred = n_gt = 0
        for o, t in zip(outs, targets):
            keep = o["scores"] >= self.hparams.score_threshold
            pred = (o["masks"][keep, 0] >= 0.5).cpu().numpy()
            gt = t["masks"].bool().cpu().numpy()
            ids, _, _ = match(pred, gt, np.arange(1, len(gt) + 1))
            tp += int((ids >= 0).sum())
            n_pred += len(pred)
            n_gt += len(gt)
        self.log("val/recall", tp / max(n_gt, 1), prog_bar=True, batch_size=max(n_gt, 1))
        self.log("val/precision", tp / max(n_pred, 1), batch_size=max(n_pred, 1))

    def configure_optimizers(self):
        opt = torch.optim.SGD(self.parameters(), lr=self.hparams.lr, momentum=self.hparams.momentum,
                              weight_decay=self.hparams.weight_decay)
        return opt
