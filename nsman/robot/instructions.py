"""Instructions for the robot trials: (text, gold program, gold action) on a ground-truth scene.

- ``grasp``: the question engine's own grasp templates (:mod:`nsman.questions`), so the trained
  parser has seen their phrasing; *simple* = a program of attributes and locations only,
  *complex* = one with a relation, hyper-relation or same-attribute step.
- ``pick_and_place`` and ``sort``: a small generator of referring expressions written here
  (the question engine has no such templates): the pick and reference objects are named by the
  fewest attributes that make them unique (*simple*) or by a relation to a unique anchor
  (*complex*); ``sort`` puts every object of an attribute (*simple*) or every object sharing an
  attribute with a unique reference (*complex*, "sort by reference") into the container.

Every program is checked on the ground-truth scene with the symbolic executor: its action must be
exactly the intended one. Targets must be graspable top-down (the ground-truth grasp annotation fits
the 8 cm opening); a pick_and_place relation must not already hold and must have a free spot.
"""

from __future__ import annotations

import random
from dataclasses import dataclass
from itertools import combinations

from nsman.dsl.executor import execute
from nsman.scene.graph import SceneGraph

ATTR_ORDER = ("color", "material", "category")  # the order of filters in a program (as the templates)
PLACE_RELATIONS = ("left", "right", "front", "behind")
RELATIONAL_STEPS = ("relate[", "hyper_relate[", "same_")


def query_kind(program: str) -> str:
    """simple: attributes / locations only; complex: a relation, hyper-relation or same-attribute step."""
    return "complex" if any(s in program for s in RELATIONAL_STEPS) else "simple"


@dataclass(frozen=True)
class Instruction:
    text: str
    program: str
    action: dict  # {"action", "targets" (GT ids), "relation"}
    query: str  # simple | complex
    family: str = ""


def graspable(o) -> bool:
    return o.grasp is not None and o.grasp.quality > 0 and o.grasp.width <= 0.075


def _word(kind: str, value: str, rng: random.Random) -> str:
    from nsman.domain.vocabulary import vocabulary

    words = vocabulary().concept(kind, value).words
    w = words[rng.randrange(len(words))]
    return getattr(w, "word", w)


def _run(program: str, scene: SceneGraph):
    r = execute(program, scene, trace=False)
    return r.answer_json() if r.ok else None


def describe_unique(scene: SceneGraph, oid: int, rng: random.Random) -> tuple[str, str] | None:
    """(phrase, program steps) naming object ``oid`` by the fewest attributes that make it unique."""
    o = scene.objects[scene.index_of[oid]]
    for k in (1, 2, 3):
        subsets = [c for c in combinations(ATTR_ORDER, k) if "category" in c or k == 3]
        rng.shuffle(subsets)
        for attrs in subsets:
            attrs = tuple(a for a in ATTR_ORDER if a in attrs)
            prog = "scene " + " ".join(f"filter_{a}[{o.attribute(a)}]" for a in attrs) + " unique"
            r = execute(prog, scene, trace=False)
            if r.ok and r.answer == oid:
                words = [_word(a, o.attribute(a), rng) for a in attrs]
                return " ".join(words), prog
    return None


def describe_relational(scene: SceneGraph, oid: int, rng: random.Random) -> tuple[str, str] | None:
    """(phrase, steps) naming ``oid`` by its category and a relation to a uniquely named anchor."""
    o = scene.objects[scene.index_of[oid]]
    anchors = [a.id for a in scene.objects if a.id != oid]
    rng.shuffle(anchors)
    rels = list(PLACE_RELATIONS)
    for aid in anchors:
        anchor = describe_unique(scene, aid, rng)
        if anchor is None:
            continue
        rng.shuffle(rels)
        for rel in rels:
            for attrs in (("category",), ("color", "category")):
                prog = f"{anchor[1]} relate[{rel}] " + " ".join(f"filter_{a}[{o.attribute(a)}]" for a in attrs) + " unique"
                r = execute(prog, scene, trace=False)
                if r.ok and r.answer == oid:
                    words = " ".join(_word(a, o.attribute(a), rng) for a in attrs)
                    return f"{words} {_word('relation', rel, rng)} the {anchor[0]}", prog
    return None


def _ref(scene, oid, query, rng):
    return describe_unique(scene, oid, rng) if query == "simple" else describe_relational(scene, oid, rng)


PP_PHRASES = ("put the {a} {rel} the {b}", "place the {a} {rel} the {b}", "move the {a} {rel} the {b}",
              "pick up the {a} and put it {rel} the {b}")
SORT_SIMPLE = ("put all the {set} objects in the box", "sort the {set} objects into the container",
               "put every {set} object into the box")
SORT_COMPLEX = ("put everything of the same {attr} as the {b} in the box",
                "sort all objects with the same {attr} as the {b} into the container")


def pick_and_place_instruction(scene: SceneGraph, rng: random.Random, query: str, feasible=None) -> Instruction | None:
    """``feasible(a_id, b_id, rel) -> bool``: the trial's check that a free spot exists (on GT boxes)."""
    objs = [o for o in scene.objects if graspable(o)]
    rng.shuffle(objs)
    for a in objs:
        for b in rng.sample(list(scene.objects), len(scene.objects)):
            if b.id == a.id:
                continue
            rels = list(PLACE_RELATIONS)
            rng.shuffle(rels)
            for rel in rels:
                if scene.relation(rel)[scene.index_of[a.id], scene.index_of[b.id]]:
                    continue  # already true: nothing to do
                if feasible is not None and not feasible(a.id, b.id, rel):
                    continue
                ra, rb = _ref(scene, a.id, query, rng), describe_unique(scene, b.id, rng)
                if ra is None or rb is None:
                    continue
                prog = f"{ra[1]} {rb[1]} pick_and_place[{rel}]"
                want = {"action": "pick_and_place", "targets": [a.id, b.id], "relation": rel}
                if _run(prog, scene) != want:
                    continue
                text = PP_PHRASES[rng.randrange(len(PP_PHRASES))].format(a=ra[0], rel=_word("relation", rel, rng), b=rb[0])
                return Instruction(text[0].upper() + text[1:] + ".", prog, want, query, "pick_and_place")
    return None


def sort_instruction(scene: SceneGraph, rng: random.Random, query: str, max_set: int = 3) -> Instruction | None:
    """Sets of 2..max_set objects first, else a single one."""
    for min_set in (2, 1):
        ins = _sort_instruction(scene, rng, query, min_set, max_set)
        if ins is not None:
            return ins
    return None


def _sort_instruction(scene: SceneGraph, rng: random.Random, query: str, min_set: int, max_set: int) -> Instruction | None:
    order = list(scene.objects)
    rng.shuffle(order)
    for attr in rng.sample(["color", "material", "category"], 3):
        for ref in order:
            members = [o for o in scene.objects if o.attribute(attr) == ref.attribute(attr)]
            if query == "complex":
                members = [o for o in members if o.id != ref.id]
            if not min_set <= len(members) <= max_set or not all(graspable(o) for o in members):
                continue
            if query == "simple":
                prog = f"scene filter_{attr}[{ref.attribute(attr)}] sort"
                phrase = SORT_SIMPLE[rng.randrange(len(SORT_SIMPLE))]
                if attr == "category":
                    text = f"put every {_word('category', ref.category, rng)} in the box"
                else:
                    text = phrase.format(set=_word(attr, ref.attribute(attr), rng))
            else:
                rb = describe_unique(scene, ref.id, rng)
                if rb is None:
                    continue
                prog = f"{rb[1]} same_{attr} sort"
                text = SORT_COMPLEX[rng.randrange(len(SORT_COMPLEX))].format(attr=attr.replace("color", "colour"), b=rb[0])
            want = {"action": "sort", "targets": sorted(o.id for o in members), "relation": None}
            if _run(prog, scene) != want:
                continue
            return Instruction(text[0].upper() + text[1:] + ".", prog, want, query, "sort")
    return None


def grasp_instruction(scene: SceneGraph, rng: random.Random, query: str, engine=None) -> Instruction | None:
    """A grasp question of the template engine whose target is graspable."""
    from nsman.questions.engine import QuestionEngine

    engine = engine or QuestionEngine(balancer=_NoBalance())
    temps = [t for ts in engine.templates.values() for t in ts if t.task == "grasp"]
    rng.shuffle(temps)
    for t in temps:
        rec = engine.instantiate(t, scene, rng, "train")
        if rec is None or query_kind(rec["program"]) != query:
            continue
        tid = rec["answer"]["targets"][0]
        if not graspable(scene.objects[scene.index_of[tid]]):
            continue
        return Instruction(rec["question"], rec["program"], rec["answer"], query, rec["family"])
    return None


class _NoBalance:
    """The engine's answer balancer is for datasets; a trial takes any valid question."""

    def accept(self, *a) -> bool:
        return True

    def add(self, *a) -> None:
        pass
