"""The grounding-backend interface shared by the symbolic and neural backends.

A backend is bound to one scene (and, for batching, the whole program) before execution; the
bound :class:`Grounding` answers the concept-grounding steps. Object sets are boolean masks over
the scene's objects, objects are row indices. Arguments arrive as written in the program (a
canonical value or any vocabulary word); an argument the backend cannot ground raises
:class:`UnknownConcept`, which the executor reports as a Failure of that step.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from nsman.dsl.program import Program
from nsman.scene.graph import SceneGraph


class UnknownConcept(LookupError):
    def __init__(self, word: str, kinds: tuple[str, ...]):
        super().__init__(f"unknown {'/'.join(kinds)} concept word '{word}'")
        self.word, self.kinds = word, kinds


class Grounding(Protocol):
    n: int

    def filter(self, attr: str, mask: np.ndarray, concept: str) -> np.ndarray: ...

    def query(self, attr: str, obj: int) -> str: ...

    def same(self, attr: str, obj: int) -> np.ndarray: ...

    def relate(self, relation: str, obj: int) -> np.ndarray: ...

    def locate_scores(self, relation: str, mask: np.ndarray) -> np.ndarray: ...

    def hyper_relate(self, hyper: str, obj_m: int, obj_k: int) -> np.ndarray: ...

    def resolve_relation(self, word: str) -> str: ...


class Backend(Protocol):
    name: str

    def bind(self, scene: SceneGraph, program: Program | None = None) -> Grounding: ...


class SpatialFromBackend:
    """The spatial steps (relate, locate, hyper_relate, relation words) of a bound Grounding answered by another
    bound Grounding, ``self.spatial``: for attribute-only groundings (CLIP, a VLM) over a backend's geometry."""

    spatial: Grounding

    def relate(self, relation: str, obj: int) -> np.ndarray:
        return self.spatial.relate(relation, obj)

    def locate_scores(self, relation: str, mask: np.ndarray) -> np.ndarray:
        return self.spatial.locate_scores(relation, mask)

    def hyper_relate(self, hyper: str, obj_m: int, obj_k: int) -> np.ndarray:
        return self.spatial.hyper_relate(hyper, obj_m, obj_k)

    def resolve_relation(self, word: str) -> str:
        return self.spatial.resolve_relation(word)

