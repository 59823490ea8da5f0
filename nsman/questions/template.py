"""Question templates as data: loading, validation (errors name the file and the field), compilation.

A family file ``templates/<family>.json`` is ``{"family": str, "templates": [template, ...]}``; a template
is::

    {"id": 0, "task": "count",
     "text": ["How many <C1> <M1> <Y1s> are there?", ...],      # phrasings (at least one)
     "program": "scene filter_color[<C1>] filter_material[<M1>] filter_category[<Y1>] count",
     "constraints": [{"type": "NOT_NULL", "slots": ["<Y1>"]}]}  # optional

Slots are ``<T#>`` with T one of Y (category), C (colour), M (material), X (open instance-level name),
L (location), R (relation), H (hyper-relation); ``<Y#s>`` is the plural form. The digit groups the
slots describing one object. C, M, Y and L may be left empty when instantiated (the word disappears
from the text and the step from the program; an empty Y reads "thing"/"object"); X, R and H are always
filled. In phrasings, ``[words]`` are optional and ``{a|b}`` are alternatives. Every slot of the program
occurs exactly once in every phrasing.

Constraint types: ``NOT_NULL`` (each listed slot filled), ``ANY_NOT_NULL`` (at least one filled),
``NOT_BOTH_ZERO`` (compare_number: the two counts are not both 0).
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from functools import cache
from pathlib import Path

from nsman.dsl.primitives import PRIMITIVES

TEMPLATE_DIR = Path(__file__).resolve().parent / "templates"
FAMILIES: tuple[str, ...] = (
    "compare_integer", "comparison", "zero_hop", "one_hop", "two_hop", "hyper_one_hop", "hyper_two_hop",
    "single_and", "single_or", "same_relate", "return",
)
TASKS: tuple[str, ...] = ("count", "exist", "query", "compare_number", "compare_attribute", "ref", "grasp")
SLOT_KIND = {"Y": "category", "X": "open", "C": "color", "M": "material", "L": "location", "R": "relation",
             "H": "hyper"}
OPTIONAL_SLOTS = frozenset("CMYL")
# which slot letters each argument-taking primitive accepts
OP_SLOTS = {
    "filter_color": "C", "filter_material": "M", "filter_category": "YX", "locate": "L", "relate": "R",
    "hyper_relate": "H",
}
CONSTRAINT_TYPES = ("NOT_NULL", "ANY_NOT_NULL", "NOT_BOTH_ZERO")
# the last primitive each task's program must end with
TASK_END = {
    "count": ("count",), "exist": ("exist",), "query": ("query_color", "query_material", "query_category"),
    "compare_number": ("equal_integer", "greater", "less"),
    "compare_attribute": ("equal_color", "equal_material", "equal_category"),
    "ref": ("unique", "locate"), "grasp": ("grasp",),
}

SLOT_RE = re.compile(r"<([YXCMLRH])(\d+)(s?)>")
_TEXT_TOKEN = re.compile(r"\[|\]|\{[^{}]*\}|<[A-Za-z]\d+s?>|[?.,;!]|[^\s\[\]{}<>?.,;!]+")
_STEP_RE = re.compile(r"^([a-z_]+)(?:\[([^\[\]]+)\])?$")


class TemplateError(ValueError):
    """A template file is malformed; the message names the file and the field."""


@dataclass(frozen=True)
class Part:
    """One piece of a compiled phrasing: a literal word, a slot, or a choice among literal phrases."""

    kind: str  # word | slot | alt
    value: str = ""  # the word, or the slot name ('C1')
    plural: bool = False
    options: tuple[tuple[str, ...], ...] = ()  # alt: alternative word sequences (may be empty)


@dataclass(frozen=True)
class TemplateStep:
    op: str
    slot: str | None = None  # slot name ('C1') or None
    literal: str | None = None  # a fixed argument


@dataclass(frozen=True)
class Template:
    family: str
    id: int
    task: str
    text: tuple[str, ...]
    program: str
    constraints: tuple[dict, ...]
    steps: tuple[TemplateStep, ...]
    phrasings: tuple[tuple[Part, ...], ...]
    slots: tuple[str, ...]  # slot names in program order

    @property
    def key(self) -> str:
        return f"{self.family}/{self.id}"


def kind_of(slot: str) -> str:
    return SLOT_KIND[slot[0]]


def compile_phrasing(text: str, where: str) -> tuple[Part, ...]:
    parts: list[Part] = []
    optional: list[str] | None = None
    for tok in _TEXT_TOKEN.findall(text):
        if tok == "[":
            if optional is not None:
                raise TemplateError(f"{where}: nested '[' in {text!r}")
            optional = []
            continue
        if tok == "]":
            if optional is None:
                raise TemplateError(f"{where}: unmatched ']' in {text!r}")
            parts.append(Part("alt", options=(tuple(optional), ())))
            optional = None
            continue
        if optional is not None:
            if tok.startswith("<") or tok.startswith("{"):
                raise TemplateError(f"{where}: only plain words may be optional, got {tok!r} in {text!r}")
            optional.append(tok)
            continue
        if tok.startswith("{"):
            opts = tuple(tuple(o.split()) for o in tok[1:-1].split("|"))
            if len(opts) < 2:
                raise TemplateError(f"{where}: alternatives {tok!r} need at least two options")
            parts.append(Part("alt", options=opts))
        elif tok.startswith("<"):
            m = SLOT_RE.fullmatch(tok)
            if m is None:
                raise TemplateError(f"{where}: unknown slot {tok!r} in {text!r}")
            if m.group(3) and m.group(1) != "Y":
                raise TemplateError(f"{where}: only category slots have a plural form, got {tok!r}")
            parts.append(Part("slot", m.group(1) + m.group(2), plural=bool(m.group(3))))
        else:
            parts.append(Part("word", tok))
    if optional is not None:
        raise TemplateError(f"{where}: unclosed '[' in {text!r}")
    return tuple(parts)


def compile_program(program: str, task: str, where: str) -> tuple[TemplateStep, ...]:
    steps = []
    for k, tok in enumerate(program.split()):
        m = _STEP_RE.match(tok)
        if m is None:
            raise TemplateError(f"{where}: step {k} {tok!r} is not 'name' or 'name[arg]'")
        op, arg = m.group(1), m.group(2)
        if op not in PRIMITIVES:
            raise TemplateError(f"{where}: step {k}: unknown primitive {op!r}")
        takes = PRIMITIVES[op].takes_arg
        if takes and arg is None:
            raise TemplateError(f"{where}: step {k} {op!r} needs an argument")
        if not takes and arg is not None:
            raise TemplateError(f"{where}: step {k} {op!r} takes no argument")
        if arg is None:
            steps.append(TemplateStep(op))
            continue
        sm = SLOT_RE.fullmatch(arg)
        if sm is None:
            steps.append(TemplateStep(op, literal=arg))
            continue
        if sm.group(3):
            raise TemplateError(f"{where}: step {k}: program slots have no plural form ({arg!r})")
        letter = sm.group(1)
        if letter not in OP_SLOTS.get(op, ""):
            raise TemplateError(f"{where}: step {k}: {op!r} cannot take a {SLOT_KIND[letter]} slot {arg!r}")
        steps.append(TemplateStep(op, slot=letter + sm.group(2)))
    if not steps:
        raise TemplateError(f"{where}: empty program")
    ends = TASK_END[task]
    if steps[-1].op not in ends:
        raise TemplateError(f"{where}: a {task} program ends with one of {', '.join(ends)}, not {steps[-1].op!r}")
    return tuple(steps)


def parse_template(raw: object, family: str, label: str, index: int) -> Template:
    where = f"{label}: templates[{index}]"
    if not isinstance(raw, dict):
        raise TemplateError(f"{where}: expected an object")
    unknown = set(raw) - {"id", "task", "text", "program", "constraints", "note"}
    if unknown:
        raise TemplateError(f"{where}: unknown field(s) {', '.join(sorted(unknown))}")
    tid = raw.get("id")
    if not isinstance(tid, int) or isinstance(tid, bool) or tid < 0:
        raise TemplateError(f"{where}.id: expected a non-negative integer, got {tid!r}")
    task = raw.get("task")
    if task not in TASKS:
        raise TemplateError(f"{where}.task: {task!r} is not one of {', '.join(TASKS)}")
    program = raw.get("program")
    if not isinstance(program, str) or not program.strip():
        raise TemplateError(f"{where}.program: expected a non-empty string")
    steps = compile_program(program, task, f"{where}.program")
    slots = tuple(s.slot for s in steps if s.slot is not None)
    if len(set(slots)) != len(slots):
        raise TemplateError(f"{where}.program: a slot is used by two steps ({', '.join(slots)})")
    text = raw.get("text")
    if not isinstance(text, list) or not text or not all(isinstance(t, str) and t.strip() for t in text):
        raise TemplateError(f"{where}.text: expected a non-empty list of phrasings")
    phrasings = []
    for j, t in enumerate(text):
        parts = compile_phrasing(t, f"{where}.text[{j}]")
        used = [p.value for p in parts if p.kind == "slot"]
        for s in slots:
            if used.count(s) != 1:
                raise TemplateError(f"{where}.text[{j}]: slot <{s}> occurs {used.count(s)} times, expected once")
        extra = set(used) - set(slots)
        if extra:
            raise TemplateError(f"{where}.text[{j}]: slot(s) {', '.join(sorted(extra))} are not in the program")
        phrasings.append(parts)
    constraints = raw.get("constraints", [])
    if not isinstance(constraints, list):
        raise TemplateError(f"{where}.constraints: expected a list")
    for j, c in enumerate(constraints):
        cw = f"{where}.constraints[{j}]"
        if not isinstance(c, dict) or c.get("type") not in CONSTRAINT_TYPES:
            raise TemplateError(f"{cw}.type: expected one of {', '.join(CONSTRAINT_TYPES)}")
        if c["type"] in ("NOT_NULL", "ANY_NOT_NULL"):
            cs = c.get("slots")
            if not isinstance(cs, list) or not cs:
                raise TemplateError(f"{cw}.slots: expected a non-empty list of slots")
            for s in cs:
                m = SLOT_RE.fullmatch(s) if isinstance(s, str) else None
                if m is None or m.group(1) + m.group(2) not in slots:
                    raise TemplateError(f"{cw}.slots: {s!r} is not a slot of the program")
    return Template(family, tid, task, tuple(text), program, tuple(constraints), steps, tuple(phrasings), slots)


def load_family(path: Path | str) -> list[Template]:
    path = Path(path)
    label = path.name
    try:
        raw = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as e:
        raise TemplateError(f"{label}: malformed JSON at line {e.lineno}: {e.msg}") from None
    if not isinstance(raw, dict):
        raise TemplateError(f"{label}: expected an object with 'family' and 'templates'")
    family = raw.get("family")
    if family != path.stem:
        raise TemplateError(f"{label}.family: {family!r} does not match the file name {path.stem!r}")
    items = raw.get("templates")
    if not isinstance(items, list) or not items:
        raise TemplateError(f"{label}.templates: expected a non-empty list")
    out = [parse_template(t, family, label, i) for i, t in enumerate(items)]
    ids = [t.id for t in out]
    if ids != list(range(len(ids))):
        raise TemplateError(f"{label}.templates: ids must be 0..{len(ids) - 1} in order, got {ids[:10]}...")
    return out


def load_templates(directory: Path | str | None = None) -> dict[str, list[Template]]:
    """All families of a template directory (default: the packaged one), keyed by family."""
    d = Path(directory) if directory is not None else TEMPLATE_DIR
    files = sorted(d.glob("*.json"))
    if not files:
        raise TemplateError(f"{d}: no template files")
    return {f.stem: load_family(f) for f in files}


@cache
def default_templates() -> dict[str, list[Template]]:
    return load_templates(TEMPLATE_DIR)


__all__ = [
    "FAMILIES", "TASKS", "Template", "TemplateError", "TemplateStep", "default_templates", "kind_of",
    "load_family", "load_templates",
]
