"""SymbolicBackend: grounding from the scene graph's ground-truth labels and the appendix heuristics.

It is the reference the question engine answers with, and the yardstick for the NeuralBackend.
Arguments may be canonical concept values or any vocabulary word (held-out synonyms included).
"""

from __future__ import annotations

import numpy as np

from nsman.domain.spatial import HYPER_INDEX, RELATION_INDEX
from nsman.domain.vocabulary import Vocabulary, vocabulary
from nsman.dsl.backends.base import UnknownConcept
from nsman.dsl.primitives import ATTRIBUTE_KINDS
from nsman.dsl.program import Program
from nsman.scene.graph import SceneGraph
from nsman.scene.relations import hyper_relation_slice

RELATION_KINDS = ("relation",)
LOCATION_KINDS = ("location", "relation")
HYPER_KINDS = ("hyper",)


class SymbolicBackend:
    name = "symbolic"
    _default: SymbolicBackend | None = None

    def __init__(self, vocab: Vocabulary | None = None):
        self.vocab = vocab or vocabulary()
        self._resolved: dict[tuple[tuple[str, ...], str], tuple[str, str]] = {}

    @classmethod
    def default(cls) -> SymbolicBackend:
        if cls._default is None:
            cls._default = cls()
        return cls._default

    def resolve(self, kinds: tuple[str, ...], word: str) -> tuple[str, str]:
        key = (kinds, word)
        hit = self._resolved.get(key)
        if hit is None:
            hit = self.vocab.resolve(kinds, word) or self._colour_name(kinds, word)
            if hit is None:
                raise UnknownConcept(word, kinds)
            self._resolved[key] = hit
        return hit

    def knows(self, kinds: tuple[str, ...], word: str) -> bool:
        """Whether :meth:`resolve` names a concept for ``word`` (a vocabulary word, held-out ones included,
        or a colour name)."""
        try:
            self.resolve(kinds, word)
        except UnknownConcept:
            return False
        return True

    def _colour_name(self, kinds: tuple[str, ...], word: str) -> tuple[str, str] | None:
        """A colour word outside the vocabulary ("grey", "navy", "light blue") names the colour concept the
        colour-name lexicon puts nearest, from the concepts' training words: the NeuralBackend's rule
        (``ConceptMemory.resolve``), so both backends read such a word alike. None for any other word."""
        if "color" not in kinds:
            return None
        from nsman.domain.colour_names import colour_concept

        value = colour_concept(word, {v: c.words for v, c in self.vocab.concepts("color").items() if c.words})
        return None if value is None else ("color", value)

    def bind(self, scene: SceneGraph, program: Program | None = None) -> SymbolicGrounding:
        return SymbolicGrounding(self, scene)


class SymbolicGrounding:
    def __init__(self, backend: SymbolicBackend, scene: SceneGraph):
        self.backend = backend
        self.scene = scene
        self.n = len(scene)
        self._values = scene.attribute_arrays

    def filter(self, attr: str, mask: np.ndarray, concept: str) -> np.ndarray:
        kind, value = self.backend.resolve(ATTRIBUTE_KINDS[attr], concept)
        column = self._values["instance" if kind == "open" else attr]
        return mask & (column == value)

    def query(self, attr: str, obj: int) -> str:
        return str(self._values[attr][obj])

    def same(self, attr: str, obj: int) -> np.ndarray:
        column = self._values[attr]
        out = column == column[obj]
        out[obj] = False
        return out

    def resolve_relation(self, word: str) -> str:
        return self.backend.resolve(RELATION_KINDS, word)[1]

    def relate(self, relation: str, obj: int) -> np.ndarray:
        r = RELATION_INDEX[self.resolve_relation(relation)]
        return self.scene.relations[r, :, obj].copy()

    def locate_scores(self, relation: str, mask: np.ndarray) -> np.ndarray:
        r = RELATION_INDEX[self.backend.resolve(LOCATION_KINDS, relation)[1]]
        rel = self.scene.relations[r]
        return (rel[:, mask]).sum(axis=1) * mask

    def hyper_relate(self, hyper: str, obj_m: int, obj_k: int) -> np.ndarray:
        h = HYPER_INDEX[self.backend.resolve(HYPER_KINDS, hyper)[1]]
        return hyper_relation_slice(self.scene.boxes, obj_m, obj_k)[h]  # O(N): no N^3 tensor for one pair
