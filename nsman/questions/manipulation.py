"""Manipulation instructions: (text, gold program, gold action) on a ground-truth scene graph.

The question engine's ``pick_and_place`` and ``sort`` templates (the paper, "Extending to More
Manipulation Tasks": "10 instruction-program pairs for 50 novel synthetic scenes"), written as
generators rather than ``templates/*.json`` entries because their arguments depend on the scene
(which attributes make an object unique, whether a relation already holds):

- ``grasp``: the engine's own grasp templates (:mod:`nsman.questions.engine`), so the trained parser
  has seen their phrasing; *simple* = a program of attributes and locations only, *complex* = one
  with a relation, hyper-relation or same-attribute step.
- ``pick_and_place``: the pick and reference objects are named by the fewest attributes that make
  them unique (*simple*) or by a relation to a unique anchor (*complex*).
- ``sort``: every object of an attribute (*simple*) or every object sharing an attribute with a
  unique reference (*complex*, "sort by reference") goes into the container.

Every program is checked on the ground-truth scene with the symbolic executor: its action must be
exactly the intended one. Targets must be graspable top-down (the ground-truth grasp annotation fits
the 8 cm opening); a pick_and_place relation must not already hold (and, given ``feasible``, must
have a free spot). Each :class:`Instruction` carries a question-engine style record (words, IOB
tags, args, programs) for the parser: :func:`manipulation_records` writes ``per_scene`` of them for
one scene, the training pairs of ``python train.py stage=parser_manip``.
"""

from __future__ import annotations

import random
from dataclasses import dataclass
from itertools import combinations

from nsman.dsl.executor import execute
from nsman.questions.text import pluralise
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
    record: dict | None = None  # the question-engine style record (words, tags, args): parser fine-tuning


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


TAG = {"color": "COL", "material": "MAT", "category": "CAT", "open": "CAT", "relation": "REL", "location": "LOC"}


@dataclass
class Expr:
    """A tagged phrase and its program steps: tokens are (word, IOB tag, program step of a concept's
    first word or None, concept kind, concept value)."""

    steps: list[str]
    toks: list[tuple[str, str, int | None, str | None, str | None]]

    @staticmethod
    def words(text: str) -> list[tuple]:
        return [(w, "O", None, None, None) for w in text.split()]

    @staticmethod
    def concept(kind: str, value: str, step: int, rng: random.Random, plural: bool = False) -> list[tuple]:
        """A concept's tagged phrase (``plural``: its last word inflected, "juice boxes")."""
        ws = _word(kind, value, rng).split()
        if plural:
            ws[-1] = pluralise(ws[-1])
        t = TAG[kind]
        return [(ws[0], f"B-{t}", step, kind, value)] + [(w, f"I-{t}", None, None, None) for w in ws[1:]]

    def shifted(self, k: int) -> list[tuple]:
        return [(w, t, None if s is None else s + k, kd, v) for w, t, s, kd, v in self.toks]


def record_of(steps: list[str], toks: list[tuple], family: str) -> dict:
    """A question-engine style record (words, tags, args, programs) of a tagged instruction."""
    from nsman.domain.words import split_words
    from nsman.dsl.program import parse_program

    words, tags, args = [], [], []
    for w, t, step, kind, value in toks:
        if step is not None:
            args.append([len(words), None, kind, value, step])
        words.append(w.lower())
        tags.append(t)
    for a in args:  # a concept phrase ends where its I- tags end
        e = a[0] + 1
        while e < len(tags) and tags[e].startswith("I-"):
            e += 1
        a[1] = e
    text = " ".join(words)
    text = text[0].upper() + text[1:] + "."
    words = words + ["."]
    tags = tags + ["O"]
    assert split_words(text) == words, (split_words(text), words)
    prog = parse_program(" ".join(steps))
    args.sort(key=lambda a: a[4])
    return {"family": family, "template": f"robot/{family}", "task": family, "question": text, "words": words,
            "tags": tags, "program": str(prog), "program_tokens": prog.tokens(), "program_abstract": prog.abstract_tokens(),
            "args": args, "split": "train", "split_kind": None}


def describe_unique(scene: SceneGraph, oid: int, rng: random.Random) -> Expr | None:
    """Object ``oid`` named by the fewest attributes that make it unique (category always named)."""
    o = scene.objects[scene.index_of[oid]]
    for k in (1, 2, 3):
        subsets = [c for c in combinations(ATTR_ORDER, k) if "category" in c]
        rng.shuffle(subsets)
        for attrs in subsets:
            attrs = tuple(a for a in ATTR_ORDER if a in attrs)
            steps = ["scene"] + [f"filter_{a}[{o.attribute(a)}]" for a in attrs] + ["unique"]
            r = execute(" ".join(steps), scene, trace=False)
            if r.ok and r.answer == oid:
                toks = [t for i, a in enumerate(attrs) for t in Expr.concept(a, o.attribute(a), i + 1, rng)]
                return Expr(steps, toks)
    return None


def describe_relational(scene: SceneGraph, oid: int, rng: random.Random) -> Expr | None:
    """``oid`` named by its category (and colour) and a relation to a uniquely named anchor."""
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
                n = len(anchor.steps)
                steps = anchor.steps + [f"relate[{rel}]"] + [f"filter_{a}[{o.attribute(a)}]" for a in attrs] + ["unique"]
                r = execute(" ".join(steps), scene, trace=False)
                if r.ok and r.answer == oid:
                    toks = [t for i, a in enumerate(attrs) for t in Expr.concept(a, o.attribute(a), n + 1 + i, rng)]
                    toks += Expr.concept("relation", rel, n, rng) + Expr.words("the") + anchor.toks
                    return Expr(steps, toks)
    return None


def describe_location(scene: SceneGraph, oid: int, rng: random.Random) -> Expr | None:
    """``oid`` named by a location over the whole scene ("the leftmost object", "the biggest thing"), if one
    names it: ``scene locate[L]``."""
    from nsman.domain.spatial import LOCATIONS

    locs = list(LOCATIONS)
    rng.shuffle(locs)
    for loc in locs:
        steps = ["scene", f"locate[{loc}]"]
        r = execute(" ".join(steps), scene, trace=False)
        if r.ok and r.answer == oid:
            head = ("object", "thing", "item")[rng.randrange(3)]
            return Expr(steps, Expr.concept("location", loc, 1, rng) + Expr.words(head))
    return None


def _ref(scene, oid, query, rng, variety: bool = False):
    if variety and query == "simple" and rng.random() < 0.3:
        by_location = describe_location(scene, oid, rng)
        if by_location is not None:
            return by_location
    return describe_unique(scene, oid, rng) if query == "simple" else describe_relational(scene, oid, rng)


PP_VERBS = ("put the", "place the", "move the", "set the", "pick up the {a} and put it")
# the training pairs' further frames (``variety``; the trials' instructions keep PP_VERBS)
PP_VARIETY = ("bring the", "drop the", "take the {a} and put it", "grab the {a} and place it", "pick up the {a} and set it")
# sort needs no container word (the container is fixed); the trained tagger tags "box" / "container" as a
# category (a juice box), which no sort program binds, so the phrasings avoid them
SORT_SIMPLE = (("put away all the", "objects"), ("tidy up the", "objects"), ("put away every", "object"),
               ("clear away all", "things"), ("pack up the", "things"))
SORT_COMPLEX = (("put away everything of the same {attr} as the", ""),
                ("tidy up all objects with the same {attr} as the", ""),
                ("clear away every object that has the same {attr} as the", ""))


def pick_and_place_instruction(scene: SceneGraph, rng: random.Random, query: str, feasible=None,
                               variety: bool = False) -> Instruction | None:
    """``feasible(a_id, b_id, rel) -> bool``: the trial's check that a free spot exists (on GT boxes).
    ``variety`` (training pairs only; the trials' instructions stay as they were): either object may also be
    named by a location ("move the smallest thing behind the biggest object")."""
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
                ra, rb = _ref(scene, a.id, query, rng, variety), _ref(scene, b.id, "simple", rng, variety)
                if ra is None or rb is None:
                    continue
                steps = ra.steps + rb.steps + [f"pick_and_place[{rel}]"]
                want = {"action": "pick_and_place", "targets": [a.id, b.id], "relation": rel}
                if _run(" ".join(steps), scene) != want:
                    continue
                verbs = PP_VERBS + PP_VARIETY if variety else PP_VERBS
                verb = verbs[rng.randrange(len(verbs))]
                if "{a}" in verb:
                    pre, post = verb.split("{a}")
                    toks = Expr.words(pre) + ra.toks + Expr.words(post)
                else:
                    toks = Expr.words(verb) + ra.toks
                toks += Expr.concept("relation", rel, len(steps) - 1, rng) + Expr.words("the") + rb.shifted(len(ra.steps))
                rec = record_of(steps, toks, "pick_and_place")
                return Instruction(rec["question"], rec["program"], want, query, "pick_and_place", rec)
    return None


# training-pair phrasings of a sort (``variety``): plural heads, where the things go, relations, unions
SORT_PLURAL = ("put away the", "gather up the", "collect all the", "clear away the", "tidy up the", "pack away the")
SORT_INTO = ("into the container", "in the container", "into the box", "in the bin", "into the basket")
SORT_RELATIONAL = ("put away everything", "clear away all the things", "tidy up the objects", "collect every object")


def sort_instruction(scene: SceneGraph, rng: random.Random, query: str, max_set: int = 3,
                     variety: bool = False) -> Instruction | None:
    """Sets of 2..max_set objects first, else a single one. ``variety`` (training pairs only; the trials'
    instructions stay as they were): plural category heads ("gather up the mugs"), where the things go
    ("... into the box"), and, for complex queries, also every object in a relation to an anchor ("put away
    everything left of the mug") or the union of two categories ("put away the pens and the markers")."""
    if variety and query == "complex" and rng.random() < 0.5:
        ins = _sort_relational(scene, rng, max_set) if rng.random() < 0.6 else _sort_union(scene, rng, max_set)
        if ins is not None:
            return _sort_into(ins, rng)
    for min_set in (2, 1):
        ins = _sort_instruction(scene, rng, query, min_set, max_set, variety)
        if ins is not None:
            return _sort_into(ins, rng) if variety else ins
    return None


def _sort_into(ins: Instruction, rng: random.Random) -> Instruction:
    """The instruction with, sometimes, where the things go ("... into the container"; all O words)."""
    if rng.random() >= 0.3:
        return ins
    rec = dict(ins.record)
    extra = SORT_INTO[rng.randrange(len(SORT_INTO))].split()
    words, tags = rec["words"][:-1] + extra + ["."], rec["tags"][:-1] + ["O"] * len(extra) + ["O"]
    text = " ".join(words[:-1])
    rec.update(words=words, tags=tags, question=text[0].upper() + text[1:] + ".")
    return Instruction(rec["question"], ins.program, ins.action, ins.query, ins.family, rec)


def _sort_members_ok(members, min_set: int, max_set: int) -> bool:
    """A sort's target set: ``min_set`` to ``max_set`` objects, every one graspable."""
    return min_set <= len(members) <= max_set and all(graspable(o) for o in members)


def _sort_relational(scene: SceneGraph, rng: random.Random, max_set: int) -> Instruction | None:
    """Every object in a relation to a uniquely named anchor: ``<anchor> relate[R] sort``."""
    anchors = list(scene.objects)
    rng.shuffle(anchors)
    rels = list(PLACE_RELATIONS)
    for anchor in anchors:
        rb = describe_unique(scene, anchor.id, rng)
        if rb is None:
            continue
        rng.shuffle(rels)
        for rel in rels:
            steps = rb.steps + [f"relate[{rel}]", "sort"]
            r = execute(" ".join(steps), scene, trace=False)
            if not r.ok:
                continue
            want = r.answer_json()
            targets = set(want.get("targets") or ())
            if not _sort_members_ok([o for o in scene.objects if o.id in targets], 1, max_set):
                continue
            pre = SORT_RELATIONAL[rng.randrange(len(SORT_RELATIONAL))]
            toks = (Expr.words(pre) + Expr.concept("relation", rel, len(rb.steps), rng) + Expr.words("the")
                    + rb.toks)
            rec = record_of(steps, toks, "sort")
            return Instruction(rec["question"], rec["program"], want, query_kind(rec["program"]), "sort", rec)
    return None


def _sort_union(scene: SceneGraph, rng: random.Random, max_set: int) -> Instruction | None:
    """The objects of two categories: ``scene filter_category[A] scene filter_category[B] or sort``."""
    cats = sorted({o.category for o in scene.objects})
    rng.shuffle(cats)
    for i, a in enumerate(cats):
        for b in cats[i + 1:]:
            if not _sort_members_ok([o for o in scene.objects if o.category in (a, b)], 2, max_set):
                continue
            steps = ["scene", f"filter_category[{a}]", "scene", f"filter_category[{b}]", "or", "sort"]
            want = _run(" ".join(steps), scene)
            if want is None:
                continue
            ta, tb = Expr.concept("category", a, 1, rng, plural=True), Expr.concept("category", b, 3, rng, plural=True)
            pre = SORT_PLURAL[rng.randrange(len(SORT_PLURAL))]
            toks = Expr.words(pre) + ta + Expr.words("and the") + tb
            rec = record_of(steps, toks, "sort")
            return Instruction(rec["question"], rec["program"], want, query_kind(rec["program"]), "sort", rec)
    return None


def _sort_instruction(scene: SceneGraph, rng: random.Random, query: str, min_set: int, max_set: int,
                      variety: bool = False) -> Instruction | None:
    order = list(scene.objects)
    rng.shuffle(order)
    for attr in rng.sample(["color", "material", "category"], 3):
        for ref in order:
            members = [o for o in scene.objects if o.attribute(attr) == ref.attribute(attr)]
            if query == "complex":
                members = [o for o in members if o.id != ref.id]
            if not _sort_members_ok(members, min_set, max_set):
                continue
            if query == "simple":
                steps = ["scene", f"filter_{attr}[{ref.attribute(attr)}]", "sort"]
                pre, post = SORT_SIMPLE[rng.randrange(len(SORT_SIMPLE))]
                plural = variety and attr == "category" and rng.random() < 0.6
                if plural:  # "gather up the mugs"
                    pre, post = SORT_PLURAL[rng.randrange(len(SORT_PLURAL))], ""
                elif attr == "category":  # "put away every mug"
                    pre = " ".join(pre.split()[:2]) + " every"
                    post = ""
                toks = (Expr.words(pre) + Expr.concept(attr, ref.attribute(attr), 1, rng, plural=plural)
                        + (Expr.words(post) if post else []))
            else:
                rb = describe_unique(scene, ref.id, rng)
                if rb is None:
                    continue
                steps = rb.steps + [f"same_{attr}", "sort"]
                pre, post = SORT_COMPLEX[rng.randrange(len(SORT_COMPLEX))]
                toks = Expr.words(pre.format(attr=attr)) + rb.toks + (Expr.words(post) if post else [])
            want = {"action": "sort", "targets": sorted(o.id for o in members), "relation": None}
            if _run(" ".join(steps), scene) != want:
                continue
            rec = record_of(steps, toks, "sort")
            return Instruction(rec["question"], rec["program"], want, query, "sort", rec)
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
        return Instruction(rec["question"], rec["program"], rec["answer"], query, rec["family"], rec)
    return None


class _NoBalance:
    """The engine's answer balancer is for datasets; a trial takes any valid question."""

    def accept(self, *a) -> bool:
        return True

    def add(self, *a) -> None:
        pass


MANIPULATION_TASKS = ("pick_and_place", "sort")


def manipulation_records(scene: SceneGraph, rng: random.Random, per_scene: int, variety: bool = False) -> list[dict]:
    """Up to ``per_scene`` distinct tagged pick_and_place / sort records on one settled scene,
    alternating task and query kind (simple, complex); each has ``scene_id`` and ``query``. ``variety``:
    the training pairs' wider phrasings (:func:`pick_and_place_instruction`, :func:`sort_instruction`)."""
    out: list[dict] = []
    seen: set[str] = set()
    for j in range(per_scene * 3):
        if len(out) >= per_scene:
            break
        task, query = MANIPULATION_TASKS[j % 2], ("simple", "complex")[(j // 2) % 2]
        make = pick_and_place_instruction if task == "pick_and_place" else sort_instruction
        i = make(scene, rng, query, variety=True) if variety else make(scene, rng, query)
        if i is None or i.text in seen:
            continue
        seen.add(i.text)
        out.append({**i.record, "scene_id": scene.scene_id, "query": query})
    return out
