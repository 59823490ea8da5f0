"""Tag-conditioned attention LSA: bind each program slot to one tagged phrase of the query.

For a decoded step tau whose primitive takes a concept of tag C (``filter_color`` -> COL), only
abstract positions t tagged C are candidates; their attention is renormalised,
``a_hat[tau, t] = a[tau, t] / sum_{t: c_t = C} a[tau, t]``, and the one-to-one assignment of slots
to positions maximising ``sum_tau a_hat[tau, t]`` is found with the Hungarian algorithm
(``scipy.optimize.linear_sum_assignment``). A slot then takes that position's word span; the phrase
is the program argument (any word, held-out or not) and carries its concept embedding
(:func:`nsman.models.components.text_models.embed_phrases`).

When a tag has more slots than phrases (a phrase used twice), the leftover slots take their most
attended candidate; a slot with no candidate at all is a :class:`BindingError`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.optimize import linear_sum_assignment

from nsman.dsl.primitives import PRIMITIVES


class BindingError(ValueError):
    """A slot has no word of its tag in the query; the message names the step and the tag."""


@dataclass(frozen=True)
class Binding:
    step: int  # program step index
    tag: str
    position: int  # abstract-query position bound


@lru_cache(maxsize=1024)
def slot_tag(token: str) -> str | None:
    """``filter_color[COL]`` -> ``COL``; a primitive without argument -> None."""
    name = token.split("[", 1)[0]
    prim = PRIMITIVES.get(name)
    return None if prim is None else prim.tag


def bind(program_tokens: list[str], abstract_tokens: list[str] | tuple[str, ...], attention: np.ndarray) -> list[Binding]:
    """Bindings for every slot of ``program_tokens`` (attention: [len(program_tokens), len(abstract)])."""
    attention = np.asarray(attention, dtype=np.float64)
    slots = [(i, slot_tag(t)) for i, t in enumerate(program_tokens)]
    slots = [(i, t) for i, t in slots if t is not None]
    out: list[Binding] = []
    for tag in sorted({t for _, t in slots}):
        steps = [i for i, t in slots if t == tag]
        cands = [p for p, a in enumerate(abstract_tokens) if a == tag]
        if not cands:
            i = steps[0]
            raise BindingError(f"step {i} `{program_tokens[i]}` needs a {tag} word, and the query has none")
        a = attention[np.ix_(steps, cands)]
        a_hat = a / np.clip(a.sum(axis=1, keepdims=True), 1e-12, None)
        rows, cols = linear_sum_assignment(-a_hat)
        chosen = dict(zip(rows.tolist(), cols.tolist()))
        for r, i in enumerate(steps):
            c = chosen.get(r, int(np.argmax(a_hat[r])))
            out.append(Binding(i, tag, cands[c]))
    return sorted(out, key=lambda b: b.step)
