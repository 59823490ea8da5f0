"""Stage ``tagger``: fine-tune the concept tagger on a small split of tagged questions.

``python train.py stage=tagger tagger.n_samples=500 [tagger.arch=gru] [tagger.text_model=minilm]``.
Metric: entity-level F1 per evaluation split, logged ``val/f1`` and ``gen_test/f1``.
"""

from __future__ import annotations

import torch
from torch import nn

from nsman.models.base import NSManModule
from nsman.models.components.tagger import TAGGERS, decode
from nsman.models.components.tags import TAGS, EntityF1, tag_ids

DEFAULT_LR = {"transformer": 1e-4, "gru": 3e-3}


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
    ):
        super().__init__()
        self.save_hyperparameters()
        if num_threads:
            torch.set_num_threads(num_threads)
        if arch not in TAGGERS:
            raise ValueError(f"tagger.arch={arch!r}: choose one of {', '.join(TAGGERS)}")
        kwargs = ({"text_model": text_model, "freeze_embeddings": freeze_embeddings} if arch == "transformer"
                  else {"hidden": hidden})
        self.net = TAGGERS[arch](**kwargs)
        self.tags = list(TAGS)  # stored in hparams too (labels of the head)
        self.eval_splits = tuple(eval_splits)
        self.f1 = nn.ModuleDict({s: EntityF1() for s in self.eval_splits})

    def forward(self, words: list[list[str]]) -> tuple[torch.Tensor, torch.Tensor]:
        return self.net(words)

    @torch.no_grad()
    def predict_tags(self, words: list[list[str]], batch_size: int = 256) -> list[list[str]]:
        out: list[list[str]] = []
        for i in range(0, len(words), batch_size):
            chunk = words[i:i + batch_size]
            nonempty = [w if w else ["?"] for w in chunk]
            logits, valid = self.net(nonempty)
            tags = decode(logits, valid, [len(w) for w in nonempty])
            out += [t if w else [] for t, w in zip(tags, chunk)]
        return out

    def _loss(self, batch: list[dict]) -> torch.Tensor:
        words = [r["words"] for r in batch]
        logits, valid = self.net(words)
        target = torch.full(valid.shape, -100, dtype=torch.long, device=logits.device)
        for b, r in enumerate(batch):
            target[b, : len(r["tags"])] = torch.tensor(tag_ids(r["tags"]), device=logits.device)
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
        return torch.optim.AdamW([p for p in self.parameters() if p.requires_grad], lr=lr, weight_decay=self.hparams.weight_decay)
