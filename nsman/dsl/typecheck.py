"""Static type checking of programs against the primitive signatures, before anything runs."""

from __future__ import annotations

from dataclasses import dataclass

from nsman.dsl.primitives import PRIMITIVES, Type
from nsman.dsl.program import Program


@dataclass
class ProgramTypeError(ValueError):
    """An ill-typed program: ``step`` is the 0-based index of the offending step (None: whole program)."""

    step: int | None
    primitive: str | None
    reason: str

    def __str__(self) -> str:
        if self.step is None:
            return self.reason
        return f"step {self.step} `{self.primitive}`: {self.reason}"


def check(program: Program) -> Type:
    """Return the program's output type, or raise :class:`ProgramTypeError` naming the step and reason."""
    stack: list[Type] = []
    for i, step in enumerate(program.steps):
        prim = PRIMITIVES.get(step.name)
        if prim is None:  # a hand-built Program (parse_program refuses unknown names)
            raise ProgramTypeError(i, step.name, f"unknown primitive {step.name!r}")
        k = prim.arity
        if len(stack) < k:
            raise ProgramTypeError(
                i, step.name, f"needs {k} input{'s' if k > 1 else ''}, but only {len(stack)} value(s) are available"
            )
        got = tuple(stack[len(stack) - k:]) if k else ()
        if got != prim.inputs:
            want = ", ".join(map(str, prim.inputs))
            have = ", ".join(map(str, got))
            raise ProgramTypeError(i, step.name, f"type mismatch: expects ({want}), got ({have})")
        if k:
            del stack[-k:]
        stack.append(prim.output)
    if len(stack) != 1:
        raise ProgramTypeError(
            None, None,
            f"program leaves {len(stack)} values ({', '.join(map(str, stack))}) instead of one: "
            "a binary primitive is missing or a branch is unused",
        )
    return stack[0]

