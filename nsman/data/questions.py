"""Question records (``data/<name>/questions/<split>.jsonl``) for the language-parser stages.

:class:`QuestionsDataModule` serves raw records (dicts, collated as lists): the tagger and the
parser tokenise inside their own modules. Training questions are a small diverse subset,
sampled uniformly over families and, within a family, over templates (least-used first), as the
paper's "small diverse split of the training data, sampling uniformly from all different
templates". Validation runs on every split in ``eval_splits`` (``val``, ``gen_test``).

``manip_pairs`` adds that many of the manipulation pairs (``data/<name>/manip/train.jsonl``, written by
``python scripts/manip_pairs.py``; :mod:`nsman.data.manip`) to the training records, for the tagger:
without them it never sees an instruction's destination ("... into the box") and tags "box" a category.
"""

from __future__ import annotations

import random
from collections import defaultdict

import lightning.pytorch as pl
from torch.utils.data import DataLoader

from nsman.data.manip import load_pairs
from nsman.scene.dataset import load_questions


def sample_uniform(records: list[dict], n: int | None, seed: int = 0, by: str = "template") -> list[dict]:
    """``n`` records sampled uniformly over templates (``by="template"``: every template once before
    any twice) or over families, then over templates within a family (``by="family"``).

    ``n=None`` or ``n >= len(records)`` returns all of them (shuffled).
    """
    if by not in ("template", "family"):
        raise ValueError(f"by must be 'template' or 'family', got {by!r}")
    rng = random.Random(seed)
    if n is None or n >= len(records):
        out = list(records)
        rng.shuffle(out)
        return out
    pools: dict[str, dict[str, list[dict]]] = defaultdict(lambda: defaultdict(list))
    for r in records:
        pools[r["template" if by == "template" else "family"]][r["template"]].append(r)
    for fam in pools.values():
        for pool in fam.values():
            rng.shuffle(pool)
    used: dict[str, int] = defaultdict(int)
    families = sorted(pools)
    out: list[dict] = []
    while len(out) < n:
        rng.shuffle(families)
        for fam in families:
            if len(out) >= n:
                break
            live = [t for t, pool in pools[fam].items() if pool]
            if not live:
                continue
            least = min(used[t] for t in live)
            tmpl = rng.choice(sorted(t for t in live if used[t] == least))
            used[tmpl] += 1
            out.append(pools[fam][tmpl].pop())
        families = [f for f in families if any(pools[f].values())]
    rng.shuffle(out)
    return out


def _as_list(batch: list[dict]) -> list[dict]:
    return batch


class QuestionsDataModule(pl.LightningDataModule):
    def __init__(
        self,
        dataset_dir: str,
        n_samples: int | None = None,
        seed: int = 0,
        batch_size: int = 32,
        eval_batch_size: int = 256,
        train_split: str = "train",
        eval_splits: tuple[str, ...] | list[str] = ("val", "gen_test"),
        n_eval: int | None = None,
        sample_by: str = "template",
        manip_pairs: int = 0,
        pairs_dir: str = "manip",
    ):
        super().__init__()
        self.dataset_dir = dataset_dir
        self.n_samples = n_samples
        self.seed = seed
        self.batch_size = batch_size
        self.eval_batch_size = eval_batch_size
        self.train_split = train_split
        self.eval_splits = tuple(eval_splits)
        self.n_eval = n_eval
        self.sample_by = sample_by
        self.manip_pairs, self.pairs_dir = int(manip_pairs or 0), pairs_dir
        self.train_records: list[dict] = []
        self.eval_records: dict[str, list[dict]] = {}

    def setup(self, stage: str | None = None) -> None:
        if not self.train_records:
            records = sample_uniform(load_questions(self.dataset_dir, self.train_split), self.n_samples, self.seed, self.sample_by)
            if self.manip_pairs > 0:  # a missing pair file: one line naming it and the command that writes it
                pairs = load_pairs(self.dataset_dir, "train", self.pairs_dir)
                records += random.Random(self.seed).sample(pairs, min(self.manip_pairs, len(pairs)))
                random.Random(self.seed).shuffle(records)
            self.train_records = records
        for split in self.eval_splits:
            if split not in self.eval_records:
                recs = load_questions(self.dataset_dir, split)
                if self.n_eval is not None and self.n_eval < len(recs):
                    recs = random.Random(self.seed).sample(recs, self.n_eval)
                self.eval_records[split] = recs

    def train_dataloader(self) -> DataLoader:
        return DataLoader(self.train_records, batch_size=self.batch_size, shuffle=True, collate_fn=_as_list)

    def val_dataloader(self) -> list[DataLoader]:
        return [DataLoader(self.eval_records[s], batch_size=self.eval_batch_size, collate_fn=_as_list) for s in self.eval_splits]
