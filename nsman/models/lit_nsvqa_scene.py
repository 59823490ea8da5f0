"""Stage ``nsvqa_scene``: NS-VQA's scene parser over our detections -> a symbolic scene graph.

``python train.py stage=nsvqa_scene data=mini``: per-object attribute classifiers
(:class:`~nsman.models.components.baselines.nsvqa_attributes.AttributeNet`) over the same detections
and frozen features as NS-MAN's grounders (:class:`nsman.data.objects.ObjectAttributeDataModule`),
cross-entropy per attribute (instance, category, colour, material). :meth:`LitNSVQAScene.scene_graph`
turns a scene's cached detections into a :class:`~nsman.scene.graph.SceneGraph` of predicted labels
with the depth-estimated 3-D boxes (ids: the matched ground-truth ids, as
:func:`nsman.data.features.detection_scene`), which our :class:`~nsman.dsl.backends.symbolic.SymbolicBackend`
executes: relations come from the boxes by the appendix heuristics, as NS-VQA's executor reads positions.

The label vocabularies and the input width are written into the stored config (``module.labels``,
``module.input_dim``), so the checkpoint rebuilds the model alone. Metric: ``val/acc`` (mean of the
attribute accuracies), ``val/acc_<attribute>``.
"""

from __future__ import annotations

import torch
from torch import nn
from torchmetrics import MeanMetric

from nsman.data.features import UNMATCHED_ID0, SceneFeatures
from nsman.data.objects import detection_inputs
from nsman.models.base import NSManModule
from nsman.models.components.baselines.nsvqa_attributes import AttributeNet
from nsman.models.fit_timer import FitTimer
from nsman.scene.graph import SceneGraph, SceneObject


class LitNSVQAScene(FitTimer, NSManModule):
    def __init__(self, labels: dict[str, list[str]] | None = None, input_dim: int | None = None, hidden: int = 256,
                 dropout: float = 0.1, lr: float = 2e-3, weight_decay: float = 1e-4, eval_splits=("val",),
                 num_threads: int | None = 1):
        super().__init__()
        self.save_hyperparameters()
        if num_threads:
            torch.set_num_threads(num_threads)
        self.eval_splits = tuple(eval_splits)
        self.net: AttributeNet | None = None
        self.labels: dict[str, list[str]] = {}
        self.metrics = nn.ModuleDict()
        if labels is not None and input_dim is not None:
            self._build({a: list(v) for a, v in labels.items()}, int(input_dim))

    def _build(self, labels: dict[str, list[str]], input_dim: int) -> None:
        self.labels, self.input_dim = labels, input_dim
        self.net = AttributeNet(input_dim, {a: len(v) for a, v in labels.items()}, self.hparams.hidden, self.hparams.dropout)
        self.metrics = nn.ModuleDict({f"{s}_{a}": MeanMetric() for s in self.eval_splits for a in labels})

    def setup(self, stage: str | None = None) -> None:
        if self.net is not None:
            return
        dm = self.trainer.datamodule
        self._build(dict(dm.labels), dm.input_dim)
        if self.run_config is not None:
            self.run_config = {**self.run_config, "module": {**self.run_config["module"], "labels": self.labels,
                                                             "input_dim": self.input_dim}}

    def feature_source(self) -> tuple[str, str]:
        dm = (self.run_config or {}).get("datamodule") or {}
        return dm.get("encoder", "efficientnet_lite0"), dm.get("segmentation", "depth")

    def training_step(self, batch, _):
        x, *ys = batch
        out = self.net(x)
        loss = sum(nn.functional.cross_entropy(out[a], y, ignore_index=-1) for a, y in zip(self.labels, ys))
        self.log("train/loss", loss, batch_size=len(x), prog_bar=True)
        return loss

    def validation_step(self, batch, _, dataloader_idx: int = 0):
        split = self.eval_splits[dataloader_idx]
        x, *ys = batch
        out = self.net(x)
        accs = []
        for a, y in zip(self.labels, ys):
            m = self.metrics[f"{split}_{a}"]
            for ok in (out[a].argmax(-1) == y).tolist():
                m.update(float(ok))
            self.log(f"{split}/acc_{a}", m, batch_size=len(x), add_dataloader_idx=False)
            accs.append((out[a].argmax(-1) == y).float().mean())
        self.log(f"{split}/acc", torch.stack(accs).mean(), batch_size=len(x), add_dataloader_idx=False, prog_bar=True)

    def configure_optimizers(self):
        return torch.optim.Adam(self.parameters(), lr=self.hparams.lr, weight_decay=self.hparams.weight_decay)

    # ------------------------------------------------------------------ inference
    @torch.no_grad()
    def predict_labels(self, feats: SceneFeatures) -> dict[str, list[str]]:
        self.eval()
        if len(feats) == 0:
            return {a: [] for a in self.labels}
        out = self.net(detection_inputs(feats))
        return {a: [self.labels[a][i] for i in out[a].argmax(-1).tolist()] for a in self.labels}

    def scene_graph(self, feats: SceneFeatures) -> SceneGraph:
        """The predicted structural scene graph of a scene's cached detections."""
        labels = self.predict_labels(feats)
        objs = []
        for j, (oid, box) in enumerate(zip(feats.object_ids.tolist(), feats.boxes.tolist())):
            objs.append(SceneObject(id=int(oid) if oid >= 0 else UNMATCHED_ID0 + j, instance=labels["instance"][j],
                                    category=labels["category"][j], color=labels["color"][j],
                                    material=labels["material"][j], box=tuple(box)))
        return SceneGraph(objects=tuple(objs), scene_id=feats.scene_id)
