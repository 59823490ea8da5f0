"""The question engine: instantiates templates on a SceneGraph (CLEVR-style), answers with the DSL.

Instantiation walks the template program in chain order, keeping a stack of branch values (object
sets and objects) on the scene and choosing slot values as it goes:

- a run of ``filter_*`` / ``locate`` steps followed by ``unique`` (or containing ``locate``) must pick
  out one object: the engine picks a target in the input set and a *minimal* description of it
  (every mentioned word is needed: dropping it makes the reference ambiguous or changes the target);
  targets of different groups are distinct objects;
- a run that describes a set (for ``count``, ``exist``, ``and``/``or``) samples attribute values from an
  object of the input set (or at random, for empty answers) and rejects words that change nothing;
- ``relate`` / ``hyper_relate`` sample their relation (non-empty where a unique object follows);
- the template's constraints are checked, and, for the gen-test split, at least one concept word is
  replaced by a held-out synonym (Table 12, red).

This walk only proposes; the stored answer is what ``nsman.dsl.execute`` with the SymbolicBackend
returns for the instantiated program, and an instance whose execution fails or disagrees with the
proposal is rejected (and counted in ``EngineStats.disagreements``). Answers are balanced within
each family by rejection (see :class:`AnswerBalancer`).
"""

from __future__ import annotations

import random
from collections import Counter, defaultdict
from dataclasses import dataclass, field
from typing import Any

from nsman.domain.catalogue import synhots
from nsman.domain.spatial import HYPER_RELATIONS, LOCATIONS, RELATIONS
from nsman.domain.vocabulary import TAG_OF_KIND, Vocabulary, vocabulary
from nsman.dsl import PRIMITIVES, Type, execute
from nsman.questions.template import Template, default_templates, kind_of
from nsman.questions.text import abstract, render, sentence
from nsman.scene.graph import SceneGraph

SPLITS = ("train", "val", "gen_test")
FILTER_ATTR = {"filter_color": "color", "filter_material": "material", "filter_category": "category"}
LETTER_ATTR = {"C": "color", "M": "material", "Y": "category", "X": "instance"}
HELDOUT_KINDS = ("category", "color", "material", "open")
SET_OPS = ("relate", "hyper_relate", "same_color", "same_material", "same_category", "and", "or")


class Reject(Exception):
    """This attempt at instantiating a template failed; the reason is a short code."""


# ------------------------------------------------------------------------------------------------
# Scene view used while proposing


class SceneView:
    """Attribute columns and relation lookups of one scene, as Python sets over row indices."""

    def __init__(self, scene: SceneGraph):
        self.scene = scene
        self.n = len(scene)
        self.ids = [o.id for o in scene.objects]
        self.attr = {a: [getattr(o, a) for o in scene.objects] for a in ("color", "material", "category", "instance")}
        self.all = frozenset(range(self.n))
        R = scene.relations
        # rel[r][m] = {n : n is r of m}
        self.rel = {r: [frozenset(int(i) for i in R[ri, :, m].nonzero()[0]) for m in range(self.n)]
                    for ri, r in enumerate(RELATIONS)}
        self.rel_pairs = {r: {(n, m) for m in range(self.n) for n in self.rel[r][m]} for r in RELATIONS}
        self._hyper: dict[tuple[str, int, int], frozenset[int]] = {}

    def hyper(self, h: str, m: int, k: int) -> frozenset[int]:
        key = (h, m, k)
        out = self._hyper.get(key)
        if out is None:
            H = self.scene.hyper_relations[HYPER_RELATIONS.index(h)]
            out = frozenset(int(i) for i in H[:, m, k].nonzero()[0])
            self._hyper[key] = out
        return out

    def locate(self, s: frozenset[int], r: str) -> int | None:
        """The member of ``s`` in relation ``r`` to most other members; None on a tie or an empty set."""
        if not s:
            return None
        pairs = self.rel_pairs[r]
        best, best_n, tie = -1, None, False
        for n in s:
            c = sum(1 for m in s if (n, m) in pairs)
            if c > best:
                best, best_n, tie = c, n, False
            elif c == best:
                tie = True
        return None if tie else best_n

    def filt(self, s, attrs: dict[str, str]) -> frozenset[int]:
        cols = [(self.attr[a], v) for a, v in attrs.items()]
        return frozenset(o for o in s if all(c[o] == v for c, v in cols))


# ------------------------------------------------------------------------------------------------
# Answer balancing


class AnswerBalancer:
    """Rejects over-represented answers within a family (CLEVR-style).

    yes/no: an answer is rejected while it leads the other by more than ``bool_slack``.
    Other answers (counts, concepts), per (family, task): rejected while their count exceeds
    ``ratio`` x the mean count of the answers seen so far, plus ``slack``.
    ObjSet-free REF/grasp answers (object ids, actions) are not balanced.
    """

    def __init__(self, bool_slack: int = 2, ratio: float = 1.5, slack: int = 3):
        self.bool_slack, self.ratio, self.slack = bool_slack, ratio, slack
        self.counts: dict[tuple[str, str], Counter] = defaultdict(Counter)

    def _key(self, family: str, task: str, answer: Any) -> tuple[tuple[str, str], Any] | None:
        if answer in ("yes", "no"):
            return (family, "bool"), answer
        if task in ("count", "query"):
            return (family, task), answer
        return None

    def accept(self, family: str, task: str, answer: Any) -> bool:
        k = self._key(family, task, answer)
        if k is None:
            return True
        group, a = k
        c = self.counts[group]
        if group[1] == "bool":
            other = "no" if a == "yes" else "yes"
            return c[a] - c[other] < self.bool_slack
        if not c:
            return True
        mean = sum(c.values()) / len(c)
        return c[a] <= self.ratio * mean + self.slack

    def add(self, family: str, task: str, answer: Any) -> None:
        k = self._key(family, task, answer)
        if k is not None:
            self.counts[k[0]][k[1]] += 1


# ------------------------------------------------------------------------------------------------
# Proposal walk


@dataclass
class _Walk:
    view: SceneView
    rng: random.Random
    open_ok: frozenset[str]  # instance names that may be named by an X slot in this split
    values: dict[str, str | None] = field(default_factory=dict)
    used: set[int] = field(default_factory=set)  # targets of unique groups
    must: set[str] = field(default_factory=set)  # NOT_NULL slots
    any_of: list[tuple[str, ...]] = field(default_factory=list)  # ANY_NOT_NULL groups
    not_both_zero: bool = False


CATALOGUE_VALUES: dict[str, tuple[str, ...]] = {}


def _catalogue_values(attr: str) -> tuple[str, ...]:
    if not CATALOGUE_VALUES:
        cat = synhots()
        CATALOGUE_VALUES.update(color=cat.colors, material=cat.materials, category=cat.categories)
    return CATALOGUE_VALUES[attr]


def _run_slots(run) -> list[tuple[str, str]]:
    """(slot, attribute) of the attribute filters of a run (literal arguments are not supported)."""
    out = []
    for st in run:
        if st.op == "locate":
            continue
        if st.slot is None:
            raise Reject("literal_filter")
        out.append((st.slot, LETTER_ATTR[st.slot[0]]))
    return out


def _constraints_ok(w: _Walk, chosen: dict[str, Any], slots: list[str]) -> bool:
    for s in slots:
        if s in w.must and chosen.get(s) is None:
            return False
    for group in w.any_of:
        if any(g in slots for g in group) and all(chosen.get(g) is None for g in group if g in slots):
            # every member of the group lives in this run? then at least one must be filled here
            if all(g in slots for g in group):
                return False
    return True


def _choose_unique(w: _Walk, run, s: frozenset[int]) -> int:
    v = w.view
    attr_slots = _run_slots(run)
    loc_slot = next((st.slot for st in run if st.op == "locate"), None)
    slot_names = [sl for sl, _ in attr_slots] + ([loc_slot] if loc_slot else [])
    cands = [t for t in s if t not in w.used]
    w.rng.shuffle(cands)
    x_slot = next((sl for sl, a in attr_slots if a == "instance"), None)
    if x_slot is not None:
        for t in cands:
            inst = v.attr["instance"][t]
            if inst in w.open_ok and v.filt(s, {"instance": inst}) == {t}:
                chosen = {sl: None for sl in slot_names}
                chosen[x_slot] = inst
                if loc_slot is None or loc_slot not in w.must:
                    w.values.update(chosen)
                    w.used.add(t)
                    return t
        raise Reject("no_open_target")
    k = len(attr_slots)
    for t in cands:
        plain, located = [], []
        subsets = {}
        for mask in range(1 << k):
            attrs = {attr_slots[i][1]: v.attr[attr_slots[i][1]][t] for i in range(k) if mask >> i & 1}
            subsets[mask] = v.filt(s, attrs)
        for mask in range(1 << k):
            f = subsets[mask]
            bits = [i for i in range(k) if mask >> i & 1]
            if len(f) == 1:  # f == {t}
                if all(len(subsets[mask & ~(1 << i)]) > 1 for i in bits):
                    plain.append((mask, None))
            elif loc_slot is not None:
                for r in LOCATIONS:
                    if v.locate(f, r) == t and all(v.locate(subsets[mask & ~(1 << i)], r) != t for i in bits):
                        located.append((mask, r))
        options = []
        for mask, r in plain + located:
            chosen = {attr_slots[i][0]: (v.attr[attr_slots[i][1]][t] if mask >> i & 1 else None) for i in range(k)}
            if loc_slot is not None:
                chosen[loc_slot] = r
            if _constraints_ok(w, chosen, slot_names):
                options.append(chosen)
        if not options:
            continue
        with_loc = [o for o in options if loc_slot is not None and o[loc_slot] is not None]
        without = [o for o in options if loc_slot is None or o[loc_slot] is None]
        pool = with_loc if (with_loc and (not without or w.rng.random() < 0.3)) else without
        w.values.update(pool[w.rng.randrange(len(pool))])
        w.used.add(t)
        return t
    raise Reject("no_unique_description")


def _choose_set(w: _Walk, run, s: frozenset[int], from_scene: bool) -> frozenset[int]:
    v = w.view
    attr_slots = _run_slots(run)
    names = [sl for sl, _ in attr_slots]
    if not attr_slots:
        return s
    members = list(s)
    for _ in range(12):
        r = w.rng.random()
        if members and r < 0.75:
            seed = members[w.rng.randrange(len(members))]
        elif r < 0.9:
            seed = w.rng.randrange(v.n)
        else:
            seed = None
        chosen: dict[str, str | None] = {}
        for sl, a in attr_slots:
            if w.rng.random() >= 0.55 and sl not in w.must:
                chosen[sl] = None
                continue
            if a == "instance":
                inst = v.attr["instance"][seed] if seed is not None else None
                if inst not in w.open_ok:
                    pool = sorted(w.open_ok)
                    inst = pool[w.rng.randrange(len(pool))]
                chosen[sl] = inst
            elif seed is not None:
                chosen[sl] = v.attr[a][seed]
            else:
                vals = _catalogue_values(a)
                chosen[sl] = vals[w.rng.randrange(len(vals))]
        filled = [(sl, a) for sl, a in attr_slots if chosen[sl] is not None]
        if from_scene and not filled:
            continue
        if not _constraints_ok(w, chosen, names):
            continue
        attrs = {a: chosen[sl] for sl, a in filled}
        f = v.filt(s, attrs)
        if any(v.filt(s, {b: val for b, val in attrs.items() if b != a}) == f for _, a in filled):
            continue  # a word that changes nothing
        w.values.update(chosen)
        return f
    raise Reject("degenerate_set")


def _feeds_unique(steps) -> list[bool]:
    """Per step: does its (set) output flow, through filters, into a unique/locate?"""
    out = [False] * len(steps)
    for i in range(len(steps)):
        j = i + 1
        while j < len(steps) and steps[j].op in FILTER_ATTR:
            j += 1
        out[i] = j < len(steps) and steps[j].op in ("unique", "locate")
    return out


def _choose_spatial(rng: random.Random, names, result, feeds_unique: bool, reject: str):
    """A random spatial concept and its object set; a non-empty one when the set feeds ``unique`` (always)
    or, otherwise, 80% of the time."""
    order = list(names)
    rng.shuffle(order)
    need = feeds_unique or rng.random() < 0.8
    for name in order:
        out = result(name)
        if out or not need:
            return name, out
    raise Reject(reject)


def propose(template: Template, view: SceneView, rng: random.Random, open_ok: frozenset[str]):
    """Walk the template on the scene choosing slot values; returns (values, proposed answer)."""
    w = _Walk(view, rng, open_ok)
    for c in template.constraints:
        if c["type"] == "NOT_NULL":
            w.must.update(s[1:-1] for s in c["slots"])
        elif c["type"] == "ANY_NOT_NULL":
            w.any_of.append(tuple(s[1:-1] for s in c["slots"]))
        elif c["type"] == "NOT_BOTH_ZERO":
            w.not_both_zero = True
    steps = template.steps
    feeds = _feeds_unique(steps)
    stack: list[Any] = []
    i = 0
    prev_op = None
    while i < len(steps):
        st = steps[i]
        op = st.op
        if op == "scene":
            stack.append(view.all)
        elif op in FILTER_ATTR or op == "locate":
            j = i
            while j < len(steps) and (steps[j].op in FILTER_ATTR or steps[j].op == "locate"):
                j += 1
            run = steps[i:j]
            s = stack.pop()
            if not isinstance(s, frozenset):
                raise Reject("type")
            follows_unique = j < len(steps) and steps[j].op == "unique"
            if follows_unique or any(x.op == "locate" for x in run):
                t = _choose_unique(w, run, s)
                stack.append(t)
                i = j + (1 if follows_unique else 0)
            else:
                stack.append(_choose_set(w, run, s, prev_op == "scene"))
                i = j
            prev_op = op
            continue
        elif op == "unique":
            s = stack.pop()
            if len(s) != 1:
                raise Reject("unique_size")
            (t,) = s
            if t in w.used:
                raise Reject("target_reused")
            w.used.add(t)
            stack.append(t)
        elif op == "relate":
            m = stack.pop()
            w.values[st.slot], out = _choose_spatial(rng, RELATIONS, lambda r, m=m: view.rel[r][m], feeds[i], "empty_relate")
            stack.append(out)
        elif op == "hyper_relate":
            k = stack.pop()
            m = stack.pop()
            w.values[st.slot], out = _choose_spatial(rng, HYPER_RELATIONS, lambda h, m=m, k=k: view.hyper(h, m, k), feeds[i],
                                                     "empty_hyper")
            stack.append(out)
        elif op.startswith("same_"):
            a = op[5:]
            o = stack.pop()
            col = view.attr[a]
            stack.append(frozenset(p for p in range(view.n) if p != o and col[p] == col[o]))
        elif op in ("and", "or"):
            b = stack.pop()
            a = stack.pop()
            stack.append(a & b if op == "and" else a | b)
        elif op == "count":
            stack.append(len(stack.pop()))
        elif op == "exist":
            stack.append(bool(stack.pop()))
        elif op.startswith("query_"):
            stack.append(view.attr[op[6:]][stack.pop()])
        elif op.startswith("equal_") or op in ("greater", "less"):
            b = stack.pop()
            a = stack.pop()
            if op in ("equal_integer", "greater", "less") and w.not_both_zero and a == 0 and b == 0:
                raise Reject("both_zero")
            stack.append(a == b if op.startswith("equal_") else (a > b if op == "greater" else a < b))
        elif op == "grasp":
            stack.append(("grasp", stack.pop()))
        else:
            raise Reject(f"unsupported_{op}")
        prev_op = op
        i += 1
    if len(stack) != 1:
        raise Reject("stack")
    for s in w.must:
        if w.values.get(s) is None:
            raise Reject("not_null")
    if PRIMITIVES[steps[-1].op].output is Type.OBJ:
        return w.values, view.ids[stack[0]]
    return w.values, _answer_json(stack[0], view)


def _answer_json(value: Any, view: SceneView) -> Any:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, tuple) and value and value[0] == "grasp":
        return {"action": "grasp", "targets": [view.ids[value[1]]], "relation": None}
    if isinstance(value, int):
        return value
    return value


# ------------------------------------------------------------------------------------------------
# Instances


@dataclass
class EngineStats:
    attempts: int = 0
    accepted: int = 0
    rejected: Counter = field(default_factory=Counter)
    disagreements: int = 0  # proposal and DSL execution disagreed (a DSL or engine bug)
    disagreement_examples: list = field(default_factory=list)


class QuestionEngine:
    """Instantiates templates on scenes. One engine can serve many scenes; it holds the balancer."""

    def __init__(
        self,
        templates: dict[str, list[Template]] | None = None,
        vocab: Vocabulary | None = None,
        balancer: AnswerBalancer | None = None,
        max_attempts: int = 40,
    ):
        self.templates = templates or default_templates()
        self.vocab = vocab or vocabulary()
        self.balancer = balancer if balancer is not None else AnswerBalancer()
        self.max_attempts = max_attempts
        self.stats = EngineStats()
        self.usage: Counter = Counter()
        cat = synhots()
        self._open_train = frozenset(i.name for i in cat if i.open_names)
        self._open_all = frozenset(i.name for i in cat if i.has_open_concept)

    # ---------------------------------------------------------------- words
    def _concept(self, kind: str, value: str):
        return self.vocab.concept(kind, value)

    def _pick_words(self, template: Template, values: dict[str, str | None], rng: random.Random, split: str):
        """Word per filled slot; gen_test replaces at least one by a held-out synonym."""
        words: dict[str, str | None] = {}
        held: set[str] = set()
        if split == "gen_test":
            cands = [s for s in template.slots if values.get(s) is not None and kind_of(s) in HELDOUT_KINDS
                     and self._concept(kind_of(s), values[s]).heldout]
            if not cands:
                raise Reject("no_heldout_slot")
            held = {s for s in cands if rng.random() < 0.5}
            if not held:
                held = {cands[rng.randrange(len(cands))]}
        for s in template.slots:
            v = values.get(s)
            if v is None:
                words[s] = None
                continue
            c = self._concept(kind_of(s), v)
            pool = c.heldout if s in held else c.words
            if not pool:
                raise Reject("no_word")
            words[s] = pool[rng.randrange(len(pool))]
        kinds = sorted({kind_of(s) for s in held})
        return words, kinds

    # ---------------------------------------------------------------- one instance
    def instantiate(self, template: Template, scene: SceneGraph, rng: random.Random, split: str = "train",
                    view: SceneView | None = None) -> dict | None:
        """One question from ``template`` on ``scene``, or None after ``max_attempts`` rejections."""
        view = view or SceneView(scene)
        open_ok = self._open_all if split == "gen_test" else self._open_train
        n_x = sum(1 for s in template.slots if s[0] == "X")
        if n_x and sum(1 for i in view.attr["instance"] if i in open_ok) < n_x:
            self.stats.rejected["no_open_instance"] += 1
            return None
        for _ in range(self.max_attempts):
            self.stats.attempts += 1
            try:
                rec = self._attempt(template, scene, view, rng, split, open_ok)
            except Reject as e:
                self.stats.rejected[str(e)] += 1
                continue
            return rec
        return None

    def _attempt(self, template, scene, view, rng, split, open_ok) -> dict:
        values, proposed = propose(template, view, rng, open_ok)
        # the program: drop empty-slot steps, and unique after a kept locate
        steps, step_of_slot = [], {}
        drop_unique = False
        for st in template.steps:
            if st.slot is not None:
                v = values.get(st.slot)
                if v is None:
                    continue
                step_of_slot[st.slot] = len(steps)
                steps.append(f"{st.op}[{v}]")
                drop_unique = st.op == "locate"
                continue
            if st.op == "unique" and drop_unique:
                drop_unique = False
                continue
            drop_unique = False
            steps.append(st.op if st.literal is None else f"{st.op}[{st.literal}]")
        program = " ".join(steps)
        result = execute(program, scene, trace=False)
        if not result.ok:
            self._disagree(template, program, proposed, str(result.failure))
            raise Reject("execution_failed")
        answer = result.answer_json()
        if answer != proposed:
            self._disagree(template, program, proposed, answer)
            raise Reject("disagreement")
        if not self.balancer.accept(template.family, template.task, answer):
            raise Reject("balance")
        words_of, held_kinds = self._pick_words(template, values, rng, split)
        parts = template.phrasings[rng.randrange(len(template.phrasings))]

        def tag_of(slot: str) -> str:
            return TAG_OF_KIND[kind_of(slot)]

        words, tags, spans = render(parts, rng, words_of, tag_of)
        lower = [w.lower() for w in words]
        args = [[s, e, kind_of(slot), values[slot], step_of_slot[slot]] for s, e, slot in spans]
        args.sort(key=lambda a: a[4])
        prog = result.program
        return {
            "family": template.family,
            "template": template.key,
            "task": template.task,
            "question": sentence(words),
            "words": lower,
            "tags": tags,
            "abstract": abstract(lower, spans, tag_of),
            "program": str(prog),
            "program_tokens": prog.tokens(),
            "program_abstract": prog.abstract_tokens(),
            "answer": answer,
            "args": args,
            "split": split,
            "split_kind": held_kinds or None,
        }

    def _disagree(self, template, program, proposed, got) -> None:
        self.stats.disagreements += 1
        if len(self.stats.disagreement_examples) < 20:
            self.stats.disagreement_examples.append((template.key, program, proposed, got))

    # ---------------------------------------------------------------- a scene
    def generate_scene(self, scene: SceneGraph, rng: random.Random, per_scene: int = 66,
                       split: str = "train") -> list[dict]:
        """``per_scene`` questions spread evenly over the families, templates least-used first."""
        if split not in SPLITS:
            raise ValueError(f"split: {split!r} is not one of {', '.join(SPLITS)}")
        view = SceneView(scene)
        families = sorted(self.templates)
        base, extra = divmod(per_scene, len(families))
        order = families[:]
        rng.shuffle(order)
        want = {f: base + (1 if k < extra else 0) for k, f in enumerate(order)}
        out: list[dict] = []
        seen: set[str] = set()
        for family in families:
            need = want[family]
            temps = self.templates[family]
            tries = 0
            got = 0
            while got < need and tries < 4 * need + 8:
                tries += 1
                least = min(self.usage[t.key] for t in temps)
                pool = [t for t in temps if self.usage[t.key] <= least + 1]
                t = pool[rng.randrange(len(pool))]
                rec = self.instantiate(t, scene, rng, split, view)
                if rec is None:
                    self.usage[t.key] += 1  # do not retry a failing template forever
                    continue
                if rec["program"] in seen:
                    continue
                seen.add(rec["program"])
                self.balancer.add(family, t.task, rec["answer"])
                self.usage[t.key] += 1
                self.stats.accepted += 1
                rec["scene_id"] = scene.scene_id
                rec["id"] = f"{scene.scene_id}-{len(out):03d}"
                out.append(rec)
                got += 1
        return out
