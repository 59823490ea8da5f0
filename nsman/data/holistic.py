"""Closed-VQA batches for the holistic baselines: (image feature map, question words, answer class).

:class:`HolisticDataModule` reads the question records of the closed VQA tasks (Count, Exist, Compare
Number, Compare Attribute, Query: REF and Grasp answers are object ids, which a holistic model cannot
name) and the split's cached whole-image feature maps (:mod:`nsman.data.image_features`, extracted on
demand). From the training split it builds

- ``word_vocab``: ``<PAD>``, ``<UNK>``, then every word of the training questions (sorted);
- ``answer_vocab``: every training answer as its JSON text (``"yes"``, ``2``, ``"ceramic"``), most
  frequent first; an eval answer outside it keeps class -1 (always wrong).

Both are saved in the trained checkpoint (the module stores them in its config), so evaluation needs
no other file. ``n_scenes`` limits the training scenes (sample-efficiency runs).
"""

from __future__ import annotations

import json
import random
from collections import Counter
from typing import Any

import lightning.pytorch as pl
import torch
from torch.utils.data import DataLoader

from nsman.data.image_features import ensure_image_features, load_image_features
from nsman.scene.dataset import load_questions

CLOSED_TASKS: tuple[str, ...] = ("count", "exist", "compare_number", "compare_attribute", "query")
WORD_SPECIALS: tuple[str, ...] = ("<PAD>", "<UNK>")


def answer_key(answer: Any) -> str:
    return json.dumps(answer, sort_keys=True)


def build_word_vocab(records: list[dict]) -> list[str]:
    return list(WORD_SPECIALS) + sorted({w.lower() for r in records for w in r["words"]} - set(WORD_SPECIALS))


def build_answer_vocab(records: list[dict]) -> list[str]:
    counts = Counter(answer_key(r["answer"]) for r in records)
    return [a for a, _ in sorted(counts.items(), key=lambda kv: (-kv[1], kv[0]))]


def encode_words(records: list[dict], vocab: list[str]) -> tuple[torch.Tensor, torch.Tensor]:
    """(B, T) word ids (0 pads, 1 unknown), (B,) lengths."""
    index = {w: i for i, w in enumerate(vocab)}
    rows = [[index.get(w.lower(), 1) for w in r["words"]] or [1] for r in records]
    lengths = torch.tensor([len(x) for x in rows])
    out = torch.zeros(len(rows), int(lengths.max()) if rows else 1, dtype=torch.long)
    for b, x in enumerate(rows):
        out[b, : len(x)] = torch.tensor(x)
    return out, lengths


def closed(records: list[dict], tasks=CLOSED_TASKS) -> list[dict]:
    return [r for r in records if r["task"] in tasks]


class HolisticDataModule(pl.LightningDataModule):
    def __init__(self, dataset_dir: str, encoder: str = "efficientnet_lite0", image_size=(240, 320),
                 encoder_weights: str | None = None, batch_size: int = 64, eval_batch_size: int = 256,
                 n_scenes: int | None = None, n_questions: int | None = None, seed: int = 0,
                 train_split: str = "train", eval_splits=("val",), tasks=CLOSED_TASKS):
        super().__init__()
        self.dataset_dir, self.encoder = dataset_dir, encoder
        self.image_size, self.encoder_weights = tuple(image_size), encoder_weights
        self.batch_size, self.eval_batch_size = batch_size, eval_batch_size
        self.n_scenes, self.n_questions, self.seed = n_scenes, n_questions, seed
        self.train_split, self.eval_splits, self.tasks = train_split, tuple(eval_splits), tuple(tasks)
        self.features: dict[str, Any] = {}
        self.train_records: list[dict] = []
        self.eval_records: dict[str, list[dict]] = {}
        self.word_vocab: list[str] = []
        self.answer_vocab: list[str] = []

    @property
    def feature_shape(self) -> tuple[int, int, int]:
        return self.features[self.train_split].shape

    def load_split(self, split: str):
        if split not in self.features:
            path = ensure_image_features(self.dataset_dir, self.encoder, [split], self.image_size, self.encoder_weights)[split]
            self.features[split] = load_image_features(path)
        return self.features[split]

    def setup(self, stage: str | None = None) -> None:
        if self.train_records:
            return
        self.load_split(self.train_split)
        recs = closed(load_questions(self.dataset_dir, self.train_split), self.tasks)
        if self.n_scenes is not None:
            scenes = sorted({r["scene_id"] for r in recs})
            keep = set(random.Random(self.seed).sample(scenes, min(int(self.n_scenes), len(scenes))))
            recs = [r for r in recs if r["scene_id"] in keep]
        if self.n_questions is not None and self.n_questions < len(recs):
            recs = random.Random(self.seed).sample(recs, int(self.n_questions))
        self.train_records = recs
        self.word_vocab = build_word_vocab(recs)
        self.answer_vocab = build_answer_vocab(recs)
        for split in self.eval_splits:
            self.load_split(split)
            self.eval_records[split] = closed(load_questions(self.dataset_dir, split), self.tasks)

    def collate(self, split: str):
        feats = self.features[split]
        answers = {a: i for i, a in enumerate(self.answer_vocab)}

        def fn(records: list[dict]) -> dict[str, Any]:
            words, lengths = encode_words(records, self.word_vocab)
            return {"feats": feats.maps[[feats.row[r["scene_id"]] for r in records]].float(),
                    "words": words, "lengths": lengths,
                    "answer": torch.tensor([answers.get(answer_key(r["answer"]), -1) for r in records]),
                    "records": records}
        return fn

    def train_dataloader(self) -> DataLoader:
        return DataLoader(self.train_records, batch_size=self.batch_size, shuffle=True,
                          collate_fn=self.collate(self.train_split))

    def val_dataloader(self) -> list[DataLoader]:
        return [DataLoader(self.eval_records[s], batch_size=self.eval_batch_size, collate_fn=self.collate(s))
                for s in self.eval_splits]
