"""Manipulation instruction-program pairs and replayed questions for the ``parser_manip`` stage.

The pairs are written by ``python scripts/manip_pairs.py data=<name>`` (tagged pick_and_place and
sort instructions of :mod:`nsman.questions.manipulation` on novel robot scenes, settled in the
robot's world) as two question-style jsonl files under the dataset:

- ``data/<name>/manip/train.jsonl``: the fine-tuning pairs (the paper: 10 pairs on each of 50 scenes);
- ``data/<name>/manip/held_out.jsonl``: pairs on further novel scenes, for the metric only.

:class:`ManipPairsDataModule` trains on the pairs plus ``replay`` questions of the dataset's training
split (so VQA and grasp parsing are kept) and validates on two splits: ``manip`` (the held-out
pairs) and ``val`` (``n_val`` questions of the dataset's val split). A missing pair file ends the run
with one line naming it and the command that writes it.
"""

from __future__ import annotations

import json
import random
from pathlib import Path

import lightning.pytorch as pl
from torch.utils.data import DataLoader

from nsman.checkpoint import MissingInput
from nsman.scene.dataset import load_questions

MAKE_PAIRS = "python scripts/manip_pairs.py data=<name>"
PAIR_FILES = {"train": "train.jsonl", "manip": "held_out.jsonl"}


def pairs_path(dataset_dir: str | Path, split: str, pairs_dir: str = "manip") -> Path:
    """``<dataset_dir>/<pairs_dir>/{train,held_out}.jsonl`` (``split``: train | manip)."""
    return Path(dataset_dir) / pairs_dir / PAIR_FILES[split]


def load_pairs(dataset_dir: str | Path, split: str, pairs_dir: str = "manip") -> list[dict]:
    path = pairs_path(dataset_dir, split, pairs_dir)
    if not path.is_file():
        name = Path(dataset_dir).name
        raise MissingInput(f"{path} does not exist; write the manipulation pairs first: "
                           f"{MAKE_PAIRS.replace('<name>', name)}")
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    for n, r in enumerate(rows, 1):
        missing = [k for k in ("id", "words", "tags", "program", "program_abstract", "args") if k not in r]
        if missing:
            raise MissingInput(f"{path}:{n}: record lacks {', '.join(missing)}; rewrite it: "
                               f"{MAKE_PAIRS.replace('<name>', Path(dataset_dir).name)}")
    return rows


def _as_list(batch: list[dict]) -> list[dict]:
    return batch


class ManipPairsDataModule(pl.LightningDataModule):
    def __init__(self, dataset_dir: str, pairs_dir: str = "manip", replay: int = 600, n_val: int | None = 500,
                 seed: int = 0, batch_size: int = 32, eval_batch_size: int = 256, train_split: str = "train",
                 val_split: str = "val"):
        super().__init__()
        self.dataset_dir, self.pairs_dir = dataset_dir, pairs_dir
        self.replay, self.n_val, self.seed = replay, n_val, seed
        self.batch_size, self.eval_batch_size = batch_size, eval_batch_size
        self.train_split, self.val_split = train_split, val_split
        self.pairs: list[dict] = []
        self.replayed: list[dict] = []
        self.eval_records: dict[str, list[dict]] = {}

    @property
    def eval_splits(self) -> tuple[str, ...]:
        return ("manip", "val")

    @property
    def train_records(self) -> list[dict]:
        return self.pairs + self.replayed

    def setup(self, stage: str | None = None) -> None:
        if self.eval_records:
            return
        self.pairs = load_pairs(self.dataset_dir, "train", self.pairs_dir)
        if self.replay:
            rows = load_questions(self.dataset_dir, self.train_split)
            random.Random(self.seed).shuffle(rows)
            self.replayed = rows[: int(self.replay)]
        val = load_questions(self.dataset_dir, self.val_split)
        random.Random(self.seed + 1).shuffle(val)
        self.eval_records = {"manip": load_pairs(self.dataset_dir, "manip", self.pairs_dir),
                             "val": val if self.n_val is None else val[: int(self.n_val)]}

    def train_dataloader(self) -> DataLoader:
        return DataLoader(self.train_records, batch_size=self.batch_size, shuffle=True, collate_fn=_as_list)

    def val_dataloader(self) -> list[DataLoader]:
        return [DataLoader(self.eval_records[s], batch_size=self.eval_batch_size, collate_fn=_as_list)
                for s in self.eval_splits]
