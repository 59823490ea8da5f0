"""The concept vocabulary of Table 12: words and synonyms per concept value, held-out words marked.

Concept kinds and the DSL attribute each grounds through:

=========  ==========  ===============================================================
kind       tag         grounded by
=========  ==========  ===============================================================
category   CAT         ``filter_category`` / ``query_category``
open       CAT         ``filter_category`` (instance-level names: "coca-cola", ...)
color      COL         ``filter_color`` / ``query_color``
material   MAT         ``filter_material`` / ``query_material``
relation   REL         ``relate``
location   LOC         ``locate`` (a superlative over a relation: "leftmost" -> left)
hyper      HREL        ``hyper_relate``
=========  ==========  ===============================================================

Words are lower-case phrases (one or more whitespace-separated words). A word is *held out* when
Table 12 prints it in red: a question using it goes only to the generalization-test split.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cache

from nsman.domain.catalogue import DATA, Catalogue, synhots

KINDS: tuple[str, ...] = ("category", "open", "color", "material", "relation", "location", "hyper")
TAG_OF_KIND: dict[str, str] = {
    "category": "CAT", "open": "CAT", "color": "COL", "material": "MAT",
    "relation": "REL", "location": "LOC", "hyper": "HREL",
}
# Gen-test split kinds of Table 4 (relations have no held-out words).
HELDOUT_KIND: dict[str, str] = {"category": "category", "open": "open", "color": "color", "material": "material"}


class VocabularyError(ValueError):
    """The vocabulary file is malformed, or a word is unknown; the message names it."""


@dataclass(frozen=True)
class ConceptWord:
    word: str  # lower-case phrase
    kind: str  # one of KINDS
    concept: str  # canonical concept value (for "open": the instance name)
    heldout: bool


@dataclass(frozen=True)
class Concept:
    kind: str
    value: str
    words: tuple[str, ...]  # training words, first is canonical
    heldout: tuple[str, ...]

    @property
    def all_words(self) -> tuple[str, ...]:
        return self.words + self.heldout


class Vocabulary:
    """Concept values per kind with their words; lookups by (kind, word) and by word alone."""

    def __init__(self, concepts: list[Concept]):
        self._concepts: dict[str, dict[str, Concept]] = {k: {} for k in KINDS}
        self._by_kind_word: dict[tuple[str, str], ConceptWord] = {}
        self._by_word: dict[str, list[ConceptWord]] = {}
        for c in concepts:
            if c.kind not in self._concepts:
                raise VocabularyError(f"unknown concept kind {c.kind!r} (concept {c.value!r})")
            self._concepts[c.kind][c.value] = c
            for w, held in [(w, False) for w in c.words] + [(w, True) for w in c.heldout]:
                key = (c.kind, w)
                prev = self._by_kind_word.get(key)
                if prev is not None and prev.concept != c.value:
                    raise VocabularyError(
                        f"word {w!r} of kind {c.kind!r} names two concepts: {prev.concept!r} and {c.value!r}"
                    )
                cw = ConceptWord(w, c.kind, c.value, held)
                self._by_kind_word[key] = cw
                self._by_word.setdefault(w, []).append(cw)

    def concepts(self, kind: str) -> dict[str, Concept]:
        """Concept values of ``kind`` keyed by value."""
        try:
            return self._concepts[kind]
        except KeyError:
            raise VocabularyError(f"unknown concept kind {kind!r}; kinds are {', '.join(KINDS)}") from None

    def values(self, kind: str) -> tuple[str, ...]:
        return tuple(self.concepts(kind))

    def concept(self, kind: str, value: str) -> Concept:
        try:
            return self.concepts(kind)[value]
        except KeyError:
            raise VocabularyError(f"unknown {kind} concept {value!r}") from None

    def lookup(self, kind: str, word: str) -> ConceptWord | None:
        """The concept a word names within one kind, or None."""
        return self._by_kind_word.get((kind, normalise(word)))

    def lookup_any(self, word: str) -> list[ConceptWord]:
        """Every (kind, concept) a word can name ("orange" is a colour and a category)."""
        return list(self._by_word.get(normalise(word), ()))

    def resolve(self, kinds: tuple[str, ...], word: str) -> tuple[str, str] | None:
        """(kind, canonical value) that ``word`` names within ``kinds``, or None.

        ``word`` may be a canonical value ("soda_can", "left") or any word, training or held-out
        ("soda drink", "to the left of", "cyan"); kinds are tried in order.
        """
        w = normalise(word)
        as_value = w.replace(" ", "_")
        for k in kinds:
            if as_value in self._concepts[k]:
                return k, as_value
        for k in kinds:
            hit = self._by_kind_word.get((k, w))
            if hit is not None:
                return k, hit.concept
        return None

    def words(self, *, heldout: bool | None = None) -> list[ConceptWord]:
        """All concept words, optionally only the held-out ones (True) or only training ones (False)."""
        out = list(self._by_kind_word.values())
        if heldout is not None:
            out = [cw for cw in out if cw.heldout == heldout]
        return out

    def heldout_words(self) -> set[str]:
        return {cw.word for cw in self.words(heldout=True)}


def normalise(word: str) -> str:
    """Lower-case, single-spaced form of a word or phrase."""
    return " ".join(word.lower().split())


def _concepts_from_json(raw: dict, label: str) -> list[Concept]:
    out = []
    for kind, entries in raw.items():
        if kind.startswith("_"):
            continue
        if kind not in KINDS or kind == "open":
            raise VocabularyError(f"{label}: unknown concept kind {kind!r}")
        if not isinstance(entries, dict):
            raise VocabularyError(f"{label}: {kind}: expected an object of concepts")
        for value, spec in entries.items():
            where = f"{label}: {kind}.{value}"
            if not isinstance(spec, dict) or not spec.get("words"):
                raise VocabularyError(f"{where}.words: missing or empty")
            words = spec["words"]
            held = spec.get("heldout", [])
            if not all(isinstance(w, str) and w.strip() for w in [*words, *held]):
                raise VocabularyError(f"{where}: every word must be a non-empty string")
            out.append(Concept(kind, value, tuple(normalise(w) for w in words), tuple(normalise(w) for w in held)))
    return out


def build_vocabulary(raw: dict, catalogue: Catalogue, label: str = "vocabulary.json") -> Vocabulary:
    concepts = _concepts_from_json(raw, label)
    for inst in catalogue:
        if inst.has_open_concept:
            concepts.append(Concept("open", inst.name, inst.open_names, inst.heldout_open))
    return Vocabulary(concepts)


@cache
def vocabulary() -> Vocabulary:
    """The SynHOTS vocabulary (Table 12) with the catalogue's instance-level names."""
    path = DATA / "vocabulary.json"
    try:
        raw = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as e:
        raise VocabularyError(f"{path.name}: malformed JSON at line {e.lineno}: {e.msg}") from None
    return build_vocabulary(raw, synhots(), path.name)


__all__ = [
    "HELDOUT_KIND", "KINDS", "TAG_OF_KIND", "Concept", "ConceptWord", "Vocabulary", "VocabularyError",
    "build_vocabulary", "normalise", "vocabulary",
]
