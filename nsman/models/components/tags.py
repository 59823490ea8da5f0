"""Concept tags (IOB over words): spans, the tag-abstracted query, and entity-level F1.

13 tags: ``O`` and ``B-/I-`` x ``CAT COL MAT REL LOC HREL``. A concept phrase is a ``B-X``
followed by ``I-X`` words; a stray ``I-X`` (no ``B-X``/``I-X`` before it) opens a new phrase, as
in conlleval. The abstract query replaces each phrase by its tag (``to the left of`` -> ``REL``).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torchmetrics import Metric

CONCEPT_TAGS: tuple[str, ...] = ("CAT", "COL", "MAT", "REL", "LOC", "HREL")
TAGS: tuple[str, ...] = ("O",) + tuple(f"{p}-{t}" for t in CONCEPT_TAGS for p in ("B", "I"))
TAG_INDEX: dict[str, int] = {t: i for i, t in enumerate(TAGS)}


class TagError(ValueError):
    """A tag sequence is malformed (unknown tag, wrong length); the message names it."""


def tag_ids(tags: list[str]) -> list[int]:
    try:
        return [TAG_INDEX[t] for t in tags]
    except KeyError as e:
        raise TagError(f"unknown tag {e.args[0]!r}; tags are {', '.join(TAGS)}") from None


def spans_of(tags: list[str] | tuple[str, ...]) -> list[tuple[int, int, str]]:
    """Concept phrases as (start, end, tag) word spans, end exclusive."""
    out: list[tuple[int, int, str]] = []
    start, cur = None, None
    for i, t in enumerate(list(tags) + ["O"]):
        prefix, _, kind = t.partition("-")
        if prefix == "I" and cur == kind:
            continue
        if cur is not None:
            out.append((start, i, cur))
            start, cur = None, None
        if prefix in ("B", "I"):
            start, cur = i, kind
    return out


@dataclass(frozen=True)
class Abstracted:
    """A query with each concept phrase replaced by its tag."""

    words: tuple[str, ...]
    tokens: tuple[str, ...]  # the abstract query (seq2seq input)
    spans: tuple[tuple[int, int] | None, ...]  # per abstract token: its word span, None for a plain word

    def phrase(self, position: int) -> str:
        span = self.spans[position]
        if span is None:
            raise TagError(f"abstract token {position} ({self.tokens[position]!r}) is not a concept")
        return " ".join(self.words[span[0]:span[1]])

    def position_of_span(self, start: int, end: int) -> int | None:
        for p, s in enumerate(self.spans):
            if s == (start, end):
                return p
        return None


def abstract(words: list[str] | tuple[str, ...], tags: list[str] | tuple[str, ...]) -> Abstracted:
    if len(words) != len(tags):
        raise TagError(f"{len(words)} words but {len(tags)} tags")
    by_start = {s: (e, t) for s, e, t in spans_of(tags)}
    tokens: list[str] = []
    spans: list[tuple[int, int] | None] = []
    i = 0
    while i < len(words):
        if i in by_start:
            e, t = by_start[i]
            tokens.append(t)
            spans.append((i, e))
            i = e
        else:
            tokens.append(words[i])
            spans.append(None)
            i += 1
    return Abstracted(tuple(words), tuple(tokens), tuple(spans))


class EntityF1(Metric):
    """Entity-level (span + tag exact match) micro F1, as conlleval / seqeval compute it."""

    full_state_update = False

    def __init__(self) -> None:
        super().__init__()
        self.add_state("tp", default=torch.tensor(0.0), dist_reduce_fx="sum")
        self.add_state("fp", default=torch.tensor(0.0), dist_reduce_fx="sum")
        self.add_state("fn", default=torch.tensor(0.0), dist_reduce_fx="sum")

    def update(self, preds: list[list[str]], golds: list[list[str]]) -> None:  # type: ignore[override]
        for p, g in zip(preds, golds, strict=True):
            ps, gs = set(spans_of(p)), set(spans_of(g))
            self.tp += len(ps & gs)
            self.fp += len(ps - gs)
            self.fn += len(gs - ps)

    def compute(self) -> torch.Tensor:
        denom = 2 * self.tp + self.fp + self.fn
        return torch.where(denom > 0, 2 * self.tp / denom.clamp_min(1), torch.tensor(1.0))
