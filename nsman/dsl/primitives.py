"""The primitive library as data: Table 1 of the paper plus the operational and action primitives.

Each primitive declares its input types (consumed from the execution stack, deepest first), its
output type, and, when it takes a concept argument, the vocabulary kinds the argument may come
from. The executor and the type checker read this table; handlers are registered separately
(:mod:`nsman.dsl.executor`), built by factories per attribute.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum


class Type(Enum):
    OBJ = "Obj"
    OBJSET = "ObjSet"
    INT = "Int"
    BOOL = "Bool"
    COLOR = "Concept[color]"
    MATERIAL = "Concept[material]"
    CATEGORY = "Concept[category]"
    ACTION = "Action"

    def __str__(self) -> str:
        return self.value


ATTRIBUTES: tuple[str, ...] = ("color", "material", "category")
CONCEPT_TYPE = {"color": Type.COLOR, "material": Type.MATERIAL, "category": Type.CATEGORY}
# Vocabulary kinds a concept argument may be drawn from, per attribute of filter_*.
ATTRIBUTE_KINDS = {"color": ("color",), "material": ("material",), "category": ("category", "open")}


@dataclass(frozen=True)
class Primitive:
    name: str
    inputs: tuple[Type, ...]
    output: Type
    arg_kinds: tuple[str, ...] = ()  # vocabulary kinds of the bracketed argument; () = no argument
    group: str = "symbolic"  # visual | spatial | symbolic | operational | action

    @property
    def takes_arg(self) -> bool:
        return bool(self.arg_kinds)

    @property
    def arity(self) -> int:
        return len(self.inputs)

    @property
    def tag(self) -> str | None:
        """The concept tag of the argument slot (CAT, COL, MAT, REL, LOC, HREL)."""
        from nsman.domain.vocabulary import TAG_OF_KIND

        return TAG_OF_KIND[self.arg_kinds[0]] if self.arg_kinds else None


def _library() -> dict[str, Primitive]:
    O, S, I, B, A = Type.OBJ, Type.OBJSET, Type.INT, Type.BOOL, Type.ACTION
    prims = [
        Primitive("scene", (), S, group="operational"),
        Primitive("unique", (S,), O, group="operational"),
    ]
    for a in ATTRIBUTES:
        c = CONCEPT_TYPE[a]
        prims += [
            Primitive(f"filter_{a}", (S,), S, ATTRIBUTE_KINDS[a], "visual"),
            Primitive(f"query_{a}", (O,), c, group="visual"),
            Primitive(f"same_{a}", (O,), S, group="visual"),
            Primitive(f"equal_{a}", (c, c), B),
        ]
    prims += [
        Primitive("relate", (O,), S, ("relation",), "spatial"),
        Primitive("locate", (S,), O, ("location", "relation"), "spatial"),
        Primitive("hyper_relate", (O, O), S, ("hyper",), "spatial"),
        Primitive("and", (S, S), S),
        Primitive("or", (S, S), S),
        Primitive("exist", (S,), B),
        Primitive("count", (S,), I),
        Primitive("equal_integer", (I, I), B),
        Primitive("greater", (I, I), B),
        Primitive("less", (I, I), B),
        Primitive("grasp", (O,), A, group="action"),
        Primitive("pick_and_place", (O, O), A, ("relation",), "action"),
        Primitive("sort", (S,), A, group="action"),
    ]
    return {p.name: p for p in prims}


PRIMITIVES: dict[str, Primitive] = _library()


def get_primitive(name: str) -> Primitive:
    try:
        return PRIMITIVES[name]
    except KeyError:
        raise KeyError(f"unknown primitive {name!r}") from None
