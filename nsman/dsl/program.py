"""Programs: chain-order sequences of primitive steps, ``fn`` or ``fn[arg]``.

    scene filter_category[book] filter_color[white] unique relate[front] filter_category[soda_can] count

Spaces are allowed inside brackets (``filter_category[coca-cola zero]``). Parsing checks primitive
names and argument presence; typing is checked separately by :func:`nsman.dsl.typecheck.check`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from nsman.dsl.primitives import PRIMITIVES

_TOKEN = re.compile(r"\s*([A-Za-z_][A-Za-z0-9_]*)(?:\[([^\[\]]*)\])?")


class ProgramParseError(ValueError):
    """A program text cannot be parsed; the message names the position and token."""


@dataclass(frozen=True)
class Step:
    name: str
    arg: str | None = None

    def __str__(self) -> str:
        return self.name if self.arg is None else f"{self.name}[{self.arg}]"

    def abstract(self) -> str:
        """The step with its argument replaced by its tag slot: ``filter_color[COL]``."""
        tag = PRIMITIVES[self.name].tag
        return self.name if tag is None else f"{self.name}[{tag}]"


@dataclass(frozen=True)
class Program:
    steps: tuple[Step, ...]

    @classmethod
    def parse(cls, text: str) -> Program:
        return parse_program(text)

    @classmethod
    def from_tokens(cls, tokens: list[str] | tuple[str, ...]) -> Program:
        return parse_program(" ".join(tokens))

    def __str__(self) -> str:
        return " ".join(str(s) for s in self.steps)

    def __len__(self) -> int:
        return len(self.steps)

    def __iter__(self):
        return iter(self.steps)

    def tokens(self) -> list[str]:
        return [str(s) for s in self.steps]

    def abstract_tokens(self) -> list[str]:
        return [s.abstract() for s in self.steps]

    def args(self) -> list[tuple[int, str]]:
        """(step index, argument) for every step that takes a concept argument."""
        return [(i, s.arg) for i, s in enumerate(self.steps) if s.arg is not None]


def make_step(index: int, name: str, arg: str | None) -> Step:
    """The checked step ``index`` of a program: a known primitive with an argument exactly when it takes
    one (whitespace inside the argument collapsed). Raises ProgramParseError naming the step."""
    prim = PRIMITIVES.get(name)
    where = f"step {index} {name!r}"
    if prim is None:
        raise ProgramParseError(f"{where}: unknown primitive")
    if arg is not None:
        if "[" in arg or "]" in arg:
            raise ProgramParseError(f"step {index}: argument {arg!r} contains a bracket")
        arg = " ".join(arg.split())
        if not arg:
            raise ProgramParseError(f"{where}: empty argument []")
    if prim.takes_arg and arg is None:
        raise ProgramParseError(f"{where}: needs an argument, e.g. {name}[...]")
    if not prim.takes_arg and arg is not None:
        raise ProgramParseError(f"{where}: takes no argument, got [{arg}]")
    return Step(name, arg)


def program_of(steps: list[tuple[str, str | None]]) -> Program:
    """The Program of (primitive, argument) pairs, each checked as :func:`parse_program` checks a token."""
    if not steps:
        raise ProgramParseError("empty program")
    return Program(tuple(make_step(i, name, arg) for i, (name, arg) in enumerate(steps)))


def parse_program(text: str) -> Program:
    if not isinstance(text, str) or not text.strip():
        raise ProgramParseError("empty program")
    steps: list[Step] = []
    pos = 0
    n = len(text)
    while pos < n:
        if text[pos:].strip() == "":
            break
        m = _TOKEN.match(text, pos)
        if m is None or m.end() == pos:
            bad = text[pos:].split()[0] if text[pos:].split() else text[pos:]
            raise ProgramParseError(f"cannot parse token {bad!r} at character {pos + 1}")
        end = m.end()
        if end < n and not text[end].isspace():
            bad = text[m.start(1):].split()[0]
            raise ProgramParseError(f"cannot parse token {bad!r} at character {m.start(1) + 1}")
        steps.append(make_step(len(steps), m.group(1), m.group(2)))
        pos = end
    if not steps:
        raise ProgramParseError("empty program")
    return Program(tuple(steps))


# the concept kinds a step's argument names (for canonical_program)
STEP_KINDS = {"filter_color": ("color",), "filter_material": ("material",), "filter_category": ("category", "open"),
              "relate": ("relation",), "pick_and_place": ("relation",), "locate": ("location",), "hyper_relate": ("hyper",)}


def canonical_program(program: str | Program) -> str:
    """The program with every argument as its concept value ('apple juice' -> juice_apple,
    'bigger than' -> bigger): parsing accuracy compares programs up to argument wording."""
    from nsman.domain.vocabulary import vocabulary

    vocab = vocabulary()
    steps = []
    for st in parse_program(str(program)).steps:
        arg = st.arg
        if arg is not None and st.name in STEP_KINDS:
            hits = [c.concept for c in vocab.lookup_any(arg) if c.kind in STEP_KINDS[st.name]]
            arg = hits[0] if hits else arg
        steps.append(str(Step(st.name, arg)))
    return " ".join(steps)
