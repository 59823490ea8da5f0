"""The stack executor: runs a Program on a scene through a grounding backend, step by step.

Each step pops its inputs from the stack (binary primitives consume the two most recent branches,
deepest first), calls its handler and pushes the output. Execution returns an
:class:`ExecutionResult` with the answer and the full trace, or with a :class:`Failure` that says
which step failed and why. Failures are values, never exceptions: an ill-typed program, an empty
set or several objects into ``unique``, a tie in ``locate``, an unknown concept word.

Internally an ObjSet is a boolean mask over the scene's objects and an Obj is a row index; the
result and the trace report object ids (as in mask.png).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from nsman.dsl.backends.base import Backend, Grounding, UnknownConcept
from nsman.dsl.primitives import ATTRIBUTES, PRIMITIVES, Type
from nsman.dsl.program import Program, Step, parse_program
from nsman.dsl.typecheck import ProgramTypeError, check
from nsman.scene.graph import SceneGraph


@dataclass(frozen=True)
class Failure:
    """Why a program could not produce an answer. ``step`` is 0-based (None: the whole program)."""

    step: int | None
    primitive: str | None
    reason: str
    objects: tuple[int, ...] = ()  # object ids involved (tied, ambiguous, ...)
    kind: str = "runtime"  # type | concept | empty | ambiguous | tie | runtime

    def __str__(self) -> str:
        if self.step is None:
            return self.reason
        return f"step {self.step} `{self.primitive}`: {self.reason}"


@dataclass(frozen=True)
class ActionRequest:
    """What an action primitive asks the robot to do: target object ids and, for placing, a relation."""

    action: str  # grasp | pick_and_place | sort
    targets: tuple[int, ...]
    relation: str | None = None

    def to_json(self) -> dict[str, Any]:
        return {"action": self.action, "targets": list(self.targets), "relation": self.relation}


@dataclass(slots=True)
class TraceStep:
    """One executed step. Values are kept raw (masks, row indices) and reported as ids on access."""

    index: int
    step: Step
    raw_inputs: tuple[Any, ...]
    raw_output: Any
    ids: np.ndarray = field(repr=False)
    note: str = ""  # how a step decided when it departed from its plain rule (e.g. a relaxed ``unique``)

    @property
    def type(self) -> Type:
        return PRIMITIVES[self.step.name].output

    @property
    def inputs(self) -> tuple[Any, ...]:
        types = PRIMITIVES[self.step.name].inputs
        return tuple(_report(v, t, self.ids) for v, t in zip(self.raw_inputs, types))

    @property
    def output(self) -> Any:
        return _report(self.raw_output, self.type, self.ids)


class StepFailure(Exception):
    """Raised by a handler; the executor turns it into a Failure value."""

    def __init__(self, reason: str, objects: tuple[int, ...] = (), kind: str = "runtime"):
        super().__init__(reason)
        self.reason, self.objects, self.kind = reason, objects, kind


@dataclass
class ExecutionResult:
    program: Program
    answer: Any = None
    answer_type: Type | None = None
    trace: list[TraceStep] = field(default_factory=list)
    failure: Failure | None = None
    near_misses: int = 0  # ``unique`` steps that took the nearest miss of an empty set (a relaxed match)

    @property
    def ok(self) -> bool:
        return self.failure is None

    def answer_json(self) -> Any:
        """Canonical JSON answer: yes/no, an int, a concept value, an object id, ids, or an action dict."""
        return to_json(self.answer, self.answer_type)

    def format_trace(self, scene: SceneGraph | None = None) -> str:
        names = {o.id: o.instance for o in scene.objects} if scene is not None else {}
        width = max((len(str(t.step)) for t in self.trace), default=10)
        lines = []
        for t in self.trace:
            lines.append(f"step {t.index:>2}  {str(t.step):<{width}}  -> {t.type}: {describe(t.output, t.type, names)}"
                         + (f"  ({t.note})" if t.note else ""))
        if self.failure is not None:
            lines.append(f"FAILED {self.failure}")
        else:
            lines.append(f"answer: {describe(self.answer, self.answer_type, names)}")
        return "\n".join(lines)


def to_json(value: Any, typ: Type | None) -> Any:
    if typ is Type.BOOL:
        return "yes" if value else "no"
    if typ is Type.OBJSET:
        return sorted(value)
    if typ is Type.ACTION:
        return value.to_json()
    return value


def describe(value: Any, typ: Type | None, names: dict[int, str]) -> str:
    if typ is Type.OBJSET:
        ids = sorted(value)
        return "{" + ", ".join(f"{i} {names[i]}" if i in names else str(i) for i in ids) + "}"
    if typ is Type.OBJ:
        return f"{value} {names[value]}" if value in names else str(value)
    if typ is Type.BOOL:
        return "yes" if value else "no"
    if typ is Type.ACTION:
        tgt = ", ".join(f"{i} {names[i]}" if i in names else str(i) for i in value.targets)
        return f"{value.action}({tgt}{', ' + value.relation if value.relation else ''})"
    return str(value)


# ----------------------------------------------------------------------------- handlers
# A handler receives the execution context, the step's argument and its inputs (internal values:
# masks and row indices) and returns the output; it raises StepFailure to fail the step.


@dataclass
class Context:
    scene: SceneGraph
    g: Grounding
    ids: np.ndarray
    descs: list[str]  # a human description per stack entry, for failure messages
    note: str = ""  # set by a handler for the current step's trace entry
    near_misses: int = 0

    def id_list(self, mask: np.ndarray) -> tuple[int, ...]:
        return tuple(int(i) for i in self.ids[mask])


Handler = Callable[..., Any]
HANDLERS: dict[str, Handler] = {}


def _scene(ctx: Context, arg):
    return np.ones(ctx.g.n, dtype=bool)


def _unique(ctx: Context, arg, s):
    k = int(s.sum())
    if k == 1:
        return int(np.flatnonzero(s)[0])
    relax = getattr(ctx.g, "relax_unique", None)  # a backend with scores may resolve a near-miss / clear winner
    if relax is not None:
        i = relax(s)
        if i is not None:
            ctx.near_misses += k == 0
            ctx.note = (f"no exact match; took the nearest miss {int(ctx.ids[int(i)])}" if k == 0 else
                        f"{k} candidates ({', '.join(map(str, ctx.id_list(s)))}); took the clear best {int(ctx.ids[int(i)])}")
            return int(i)
    what = ctx.descs[-1]
    if k == 0:
        raise StepFailure(f"no object matches '{what}'" if what else "the set is empty", kind="empty")
    ids = ctx.id_list(s)
    listed = ", ".join(map(str, ids))
    if what:
        raise StepFailure(f"{k} objects match '{what}' (ids {listed})", ids, kind="ambiguous")
    raise StepFailure(f"{k} objects in the set (ids {listed}), expected exactly one", ids, kind="ambiguous")


def make_filter(attr: str) -> Handler:
    def handler(ctx: Context, arg, s):
        return ctx.g.filter(attr, s, arg)

    return handler


def make_query(attr: str) -> Handler:
    def handler(ctx: Context, arg, o):
        return ctx.g.query(attr, o)

    return handler


def make_same(attr: str) -> Handler:
    def handler(ctx: Context, arg, o):
        return ctx.g.same(attr, o)

    return handler


def make_equal(attr: str) -> Handler:
    def handler(ctx: Context, arg, a, b):
        return a == b

    return handler


def _relate(ctx: Context, arg, o):
    return ctx.g.relate(arg, o)


def _locate(ctx: Context, arg, s):
    if not s.any():
        what = f" ('{ctx.descs[-1]}' matches nothing)" if ctx.descs[-1] else ""
        raise StepFailure(f"no object to choose the {arg}-most from{what}", kind="empty")
    scores = ctx.g.locate_scores(arg, s)
    members = np.flatnonzero(s)
    best = scores[members].max()
    top = members[scores[members] == best]
    if len(top) > 1:
        ids = tuple(int(ctx.ids[i]) for i in top)
        raise StepFailure(f"tie for '{arg}' between ids {', '.join(map(str, ids))}", ids, kind="tie")
    return int(top[0])


def _hyper_relate(ctx: Context, arg, m, k):
    return ctx.g.hyper_relate(arg, m, k)


def _and(ctx, arg, a, b):
    return a & b


def _or(ctx, arg, a, b):
    return a | b


def _exist(ctx, arg, s):
    return bool(s.any())


def _count(ctx, arg, s):
    return int(s.sum())


def _equal_integer(ctx, arg, a, b):
    return a == b


def _greater(ctx, arg, a, b):
    return a > b


def _less(ctx, arg, a, b):
    return a < b


def _grasp(ctx: Context, arg, o):
    return ActionRequest("grasp", (int(ctx.ids[o]),))


def _pick_and_place(ctx: Context, arg, o, target):
    if o == target:
        raise StepFailure("cannot place an object relative to itself", (int(ctx.ids[o]),))
    rel = ctx.g.resolve_relation(arg)
    return ActionRequest("pick_and_place", (int(ctx.ids[o]), int(ctx.ids[target])), rel)


def _sort(ctx: Context, arg, s):
    if not s.any():
        raise StepFailure("nothing to sort: the set is empty", kind="empty")
    return ActionRequest("sort", ctx.id_list(s))


HANDLERS.update(
    scene=_scene, unique=_unique, relate=_relate, locate=_locate, hyper_relate=_hyper_relate,
    count=_count, exist=_exist, equal_integer=_equal_integer, greater=_greater, less=_less,
    grasp=_grasp, pick_and_place=_pick_and_place, sort=_sort,
)
HANDLERS["and"] = _and
HANDLERS["or"] = _or
for _a in ATTRIBUTES:
    HANDLERS[f"filter_{_a}"] = make_filter(_a)
    HANDLERS[f"query_{_a}"] = make_query(_a)
    HANDLERS[f"same_{_a}"] = make_same(_a)
    HANDLERS[f"equal_{_a}"] = make_equal(_a)
assert set(HANDLERS) == set(PRIMITIVES), set(PRIMITIVES) ^ set(HANDLERS)


_CONNECTORS = ("of", "to", "from", "than", "as")


def _joined(arg, connector: str) -> str:
    """A relation phrase and its connector, once: 'left' -> 'left of', 'left of' and 'closer to' as they are."""
    words = str(arg).split()
    return str(arg) if words and words[-1] in _CONNECTORS else f"{arg} {connector}"


def _describe_step(step: Step, in_descs: list[str]) -> str:
    """Running description of a branch for failure messages ('white book', 'front of white book')."""
    n = step.name
    if n == "scene":
        return ""
    if n.startswith("filter_"):
        return f"{step.arg} {in_descs[0]}".strip() if in_descs[0] else step.arg  # type: ignore[return-value]
    if n == "relate":
        return f"{_joined(step.arg, 'of')} {in_descs[0] or 'it'}"
    if n == "hyper_relate":
        return f"{_joined(step.arg, 'to')} {in_descs[0] or 'it'} than {in_descs[1] or 'it'}"
    if n.startswith("same_"):
        return f"same {n[5:]} as {in_descs[0] or 'it'}"
    if n in ("and", "or"):
        return f"{in_descs[0]} {n} {in_descs[1]}"
    return in_descs[0] if in_descs else ""


# ----------------------------------------------------------------------------- execution


def _report(value: Any, typ: Type, ids: np.ndarray) -> Any:
    if typ is Type.OBJSET:
        return frozenset(int(i) for i in ids[value])
    if typ is Type.OBJ:
        return int(ids[value])
    return value


def execute(
    program: Program | str,
    scene: SceneGraph,
    backend: Backend | None = None,
    *,
    trace: bool = True,
) -> ExecutionResult:
    """Run ``program`` on ``scene``. A str program is parsed first (ProgramParseError on bad text)."""
    if isinstance(program, str):
        program = parse_program(program)
    if not isinstance(program, Program):
        raise TypeError(f"execute: program: expected a Program or program text, got {type(program).__name__}")
    result = ExecutionResult(program)
    try:
        out_type = check(program)
    except ProgramTypeError as e:
        result.failure = Failure(e.step, e.primitive, e.reason, kind="type")
        return result
    if backend is None:
        from nsman.dsl.backends.symbolic import SymbolicBackend

        backend = SymbolicBackend.default()
    g = backend.bind(scene, program)
    ctx = Context(scene, g, scene.ids, [])
    stack: list[Any] = []
    descs = ctx.descs
    for i, step in enumerate(program.steps):
        prim = PRIMITIVES[step.name]
        k = prim.arity
        inputs = stack[len(stack) - k:] if k else []
        in_descs = descs[len(descs) - k:] if k else []
        try:
            out = HANDLERS[step.name](ctx, step.arg, *inputs)
            result.near_misses = ctx.near_misses
        except StepFailure as e:
            result.failure = Failure(i, step.name, e.reason, e.objects, e.kind)
            return result
        except UnknownConcept as e:
            result.failure = Failure(i, step.name, str(e), kind="concept")
            return result
        if k:
            del stack[-k:]
            del descs[-k:]
        stack.append(out)
        descs.append(_describe_step(step, in_descs))
        note, ctx.note = ctx.note, ""
        if trace:
            result.trace.append(TraceStep(i, step, tuple(inputs), out, ctx.ids, note))
    result.answer = _report(stack[0], out_type, ctx.ids)
    result.answer_type = out_type
    return result
