"""A program prior from the parser's own training programs: which steps a query's nearest examples use.

The seq2seq reads a query as its tag-abstracted words, so a phrasing none of its training questions has
("Grab the mug that's furthest right.", "Compared to the forks, are there fewer spoons?") is mostly
``<UNK>`` to it, and its most probable program often takes a detour the words do not ask for (``unique
same_color`` between the mug and its location). A sentence encoder knows these phrasings are close to
training questions ("Pick up the rightmost mug."). :class:`ExemplarPrior` keeps the training examples the
parser was supervised on (the parser stage's programs, and the manipulation pairs and replayed questions
of ``parser_manip``): each as its abstract query, with every concept phrase replaced by a filler word of
its tag (:data:`FILLERS`: "how many CAT are there" -> "how many mug are there", "a CAT or a CAT" -> "a mug
or a bowl", so the encoder compares the sentence, not the concepts), and its program's step counts. For a
new query, the ``k`` examples nearest in the text model's sentence space (cosine, MiniLM by default, the
one that embeds the concept words) vote with softmax weights (``temperature``) on how many times each
primitive occurs (counts capped at ``cap``), and a candidate program's log-prior is the sum over
primitives of ``log(eps + (1 - 2 eps) * agreement)``. :meth:`nsman.models.lit_parser.LitParser.parse_abstract_nbest` reorders the beam by
``log p(program | query) + weight * log-prior``, after adding to it the programs of the nearest examples whose
query has the same phrases per tag (:meth:`ExemplarPrior.programs`; the seq2seq scores them), unless the decoder
is sure of its best program (``prior_gate``). No phrasing is special-cased: the prior knows only the training
examples and the sentence encoder.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from typing import NamedTuple

import torch

from nsman.dsl.primitives import PRIMITIVES
from nsman.models.components.tags import CONCEPT_TAGS

# words per tag: the i-th concept phrase of a tag in a query becomes its tag's i-th word (in examples and
# queries alike), so "grey or purple" reads "red or blue", not "red or red"
FILLERS: dict[str, tuple[str, ...]] = {
    "CAT": ("mug", "bowl", "cup"), "COL": ("red", "blue", "green"), "MAT": ("metal", "wooden", "glass"),
    "LOC": ("left", "right", "front"), "REL": ("left of", "behind", "right of"),
    "HREL": ("closer to", "further from", "closer to"),
}
assert set(FILLERS) == set(CONCEPT_TAGS)


def filled_text(tokens: Sequence[str]) -> str:
    """An abstract query's tokens as a sentence, each tag as its next filler word."""
    seen: Counter = Counter()
    out = []
    for t in tokens:
        words = FILLERS.get(t)
        if words is None:
            out.append(t)
            continue
        out.append(words[seen[t] % len(words)])
        seen[t] += 1
    return " ".join(out)


def step_names(program_tokens: Sequence[str]) -> list[str]:
    """``["scene", "filter_color[COL]", "count"]`` -> ``["scene", "filter_color", "count"]``."""
    return [t.split("[", 1)[0] for t in program_tokens]


def exemplar_of(query_tokens: Sequence[str], program_tokens: Sequence[str]) -> list[str]:
    """The stored form of one training example: [abstract query, its program's step names], space-joined."""
    return [" ".join(query_tokens), " ".join(step_names(program_tokens))]


def extend_exemplars(have: Sequence[Sequence[str]] | None, pairs) -> list[list[str]]:
    """``have`` (stored examples) followed by the new ones of ``pairs`` ((abstract query tokens, program
    tokens) per supervised record), in order, each example once."""
    out = [list(e) for e in have or []]
    seen = {tuple(e) for e in out}
    for query, program in pairs:
        e = exemplar_of(query, program)
        if tuple(e) not in seen:
            seen.add(tuple(e))
            out.append(e)
    return out


class Neighbours(NamedTuple):
    """One query's view of the examples (:meth:`ExemplarPrior.neighbours`)."""

    weights: torch.Tensor  # [k] softmax weights of the k nearest, nearest first
    indices: torch.Tensor  # [k] their rows
    cos: torch.Tensor  # [N] cosine to every example
    tags: torch.Tensor  # [tags] the query's concept phrases per tag (CONCEPT_TAGS order)


class ExemplarPrior:
    """kNN prior over programs' step counts (module docstring). ``exemplars``: ``[query, steps]`` pairs
    (:func:`exemplar_of`); the sentence embeddings are computed on first use."""

    def __init__(self, exemplars: Sequence[Sequence[str]], k: int = 20, temperature: float = 0.05,
                 eps: float = 0.02, cap: int = 3, text_model: str | None = None):
        if not exemplars:
            raise ValueError("ExemplarPrior: no exemplars")
        if k < 1 or temperature <= 0 or not 0 < eps < 0.5 or cap < 1:
            raise ValueError(f"ExemplarPrior: need k >= 1, temperature > 0, 0 < eps < 0.5, cap >= 1; got k={k}, "
                             f"temperature={temperature}, eps={eps}, cap={cap}")
        self.queries = [str(q).split() for q, _ in exemplars]
        self.steps = [str(st).split() for _, st in exemplars]
        self.k, self.temperature, self.eps, self.cap = int(k), float(temperature), float(eps), int(cap)
        self.text_model = text_model
        self.primitives = sorted(PRIMITIVES)
        self._index = {p: i for i, p in enumerate(self.primitives)}
        self.counts = torch.stack([self._counts(st) for st in self.steps])  # [N, P]
        self.tags = torch.stack([self._tag_counts(q) for q in self.queries])  # [N, tags]: concept phrases per tag
        self._emb: torch.Tensor | None = None

    def __len__(self) -> int:
        return len(self.queries)

    def _counts(self, steps: Sequence[str]) -> torch.Tensor:
        c = torch.zeros(len(self.primitives), dtype=torch.long)
        for name, n in Counter(steps).items():
            i = self._index.get(name)
            if i is not None:
                c[i] = min(n, self.cap)
        return c

    @staticmethod
    def _tag_counts(query_tokens: Sequence[str]) -> torch.Tensor:
        return torch.tensor([sum(t == c for t in query_tokens) for c in CONCEPT_TAGS], dtype=torch.long)

    def _embed(self, token_lists: Sequence[Sequence[str]]) -> torch.Tensor:
        from nsman.models.components.text_models import MINILM, sentence_embedder

        return sentence_embedder(self.text_model or MINILM)([filled_text(t) for t in token_lists])

    @property
    def embeddings(self) -> torch.Tensor:
        if self._emb is None:
            self._emb = self._embed(self.queries)
        return self._emb

    @torch.no_grad()
    def neighbours(self, query_tokens: Sequence[Sequence[str]]) -> list[Neighbours]:
        """Per query: its ``k`` nearest examples (softmax weights and indices, nearest first) and its
        cosine to every example."""
        q = self._embed(query_tokens)
        cos = q @ self.embeddings.T
        top = torch.topk(cos, min(self.k, cos.shape[1]), dim=1)
        w = torch.softmax((top.values - top.values[:, :1]) / self.temperature, dim=1)
        return [Neighbours(w[b], top.indices[b], cos[b], self._tag_counts(t)) for b, t in enumerate(query_tokens)]

    def distinguishes(self, candidates: Sequence[Sequence[str]]) -> bool:
        """Whether the prior can tell the candidate programs apart: their capped step counts differ (a beam
        whose programs differ only in step order or bindings gets one log-prior for all, so it needs no
        embedding: 15% of mini val's beams of 4)."""
        return len({tuple(self._counts(step_names(t)).tolist()) for t in candidates}) > 1

    def score(self, neighbours: Neighbours, candidates: Sequence[Sequence[str]]) -> list[float]:
        """The log-prior of each candidate program (its tokens, slots allowed) given one query's
        :meth:`neighbours`."""
        w, nb = neighbours.weights, self.counts[neighbours.indices]
        row = []
        for tokens in candidates:
            c = self._counts(step_names(tokens))
            agree = (w[:, None] * (nb == c[None, :]).float()).sum(0)  # [P]
            row.append(float(torch.log(self.eps + (1 - 2 * self.eps) * agree).sum()))
        return row

    @torch.no_grad()
    def log_prior(self, query_tokens: Sequence[Sequence[str]], candidates: Sequence[Sequence[Sequence[str]]]
                  ) -> list[list[float]]:
        """Per query, per candidate program (its tokens, slots allowed: ``filter_color[COL]``): the log-prior."""
        return [self.score(nb, cands) for nb, cands in zip(self.neighbours(query_tokens), candidates)]

    def programs(self, neighbours: Neighbours, m: int) -> list[list[str]]:
        """The step sequences of the ``m`` examples nearest to one query (:meth:`neighbours`, cosine) among
        those whose query has the same concept phrases per tag (so that their program can bind this
        query's phrases), each sequence once: the retrieved candidates of
        :meth:`nsman.models.lit_parser.LitParser.parse_abstract_nbest`."""
        same = (self.tags == neighbours.tags[None, :]).all(1)
        cos = neighbours.cos.masked_fill(~same, float("-inf"))
        out: list[list[str]] = []
        seen: set[tuple[str, ...]] = set()
        order = torch.argsort(cos, descending=True)[: max(8 * m, 32)]
        for i, c in zip(order.tolist(), cos[order].tolist()):
            if len(out) >= m or math.isinf(c):
                break
            key = tuple(self.steps[i])
            if key not in seen:
                seen.add(key)
                out.append(list(key))
        return out


__all__ = ["FILLERS", "ExemplarPrior", "Neighbours", "exemplar_of", "extend_exemplars", "filled_text", "step_names"]
