"""Concept memory M_C: every concept value of each kind with its embedding (paper, "Concept Grounding").

A concept's embedding is the average of the embeddings of its (training) words from the configured
text model (``minilm`` by default, ``distilbert-base-uncased`` by name when it is in the local cache,
``glove``; see :mod:`nsman.models.components.text_models`). A concept value whose words are all
held out ("windows laptop") is embedded from those words and marked unseen, so it is never trained
on but can still be grounded. A new concept is added by its words alone (:meth:`ConceptMemory.add`):
the DSL and the code do not change. Any word, even one outside the vocabulary, is embedded by the
text model (:meth:`ConceptMemory.embed_word`): that is how held-out synonyms ground. Colour words are
the exception: text models place them by context, not by look ("cyan" lies nearer green than blue), so
a colour word the memory lacks resolves through a colour-name lexicon to the trained colour concept
nearest in sRGB (:meth:`ConceptMemory.resolve`, :mod:`nsman.domain.colour_names`).

The memory is an ``nn.Module`` whose whole content (values, words, embeddings, the word cache) is
its ``extra_state``, so it travels inside the grounders' checkpoint.

Text model ``hashing`` is a dependency-free character-trigram embedder for tests and smoke runs
(words sharing letters are similar: "reddish" ~ "red"); it is not a language model.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from dataclasses import dataclass, field

import torch
from torch import nn

from nsman.domain.colour_names import colour_concept
from nsman.domain.vocabulary import KINDS, Vocabulary, normalise, vocabulary

Embedder = Callable[[list[str]], torch.Tensor]
HASHING = "hashing"
HASHING_DIM = 64


def hashing_embedder(phrases: list[str]) -> torch.Tensor:
    """Character-trigram hashing embeddings (deterministic, no model): the test text model."""
    out = torch.zeros(len(phrases), HASHING_DIM)
    for i, p in enumerate(phrases):
        for w in normalise(p).split():
            t = f"#{w}#"
            for j in range(len(t) - 2):
                h = int(hashlib.md5(t[j:j + 3].encode()).hexdigest()[:8], 16)
                out[i, h % HASHING_DIM] += 1.0 if (h >> 8) & 1 else -1.0
    return out


def make_embedder(text_model: str, mode: str = "contextual") -> Embedder:
    if text_model == HASHING:
        return hashing_embedder
    from nsman.models.components.text_models import phrase_embedder

    emb = phrase_embedder(text_model, mode)
    return lambda phrases: emb(list(phrases))


@dataclass
class KindTable:
    """The concept values of one kind: words and (K, D) embeddings."""

    values: list[str] = field(default_factory=list)
    words: list[tuple[str, ...]] = field(default_factory=list)  # training words
    heldout: list[tuple[str, ...]] = field(default_factory=list)
    embeddings: torch.Tensor | None = None

    def index(self, value: str) -> int | None:
        try:
            return self.values.index(value)
        except ValueError:
            return None

    @property
    def seen(self) -> list[bool]:
        return [bool(w) for w in self.words]


class ConceptMemory(nn.Module):
    def __init__(self, text_model: str = "minilm", mode: str = "contextual", embedder: Embedder | None = None):
        super().__init__()
        self.text_model, self.mode = text_model, mode
        self._embedder = embedder
        self.tables: dict[str, KindTable] = {}
        self._word_cache: dict[str, torch.Tensor] = {}
        self.version = 0  # bumped on every change, for users that cache derived tensors

    # ------------------------------------------------------------------ building
    @property
    def embedder(self) -> Embedder:
        if self._embedder is None:
            self._embedder = make_embedder(self.text_model, self.mode)
        return self._embedder

    @property
    def built(self) -> bool:
        return bool(self.tables)

    @property
    def dim(self) -> int:
        for t in self.tables.values():
            if t.embeddings is not None and len(t.values):
                return int(t.embeddings.shape[1])
        return int(self.embedder(["a"]).shape[1])

    def build(self, vocab: Vocabulary | None = None) -> ConceptMemory:
        """Fill the memory with every concept of every kind of ``vocab`` (default: SynHOTS)."""
        vocab = vocab or vocabulary()
        self.tables = {}
        self._word_cache = {}
        for kind in KINDS:
            for c in vocab.concepts(kind).values():
                self._add(kind, c.value, c.words, c.heldout)
        self._embed_pending()
        return self

    def add(self, kind: str, value: str, words: list[str] | tuple[str, ...]) -> None:
        """Add a new concept value (or new training words of an existing one) by its words alone."""
        words = tuple(normalise(w) for w in words)
        if not words:
            raise ValueError(f"concept {kind}.{value}: needs at least one word")
        table = self.tables.setdefault(kind, KindTable())
        i = table.index(value)
        if i is not None:
            table.words[i] = tuple(dict.fromkeys(table.words[i] + words))
            table.embeddings = torch.cat([table.embeddings[:i], self._mean(table.words[i])[None], table.embeddings[i + 1:]])
        else:
            self._add(kind, value, words, ())
            self._embed_pending()
        self.version += 1

    def _add(self, kind: str, value: str, words: tuple[str, ...], heldout: tuple[str, ...]) -> None:
        t = self.tables.setdefault(kind, KindTable())
        t.values.append(value)
        t.words.append(tuple(words))
        t.heldout.append(tuple(heldout))

    def _mean(self, words: tuple[str, ...]) -> torch.Tensor:
        return self.embed_words(list(words)).mean(0)

    def _embed_pending(self) -> None:
        for t in self.tables.values():
            k0 = 0 if t.embeddings is None else t.embeddings.shape[0]
            if k0 == len(t.values):
                continue
            rows = [self._mean(self._text_of(t, j)) for j in range(k0, len(t.values))]
            new = torch.stack(rows)
            t.embeddings = new if t.embeddings is None else torch.cat([t.embeddings, new])

    @staticmethod
    def _text_of(t: KindTable, j: int) -> tuple[str, ...]:
        """What a concept is embedded from: its training words, else its value's name ("juice_berry" ->
        "juice berry"). Never its held-out words: those are the gen_test split's, and a concept named only
        by them (juice_berry, pringles_sour_cream, ...) must not carry them into the model."""
        return t.words[j] or (t.values[j].replace("_", " "),)

    def _reembed_unnamed(self) -> None:
        """Embed the concepts without training words from their value's name (:meth:`_text_of`), for a memory
        saved before this rule (it embedded them from their held-out words); a newer one is loaded as saved."""
        for t in self.tables.values():
            rows = [j for j, ws in enumerate(t.words) if not ws]
            if rows and t.embeddings is not None:
                emb = t.embeddings.clone()
                for j in rows:
                    emb[j] = self._mean(self._text_of(t, j)).to(emb.dtype)
                t.embeddings = emb

    # ------------------------------------------------------------------ lookups
    def embed_words(self, words: list[str]) -> torch.Tensor:
        """(len(words), D) embeddings of arbitrary words / phrases (cached)."""
        keys = [normalise(w) for w in words]
        todo = [k for k in dict.fromkeys(keys) if k not in self._word_cache]
        if todo:
            for k, v in zip(todo, self.embedder(todo)):
                self._word_cache[k] = v.detach().float().clone()
        return torch.stack([self._word_cache[k] for k in keys]) if keys else torch.zeros(0, self.dim)

    def values(self, kind: str) -> list[str]:
        return list(self.tables[kind].values) if kind in self.tables else []

    def matrix(self, kinds: tuple[str, ...] | str) -> tuple[list[tuple[str, str]], torch.Tensor]:
        """All (kind, value) of ``kinds`` with their (K, D) embedding matrix."""
        kinds = (kinds,) if isinstance(kinds, str) else kinds
        keys, mats = [], []
        for k in kinds:
            t = self.tables.get(k)
            if t is None or not t.values:
                continue
            keys += [(k, v) for v in t.values]
            mats.append(t.embeddings)
        return keys, (torch.cat(mats) if mats else torch.zeros(0, self.dim))

    def value_of(self, kinds: tuple[str, ...], word: str) -> tuple[str, str] | None:
        """(kind, value) when ``word`` is a canonical value or a stored training word of ``kinds``."""
        w = normalise(word)
        as_value = w.replace(" ", "_")
        for k in kinds:
            t = self.tables.get(k)
            if t is not None and as_value in t.values:
                return k, as_value
        for k in kinds:
            t = self.tables.get(k)
            if t is not None:
                for v, ws in zip(t.values, t.words):
                    if w in ws:
                        return k, v
        return None

    def resolve(self, kinds: tuple[str, ...], word: str) -> tuple[str, str] | None:
        """:meth:`value_of`, and for a colour word it lacks (held-out or any other), the trained colour
        concept the colour-name lexicon puts nearest (:func:`nsman.domain.colour_names.colour_concept`:
        "cyan" -> blue, "navy" -> black); None when neither knows the word."""
        hit = self.value_of(kinds, word)
        if hit is not None or "color" not in kinds:
            return hit
        t = self.tables.get("color")
        if t is None:
            return None
        value = colour_concept(word, {v: ws for v, ws in zip(t.values, t.words) if ws})
        return None if value is None else ("color", value)

    def embed_word(self, kinds: tuple[str, ...], word: str) -> torch.Tensor:
        """The embedding e_c a program argument grounds with: the concept embedding of a canonical value
        or of a stored training word's concept ("right of" grounds as ``right``, exactly) or of the colour
        concept a colour name resolves to (:meth:`resolve`), otherwise the text model's embedding of the
        word itself (held-out or unseen words)."""
        hit = self.resolve(kinds, word)
        if hit is not None:
            t = self.tables[hit[0]]
            return t.embeddings[t.index(hit[1])]
        return self.embed_words([normalise(word)])[0]

    def nearest(self, kinds: tuple[str, ...], word: str, embedding: torch.Tensor | None = None) -> tuple[str, str]:
        """The (kind, value) a word names: exact match first, else the most similar concept embedding."""
        hit = self.resolve(kinds, word) if embedding is None else None
        if hit is not None:
            return hit
        return self.most_similar(kinds, word, 1, embedding)[0]

    def most_similar(self, kinds: tuple[str, ...], word: str, k: int,
                     embedding: torch.Tensor | None = None) -> list[tuple[str, str]]:
        """The ``k`` (kind, value) of ``kinds`` whose concept embedding is most similar (cosine) to the
        word's text embedding (or ``embedding``), most similar first; [] when the memory has none."""
        keys, mat = self.matrix(kinds)
        if not keys:
            return []
        e = self.embed_words([word])[0] if embedding is None else embedding
        sims = torch.nn.functional.cosine_similarity(mat, e[None], dim=-1)
        if k == 1:
            return [keys[int(sims.argmax())]]
        return [keys[i] for i in sims.topk(min(k, len(keys))).indices.tolist()]

    # ------------------------------------------------------------------ checkpointing
    def get_extra_state(self) -> dict:
        return {
            "text_model": self.text_model,
            "mode": self.mode,
            "tables": {
                k: {"values": t.values, "words": t.words, "heldout": t.heldout, "embeddings": t.embeddings}
                for k, t in self.tables.items()
            },
            "word_cache": dict(self._word_cache),
            "unnamed": "value",  # concepts without training words embedded from their value's name (_text_of)
        }

    def set_extra_state(self, state: dict) -> None:
        if not state or not state.get("tables"):
            return
        self.text_model, self.mode = state["text_model"], state["mode"]
        self.tables = {
            k: KindTable(list(t["values"]), [tuple(w) for w in t["words"]], [tuple(w) for w in t["heldout"]], t["embeddings"])
            for k, t in state["tables"].items()
        }
        self._word_cache = dict(state["word_cache"])
        if state.get("unnamed") != "value":  # saved before the rule: those rows came from held-out words
            self._reembed_unnamed()
        self.version += 1
