"""Grounding backends: SymbolicBackend (ground truth + heuristics), NeuralBackend (trained grounders; lazy: imports torch)."""

from nsman.dsl.backends.base import Backend, Grounding, UnknownConcept
from nsman.dsl.backends.symbolic import SymbolicBackend

__all__ = ["Backend", "Grounding", "NeuralBackend", "SymbolicBackend", "UnknownConcept"]


def __getattr__(name):  # NeuralBackend imports torch: only when asked for
    if name == "NeuralBackend":
        from nsman.dsl.backends.neural import NeuralBackend

        return NeuralBackend
    raise AttributeError(name)
