"""Random well-typed programs over a scene's concept values (for benchmarks and property tests).

Programs are grown top-down from an output type by the primitive signatures, so every sampled
program type-checks; it may still fail at run time (an ambiguous ``unique``, a ``locate`` tie).
"""

from __future__ import annotations

import numpy as np

from nsman.domain.spatial import HYPER_RELATIONS, LOCATIONS, RELATIONS
from nsman.dsl.primitives import PRIMITIVES, Type
from nsman.dsl.program import Program, Step
from nsman.scene.graph import SceneGraph

TOP_TYPES = (Type.INT, Type.BOOL, Type.CATEGORY, Type.COLOR, Type.OBJ, Type.ACTION)


def _producers(out: Type) -> list[str]:
    return [p.name for p in PRIMITIVES.values() if p.output is out]


PRODUCERS = {t: _producers(t) for t in Type}


def _arg(rng: np.random.Generator, name: str, scene: SceneGraph) -> str | None:
    prim = PRIMITIVES[name]
    if not prim.takes_arg:
        return None
    if name.startswith("filter_"):
        attr = name[len("filter_"):]
        values = sorted({getattr(o, attr) for o in scene.objects})
        return values[rng.integers(len(values))]
    pool = {"relate": RELATIONS, "locate": LOCATIONS, "hyper_relate": HYPER_RELATIONS, "pick_and_place": RELATIONS}[name]
    return pool[rng.integers(len(pool))]


def _grow(rng: np.random.Generator, typ: Type, depth: int, scene: SceneGraph, out: list[Step]) -> None:
    if depth <= 0 and typ is Type.OBJSET:  # leaf set: the scene, maybe filtered once
        out.append(Step("scene"))
        if rng.random() < 0.7:
            name = ("filter_category", "filter_color", "filter_material")[rng.integers(3)]
            out.append(Step(name, _arg(rng, name, scene)))
        return
    names = PRODUCERS[typ]
    name = names[rng.integers(len(names))]
    for t in PRIMITIVES[name].inputs:
        _grow(rng, t, depth - 1, scene, out)
    out.append(Step(name, _arg(rng, name, scene)))


def random_program(rng: np.random.Generator, scene: SceneGraph, max_depth: int = 4) -> Program:
    """A random well-typed program whose arguments are concept values present in ``scene``."""
    steps: list[Step] = []
    top = TOP_TYPES[rng.integers(len(TOP_TYPES))]
    _grow(rng, top, int(rng.integers(2, max_depth + 1)), scene, steps)
    return Program(tuple(steps))

