"""The free-form development set: instructions and questions written by hand, outside the templates.

``dev.jsonl`` (next to this file) holds one JSON object a line::

    {"id": "ff001", "text": "How many mugs can you see?", "task": "count",
     "program": "scene filter_category[mug] count", "typo": false, "note": "..."}

``task`` is one of :data:`TASKS`; ``program`` is the reference program in the DSL's string form
(:mod:`nsman.dsl.program`), scene-independent, so it can be executed on any scene; its denotation on
a scene is the gold answer (``python eval.py task=freeform``, :mod:`nsman.eval.freeform`).
``typo`` marks a text with a deliberate typo, ``note`` is free text. docs/freeform.md says how the
set was written.

:func:`load_dev_set` validates every line and raises :class:`DevSetError` naming the file, the line
and the field: bad JSON, a missing / unknown / mistyped field, a duplicate id or text, a program
that does not parse or type-check, a concept word the vocabulary does not know, an unknown task, or
a program whose answer type does not fit its task.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from nsman.checkpoint import InputError

DEV_SET = Path(__file__).with_name("dev.jsonl")

TASKS: tuple[str, ...] = ("count", "exist", "compare_number", "compare_attribute", "query", "ref", "grasp",
                          "pick_and_place", "sort")
# the step a program of the task ends with (None: any step of the right output type)
_LAST_STEP: dict[str, tuple[str, ...] | None] = {
    "count": ("count",), "exist": ("exist",), "compare_number": ("equal_integer", "greater", "less"),
    "compare_attribute": ("equal_color", "equal_material", "equal_category"),
    "query": ("query_color", "query_material", "query_category"), "ref": None,
    "grasp": ("grasp",), "pick_and_place": ("pick_and_place",), "sort": ("sort",),
}
REQUIRED = {"id": str, "text": str, "task": str, "program": str}
OPTIONAL = {"typo": bool, "note": str}


class DevSetError(InputError, ValueError):
    """A bad line of the free-form development set; the message names the file, line and field."""


@dataclass(frozen=True)
class FreeformItem:
    id: str
    text: str
    task: str
    program: str
    typo: bool = False
    note: str = ""
    line: int = 0  # 1-based line of the file


def _check_program(program: str, task: str, where: str) -> None:
    from nsman.domain.vocabulary import vocabulary
    from nsman.dsl.primitives import PRIMITIVES, Type
    from nsman.dsl.program import ProgramParseError, parse_program
    from nsman.dsl.typecheck import ProgramTypeError, check

    try:
        prog = parse_program(program)
    except ProgramParseError as e:
        raise DevSetError(f"{where}: field 'program': does not parse: {e}") from None
    try:
        out = check(prog)
    except ProgramTypeError as e:
        raise DevSetError(f"{where}: field 'program': ill-typed: {e}") from None
    vocab = vocabulary()
    for i, step in enumerate(prog.steps):
        kinds = PRIMITIVES[step.name].arg_kinds
        if step.arg is not None and vocab.resolve(kinds, step.arg) is None:
            raise DevSetError(f"{where}: field 'program': step {i} {step}: {step.arg!r} is no {'/'.join(kinds)} "
                              "concept of the vocabulary (nsman/domain/data/vocabulary.json, the catalogue's names)")
    last = prog.steps[-1].name
    want = _LAST_STEP[task]
    if (want is None and out is not Type.OBJ) or (want is not None and last not in want):
        fits = "an object (Obj)" if want is None else "a program ending in " + " | ".join(want)
        raise DevSetError(f"{where}: field 'program': task {task!r} needs {fits}, but the program ends in "
                          f"{last} ({out})")


def parse_line(raw: str, where: str) -> FreeformItem:
    """One line of the set as a checked item (``where``: 'file:line' for the messages)."""
    try:
        d = json.loads(raw)
    except json.JSONDecodeError as e:
        raise DevSetError(f"{where}: bad JSON: {e}") from None
    if not isinstance(d, dict):
        raise DevSetError(f"{where}: expected a JSON object, got {type(d).__name__}")
    for k, typ in REQUIRED.items():
        if k not in d:
            raise DevSetError(f"{where}: field {k!r}: missing")
        if not isinstance(d[k], typ) or not d[k].strip():
            raise DevSetError(f"{where}: field {k!r}: expected a non-empty string, got {d[k]!r}")
    for k, v in d.items():
        if k in REQUIRED:
            continue
        if k not in OPTIONAL:
            raise DevSetError(f"{where}: field {k!r}: unknown (fields: {', '.join([*REQUIRED, *OPTIONAL])})")
        if not isinstance(v, OPTIONAL[k]):
            raise DevSetError(f"{where}: field {k!r}: expected {OPTIONAL[k].__name__}, got {v!r}")
    if d["task"] not in TASKS:
        raise DevSetError(f"{where}: field 'task': unknown task {d['task']!r} (tasks: {', '.join(TASKS)})")
    _check_program(d["program"], d["task"], where)
    return FreeformItem(d["id"], d["text"], d["task"], d["program"], bool(d.get("typo", False)), d.get("note", ""))


def load_dev_set(path: str | Path = DEV_SET) -> list[FreeformItem]:
    """Every item of the set, in file order (blank lines skipped); DevSetError on the first bad line."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except FileNotFoundError:
        raise DevSetError(f"{path}: free-form development set not found") from None
    except (OSError, UnicodeDecodeError) as e:
        raise DevSetError(f"{path}: cannot read the free-form development set: {e}") from None
    items: list[FreeformItem] = []
    ids: dict[str, int] = {}
    texts: dict[str, int] = {}
    for n, raw in enumerate(lines, 1):
        if not raw.strip():
            continue
        where = f"{path}:{n}"
        it = parse_line(raw, where)
        if it.id in ids:
            raise DevSetError(f"{where}: field 'id': duplicate id {it.id!r} (first on line {ids[it.id]})")
        key = " ".join(it.text.lower().split())
        if key in texts:
            raise DevSetError(f"{where}: field 'text': duplicate text {it.text!r} (first on line {texts[key]})")
        ids[it.id], texts[key] = n, n
        items.append(FreeformItem(it.id, it.text, it.task, it.program, it.typo, it.note, n))
    if not items:
        raise DevSetError(f"{path}: the free-form development set is empty")
    return items


__all__ = ["DEV_SET", "TASKS", "DevSetError", "FreeformItem", "load_dev_set", "parse_line"]
