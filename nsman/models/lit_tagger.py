"""Stage ``tagger``: fine-tune the concept tagger on a small split of tagged questions.

``python train.py stage=tagger datamodule.n_samples=500 [model.arch=gru] [model.text_model=minilm]``.
Metric: entity-level F1 per evaluation split, logged ``val/f1`` and ``gen_test/f1``.

Speed (CPU, one thread): ``precision="bf16"`` runs the transformer under bf16 autocast (training and
:meth:`LitTagger.predict_tags`; AMX CPUs), the optimiser is the fused AdamW, ``lr_schedule="linear"``
warms up over the first 10% of steps and decays linearly to 0 (few epochs at a higher rate), and
:meth:`LitTagger.predict_tags` sorts questions by length so a batch is padded to its own length only.
``augment`` swaps, with that probability per concept phrase, a training phrase for another phrase of
the same tag seen in the training sample (word-level augmentation; no vocabulary file is read).
"""

from __future__ import annotations

import contextlib
import random
from collections import defaultdict

import torch
from torch import nn

from nsman.models.base import NSManModule
from nsman.models.components.tagger import TAGGERS, decode
from nsman.models.components.tags import TAGS, EntityF1, spans_of, tag_ids

DEFAULT_LR = {"transformer": 1.5e-4, "gru": 3e-3}


class LitTagger(NSManModule):
    def __init__(
        self,
        arch: str = "transformer",
        text_model: str = "minilm",
        hidden: int = 128,
        lr: float | None = None,
        weight_decay: float = 0.01,
        eval_splits: tuple[str, ...] | list[str] = ("val", "gen_test"),
        num_threads: int | None = 1,
        freeze_embeddings: bool = False,
        precision: str = "32",
        lr_schedule: str | None = None,
        warmup: float = 0.1,
        augment: float = 0.0,
        seed: int = 0,
    ):
        super().__init__()
        self.save_hyperparameters()
        if num_threads:
            torch.set_num_threads(num_threads)
        if arch not in TAGGERS:
            raise ValueError(f"model.arch={arch!r}: choose one of {', '.join(TAGGERS)}")
        kwargs = ({"text_model": text_model, "freeze_embeddings": freeze_embeddings} if arch == "transformer"
                  else {"hidden": hidden})
        self.net = TAGGERS[arch](**kwargs)
        self.tags = list(TAGS)  # stored in hparams too (labels of the head)
        self.eval_splits = tuple(eval_splits)
        self.f1 = nn.ModuleDict({s: EntityF1() for s in self.eval_splits})
        if precision not in ("32", "bf16"):
            raise ValueError(f"model.precision={precision!r}: choose 32 or bf16")
        if lr_schedule not in (None, "linear"):
            raise ValueError(f"model.lr_schedule={lr_schedule!r}: choose null or linear")
        self._phrases: dict[str, list[tuple[str, ...]]] | None = None  # training phrases per tag (augment)
        self._rng = random.Random(seed)

    def _autocast(self):
        """bf16 autocast around the transformer when ``precision="bf16"`` (a no-op for the GRU)."""
        if self.hparams.get("precision", "32") != "bf16" or self.hparams.arch != "transformer":
            return contextlib.nullcontext()
        dev = next(self.net.parameters()).device.type
        return torch.autocast(dev, dtype=torch.bfloat16)

    def forward(self, words: list[list[str]]) -> tuple[torch.Tensor, torch.Tensor]:
        return self.net(words)

    @torch.no_grad()
    def predict_tags(self, words: list[list[str]], batch_size: int = 256) -> list[list[str]]:
        """Tags per word list, in input order; batches are formed over length-sorted lists (less padding)."""
        order = sorted(range(len(words)), key=lambda i: (sum(len(w) for w in words[i]) + len(words[i]), i))
        out: list[list[str]] = [[] for _ in words]
        for k in range(0, len(order), batch_size):
            idx = [i for i in order[k:k + batch_size] if words[i]]
            if not idx:
                continue
            chunk = [list(words[i]) for i in idx]
            with self._autocast():
                logits, valid = self.net(chunk)
            for i, t in zip(idx, decode(logits.float(), valid, [len(w) for w in chunk])):
                out[i] = t
        return out

    # ------------------------------------------------------------------ training
    def _training_phrases(self) -> dict[str, list[tuple[str, ...]]]:
        """Concept phrases of the training sample per tag (what ``augment`` swaps in)."""
        if self._phrases is None:
            seen: dict[str, set[tuple[str, ...]]] = defaultdict(set)
            dm = getattr(self.trainer, "datamodule", None) if self._trainer is not None else None
            for r in getattr(dm, "train_records", None) or []:
                for s, e, t in spans_of(r["tags"]):
                    seen[t].add(tuple(r["words"][s:e]))
            self._phrases = {t: sorted(v) for t, v in seen.items()}
        return self._phrases

    def _augment(self, record: dict) -> tuple[list[str], list[str]]:
        """``record``'s words and tags with some concept phrases replaced by training phrases of the same tag."""
        words, tags = list(record["words"]), list(record["tags"])
        p = self.hparams.get("augment", 0.0)
        if not p:
            return words, tags
        phrases = self._training_phrases()
        for s, e, t in reversed(spans_of(tags)):  # right to left: earlier spans keep their positions
            pool = phrases.get(t)
            if pool and self._rng.random() < p:
                new = list(self._rng.choice(pool))
                words[s:e] = new
                tags[s:e] = [f"B-{t}"] + [f"I-{t}"] * (len(new) - 1)
        return words, tags

    def _loss(self, batch: list[dict]) -> torch.Tensor:
        pairs = [self._augment(r) if self.training else (r["words"], r["tags"]) for r in batch]
        words = [w for w, _ in pairs]
        with self._autocast():
            logits, valid = self.net(words)
        logits = logits.float()
        target = torch.full(valid.shape, -100, dtype=torch.long, device=logits.device)
        for b, (_, tags) in enumerate(pairs):
            target[b, : len(tags)] = torch.tensor(tag_ids(tags), device=logits.device)
        target = target.masked_fill(~valid, -100)
        return nn.functional.cross_entropy(logits.flatten(0, 1), target.flatten(), ignore_index=-100)

    def training_step(self, batch: list[dict], _):
        loss = self._loss(batch)
        self.log("train/loss", loss, batch_size=len(batch), prog_bar=True)
        return loss

    def validation_step(self, batch: list[dict], _, dataloader_idx: int = 0):
        split = self.eval_splits[dataloader_idx]
        pred = self.predict_tags([r["words"] for r in batch])
        self.f1[split].update(pred, [r["tags"] for r in batch])
        self.log(f"{split}/f1", self.f1[split], batch_size=len(batch), add_dataloader_idx=False, prog_bar=True)

    def configure_optimizers(self):
        lr = self.hparams.lr or DEFAULT_LR[self.hparams.arch]
        params = [p for p in self.parameters() if p.requires_grad]
        # fused AdamW: one kernel over all parameters (4x faster than the for-loop step on one CPU thread)
        fused = all(p.device.type in ("cpu", "cuda") and p.dtype in (torch.float32, torch.bfloat16) for p in params)
        opt = torch.optim.AdamW(params, lr=lr, weight_decay=self.hparams.weight_decay, fused=fused or None)
        if self.hparams.get("lr_schedule") != "linear":
            return opt
        total = max(1, int(self.trainer.estimated_stepping_batches))
        warm = max(1, int(round(self.hparams.get("warmup", 0.1) * total)))

        def factor(step: int) -> float:
            return (step + 1) / warm if step < warm else max(0.0, (total - step) / max(1, total - warm))

        sched = torch.optim.lr_scheduler.LambdaLR(opt, factor)
        return {"optimizer": opt, "lr_scheduler": {"scheduler": sched, "interval": "step"}}
