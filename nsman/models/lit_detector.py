"""Stage ``detector``: torchvision Mask R-CNN (one class, "object") trained from scratch on the synthetic
instance masks (``python train.py stage=detector``). ``backbone=resnet50`` is the paper's setting
(``maskrcnn_resnet50_fpn``, weights=None); ``resnet18`` (FPN) is the light CPU variant. Validation
logs mask recall/precision at IoU >= 0.5 (``val/recall``, ``val/precision``)."""

from __future__ import annotations

import numpy as np
import torch

from nsman.models.base import NSManModule


def build_maskrcnn(backbone: str = "resnet18", min_size: int = 240, max_size: int = 320, num_classes: int = 2,
                   detections: int = 30, width: int = 64):
    """``resnet50``: torchvision's maskrcnn_resnet50_fpn (weights=None: trainable BatchNorm), the paper's
    detector. ``resnet18``: a light CPU variant, same architecture with a ResNet-18 FPN of ``width``
    channels (torchvision's heads are 256 wide: the 4-conv mask head alone costs ~60 GFLOP per image
    in training) and smaller RPN/ROI samples."""
    from torch import nn
    from torchvision.models import resnet18
    from torchvision.models.detection import MaskRCNN, maskrcnn_resnet50_fpn
    from torchvision.models.detection.backbone_utils import BackboneWithFPN
    from torchvision.models.detection.faster_rcnn import FastRCNNPredictor, TwoMLPHead
    from torchvision.models.detection.mask_rcnn import MaskRCNNHeads, MaskRCNNPredictor

    kw = dict(min_size=min_size, max_size=max_size, box_detections_per_img=detections)
    if backbone == "resnet50":
        return maskrcnn_resnet50_fpn(weights=None, weights_backbone=None, num_classes=num_classes, **kw)
    if backbone != "resnet18":
        raise ValueError(f"model.backbone: {backbone!r}; choose resnet18 (CPU) or resnet50 (paper)")
    body = resnet18(weights=None, norm_layer=nn.BatchNorm2d)  # from scratch: BatchNorm must train
    bb = BackboneWithFPN(body, {"layer1": "0", "layer2": "1", "layer3": "2", "layer4": "3"}, [64, 128, 256, 512], width)
    return MaskRCNN(bb, num_classes=None, box_head=TwoMLPHead(width * 7 * 7, 256), box_predictor=FastRCNNPredictor(256, num_classes),
                    mask_head=MaskRCNNHeads(width, [width] * 4, 1), mask_predictor=MaskRCNNPredictor(width, width, num_classes),
                    rpn_pre_nms_top_n_train=600, rpn_post_nms_top_n_train=300, rpn_pre_nms_top_n_test=300,
                    rpn_post_nms_top_n_test=150, rpn_batch_size_per_image=128, box_batch_size_per_image=128, **kw)


class LitDetector(NSManModule):
    def __init__(self, backbone: str = "resnet18", min_size: int = 240, max_size: int = 320, lr: float = 3e-4,
                 weight_decay: float = 1e-4, score_threshold: float = 0.5, width: int = 64):
        super().__init__()
        self.save_hyperparameters()
        self.net = build_maskrcnn(backbone, min_size, max_size, width=width)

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
        return torch.optim.AdamW(self.parameters(), lr=self.hparams.lr, weight_decay=self.hparams.weight_decay)
