"""Grounding backends: the Backend protocol and the SymbolicBackend (ground truth + heuristics).

The NeuralBackend (trained grounders over encoder features) implements the same protocol one layer
up, with the models: :mod:`nsman.models.neural_backend` (the DSL never sees pixels or weights).
"""

from nsman.dsl.backends.base import Backend, Grounding, UnknownConcept
from nsman.dsl.backends.symbolic import SymbolicBackend

__all__ = ["Backend", "Grounding", "SymbolicBackend", "UnknownConcept"]
