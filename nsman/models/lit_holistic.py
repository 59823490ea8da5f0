"""Stage ``holistic``: a holistic VQA baseline (SAN, RN or FiLM) trained end to end on closed VQA.

``python train.py stage=holistic model=san|rn|film data=mini``: image feature map + question -> one
class of the closed answer vocabulary (cross-entropy). The network is ``net``, a partial of one of
:mod:`nsman.models.components.baselines` (``configs/model/<name>.yaml``); this module completes it with
the vocabulary sizes and the feature map's shape, which the datamodule
(:class:`nsman.data.holistic.HolisticDataModule`) builds from the training split at ``setup`` and this
module writes into its stored config (``module.word_vocab``, ``module.answer_vocab``,
``module.feature_shape``): the checkpoint rebuilds the model alone (:func:`nsman.checkpoint.load_module`).

Metric: ``val/acc`` (top-1 answer accuracy on the closed val questions). Evaluation:
``python eval.py task=vqa model=<name> split=val|gen_test`` (:meth:`LitHolistic.vqa_predictor`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import torch
from torch import nn
from torchmetrics import MeanMetric

from nsman.data.holistic import CLOSED_TASKS, encode_words
from nsman.models.base import NSManModule
from nsman.models.fit_timer import FitTimer


class LitHolistic(FitTimer, NSManModule):
    def __init__(self, net: Any, name: str = "holistic", title: str | None = None, word_vocab: list[str] | None = None,
                 answer_vocab: list[str] | None = None, feature_shape: list[int] | None = None,
                 lr: float = 5e-4, weight_decay: float = 0.0, grad_clip: float | None = None,
                 warmup_epochs: int = 0, warmup_start: float = 0.1, eval_splits=("val",), num_threads: int | None = 1):
        super().__init__()
        self.save_hyperparameters(ignore=["net"])
        if num_threads:
            torch.set_num_threads(num_threads)
        self._make_net = net
        self.word_vocab, self.answer_vocab = word_vocab, answer_vocab
        self.eval_splits = tuple(eval_splits)
        self.acc = nn.ModuleDict({s: MeanMetric() for s in self.eval_splits})
        self.net: nn.Module | None = None
        if word_vocab is not None and answer_vocab is not None and feature_shape is not None:
            self._build(list(word_vocab), list(answer_vocab), tuple(feature_shape))

    def _build(self, words: list[str], answers: list[str], shape: tuple[int, int, int]) -> None:
        self.word_vocab, self.answer_vocab, self.feature_shape = words, answers, tuple(int(s) for s in shape)
        self.answers = [json.loads(a) for a in answers]
        self.net = self._make_net(n_words=len(words), n_answers=len(answers), in_channels=shape[0], grid=tuple(shape[1:]))

    def setup(self, stage: str | None = None) -> None:
        if self.net is not None:
            return
        dm = self.trainer.datamodule
        self._build(dm.word_vocab, dm.answer_vocab, dm.feature_shape)
        if self.run_config is not None:  # the checkpoint must rebuild these
            self.run_config = {**self.run_config, "module": {**self.run_config["module"], "word_vocab": self.word_vocab,
                                                             "answer_vocab": self.answer_vocab,
                                                             "feature_shape": list(self.feature_shape)}}

    def forward(self, feats, words, lengths):
        return self.net(feats, words, lengths)

    # ------------------------------------------------------------------ lightning
    def training_step(self, batch, _):
        logits = self(batch["feats"], batch["words"], batch["lengths"])
        loss = nn.functional.cross_entropy(logits, batch["answer"], ignore_index=-1)
        self.log("train/loss", loss, batch_size=len(batch["answer"]), prog_bar=True)
        return loss

    def validation_step(self, batch, _, dataloader_idx: int = 0):
        split = self.eval_splits[dataloader_idx]
        pred = self(batch["feats"], batch["words"], batch["lengths"]).argmax(-1)
        for ok in (pred == batch["answer"]).tolist():
            self.acc[split].update(float(ok))
        self.log(f"{split}/acc", self.acc[split], batch_size=len(pred), add_dataloader_idx=False, prog_bar=True)

    def configure_optimizers(self):
        h = self.hparams
        opt = torch.optim.Adam(self.parameters(), lr=h.lr, weight_decay=h.weight_decay)
        if not h.warmup_epochs:
            return opt
        # RN: learning-rate warm-up (mesnico: 5e-6 doubled every 20 epochs up to 5e-4), here linear per epoch
        warm = int(h.warmup_epochs)
        start = float(h.warmup_start)
        sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda e: min(1.0, start + (1 - start) * e / warm))
        return {"optimizer": opt, "lr_scheduler": {"scheduler": sched, "interval": "epoch"}}

    def configure_gradient_clipping(self, optimizer, gradient_clip_val=None, gradient_clip_algorithm=None):
        clip = self.hparams.grad_clip or gradient_clip_val
        if clip:
            self.clip_gradients(optimizer, gradient_clip_val=clip, gradient_clip_algorithm="norm")

    # ------------------------------------------------------------------ inference
    @torch.no_grad()
    def predict_answers(self, records: list[dict], features, batch_size: int = 256) -> list[Any]:
        """The predicted answer (a JSON value of the answer vocabulary) of every record, whose scene's
        map is in ``features`` (:class:`~nsman.data.image_features.ImageFeatures`)."""
        assert self.net is not None, "untrained module: no vocabulary yet"
        self.eval()
        out: list[Any] = []
        for i in range(0, len(records), batch_size):
            chunk = records[i:i + batch_size]
            words, lengths = encode_words(chunk, self.word_vocab)
            feats = features.maps[[features.row[r["scene_id"]] for r in chunk]].float()
            out.extend(self.answers[j] for j in self(feats, words, lengths).argmax(-1).tolist())
        return out

    @classmethod
    def vqa_predictor(cls, cfg) -> HolisticPredictor:
        """``eval.py task=vqa model=<name>``: the model of ``<ckpt_dir>/<name>.ckpt`` (or ``task.model_ckpt``)."""
        from nsman.checkpoint import load_module, require_file

        name = cfg.model.get("name", "holistic")
        path = cfg.task.get("model_ckpt") or str(Path(cfg.paths.ckpt_dir) / f"{name}.ckpt")
        module = load_module(require_file(path, "task.model_ckpt",
                                          f"train it first: python train.py stage=holistic model={name} data={cfg.data.name}"))
        return HolisticPredictor(module.hparams.title or name, module, path, cfg.paths.dataset_dir)


class HolisticPredictor:
    """A trained holistic model answering question records (closed VQA only: REF is not answered)."""

    answers_ref = False

    def __init__(self, name: str, module: LitHolistic, checkpoint: str, dataset_dir: str):
        self.name, self.module, self.checkpoint, self.dataset_dir = name, module, checkpoint, dataset_dir
        dm = module.run_config.get("datamodule", {}) if module.run_config else {}
        self.encoder = dm.get("encoder", "efficientnet_lite0")
        self.image_size = tuple(dm.get("image_size", (240, 320)))

    def predict(self, records: list[dict], split: str) -> list[Any]:
        from nsman.data.image_features import ensure_image_features, load_image_features

        feats = load_image_features(ensure_image_features(self.dataset_dir, self.encoder, [split], self.image_size)[split])
        live = [r for r in records if r["task"] in CLOSED_TASKS]
        got = dict(zip((r["id"] for r in live), self.module.predict_answers(live, feats)))
        return [got.get(r["id"]) for r in records]
