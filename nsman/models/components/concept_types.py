"""What type of concept a word is, from what it means: the tagger's prior for words it never saw.

A tagger trained on 500 questions types a concept word it never met ("cyan", "porcelain") from its
context and its word pieces, and gets it wrong where the context allows several types ("the cyan
object": colour or material) or where the pieces look like a noun. Pretrained word embeddings know
better: cyan is near blue, porcelain near ceramic. :class:`ConceptTypePrior` scores a word against
the *training* concept words of each type (``type_words``: the vocabulary's words of every concept
kind that are not held out, or any lists given) in each configured embedding space:

    z_t(w) = (max_{p in words_t} cos(e(w), e(p)) - mu_t) / sd_t

where mu_t, sd_t are the mean and standard deviation of the same max-similarity over a background
of common English words (GloVe's 2,000 most frequent alphabetic words past the first 200), so a
type with many training words (52 categories) does not win just by having more chances than one
with few (2 hyper-relations). The z-scores of the spaces are summed (``minilm`` sentence-level
embeddings and ``glove`` word vectors by default; a word GloVe lacks scores 0 there).

``colour_lexicon`` (z units, 0: off) is added to the colour type's score of a word the colour-name
lexicon knows (:func:`nsman.domain.colour_names.colour_rgb`: the XKCD survey's 949 names, then CSS4).
Text embeddings place a colour word by its contexts, and some barely lean to colour: "cyan" scores
0.69 for a colour against 0.44 for a material and 0.37 for a category, so a tagger whose context reads
"the cyan object" as a material keeps it. The lexicon says cyan is a colour name. It also knows
"banana", "steel", "coffee" (XKCD names a colour after many things); a word with a strong pull to
another type keeps it (banana 12.8 category against 3.9 + 3 colour, steel 14.9 material), a weak one
may turn colour ("stone": material 4.6 against 2.8 + 3), which the grounders then resolve to the
nearest trained colour.
:func:`nsman.models.components.tagger.decode` adds ``weight * z`` to the tagger's log-probabilities
of the ``B-``/``I-`` tags of each type for the words outside the training questions, redistributing
the concept mass only (the probability of ``O`` is the tagger's).

Measured (docs/parser.md, "Unseen words"): held-out words typed by the prior alone, 38 of 39.
"""

from __future__ import annotations

from collections.abc import Callable

import torch

from nsman.models.components.tags import CONCEPT_TAGS

Embedder = Callable[[list[str]], torch.Tensor]
BACKGROUND = (200, 2000)  # skip GloVe's first 200 words (function words), then take 2,000 alphabetic ones


def training_type_words() -> dict[str, list[str]]:
    """The vocabulary's training (not held-out) concept words per concept tag."""
    from nsman.domain.vocabulary import TAG_OF_KIND, vocabulary

    out: dict[str, set[str]] = {t: set() for t in CONCEPT_TAGS}
    for cw in vocabulary().words(heldout=False):
        out[TAG_OF_KIND[cw.kind]].add(cw.word)
    return {t: sorted(w) for t, w in out.items()}


def background_words() -> list[str]:
    from nsman.models.components.text_models import load_glove

    start, n = BACKGROUND
    words = [w for w in list(load_glove().index)[start:start + 4 * n] if w.isalpha()]
    return words[:n]


def space(name: str) -> tuple[Embedder, Callable[[str], bool]]:
    """(embedder, can-embed test) of one embedding space: ``glove`` or a transformer text model."""
    from nsman.models.components import text_models

    if name == text_models.GLOVE:
        glove = text_models.load_glove()
        return (lambda ps: text_models.embed_phrases(ps, text_models.GLOVE),
                lambda p: bool(glove.words_matrix(p.split())[1].any()))
    return (lambda ps: text_models.embed_phrases(ps, name)), (lambda p: True)


class ConceptTypePrior:
    """z-scores ``[n, 6]`` (columns: CONCEPT_TAGS) of words against the training concept words per type."""

    def __init__(self, type_words: dict[str, list[str]], spaces: tuple[str, ...] | list[str] = ("minilm", "glove"),
                 background: list[str] | None = None, embedders: dict[str, tuple[Embedder, Callable[[str], bool]]] | None = None,
                 colour_lexicon: float = 0.0):
        bad = sorted(set(type_words) - set(CONCEPT_TAGS))
        if bad:
            raise ValueError(f"type_words: unknown concept tag(s) {', '.join(bad)} (tags: {', '.join(CONCEPT_TAGS)})")
        self.type_words = {t: list(type_words.get(t, ())) for t in CONCEPT_TAGS}
        self.spaces = tuple(spaces)
        self.colour_lexicon = float(colour_lexicon)
        self._embedders = embedders or {}
        self._background = background
        self._tables: list | None = None
        self._cache: dict[str, torch.Tensor] = {}

    def _build(self) -> list:
        bg = self._background if self._background is not None else background_words()
        tables = []
        for name in self.spaces:
            emb, usable = self._embedders.get(name) or space(name)
            phrases = [(p, i) for i, t in enumerate(CONCEPT_TAGS) for p in self.type_words[t] if usable(p)]
            if not phrases:
                continue
            memory = torch.nn.functional.normalize(emb([p for p, _ in phrases]).float(), dim=-1)
            owner = torch.tensor([i for _, i in phrases])
            bgw = [w for w in bg if usable(w)]
            back = self._max_per_type(torch.nn.functional.normalize(emb(bgw).float(), dim=-1) @ memory.T, owner)
            mu = torch.nan_to_num(back.mean(0), nan=0.0)
            sd = torch.nan_to_num(back.std(0), nan=1.0).clamp_min(1e-3)
            tables.append((emb, usable, memory, owner, mu, sd))
        return tables

    @staticmethod
    def _max_per_type(sim: torch.Tensor, owner: torch.Tensor) -> torch.Tensor:
        out = torch.full((sim.shape[0], len(CONCEPT_TAGS)), float("nan"))
        for i in range(len(CONCEPT_TAGS)):
            cols = owner == i
            if cols.any():
                out[:, i] = sim[:, cols].max(1).values
        return out

    def z(self, words: list[str]) -> torch.Tensor:
        """``[len(words), 6]`` summed z-scores; a type with no training word scores ``-inf`` (never chosen)."""
        if self._tables is None:
            self._tables = self._build()
        todo = sorted({w for w in words if w not in self._cache})
        if todo:
            total = torch.zeros(len(todo), len(CONCEPT_TAGS))
            for emb, usable, memory, owner, mu, sd in self._tables:
                ok = [j for j, w in enumerate(todo) if usable(w)]
                if not ok:
                    continue
                e = torch.nn.functional.normalize(emb([todo[j] for j in ok]).float(), dim=-1)
                zz = (self._max_per_type(e @ memory.T, owner) - mu) / sd
                total[ok] += torch.nan_to_num(zz, nan=0.0)
            if self.colour_lexicon:
                from nsman.domain.colour_names import colour_rgb

                col = CONCEPT_TAGS.index("COL")
                for j, w in enumerate(todo):
                    if colour_rgb(w) is not None:
                        total[j, col] += self.colour_lexicon
            empty = torch.tensor([not self.type_words[t] for t in CONCEPT_TAGS])
            total[:, empty] = float("-inf")
            for w, row in zip(todo, total):
                self._cache[w] = row
        if not words:
            return torch.zeros(0, len(CONCEPT_TAGS))
        return torch.stack([self._cache[w] for w in words])

    def best(self, word: str) -> str:
        """The type the prior alone gives ``word``."""
        return CONCEPT_TAGS[int(self.z([word])[0].argmax())]
