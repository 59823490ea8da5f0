"""Grounding backends: SymbolicBackend (ground truth + heuristics); the NeuralBackend joins later."""

from nsman.dsl.backends.base import Backend, Grounding, UnknownConcept
from nsman.dsl.backends.symbolic import SymbolicBackend

__all__ = ["Backend", "Grounding", "SymbolicBackend", "UnknownConcept"]
