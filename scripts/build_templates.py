"""Writes ``nsman/questions/templates/<family>.json``: the 295 sub-templates of Table 13 in 11 families.

The JSON files are the data the engine loads; this script is how they were authored (a test checks
that the committed files equal its output, so edit here and rerun ``python scripts/build_templates.py``).

Template text syntax (see :mod:`nsman.questions.template`): ``<C1>`` colour, ``<M1>`` material,
``<Y1>`` / ``<Y1s>`` category (singular / plural), ``<X1>`` open instance-level name, ``<L1>``
location, ``<R1>`` relation, ``<H1>`` hyper-relation; ``[that is]`` optional words;
``{thing|object}`` alternatives. The digit groups slots that describe one object.
Program text: DSL chain order; a step whose slot is left empty is dropped, and ``unique`` is
dropped after a kept ``locate`` (whose output is already an object).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from nsman.questions.template import TEMPLATE_DIR  # noqa: E402

FAMILIES: dict[str, int] = {
    "compare_integer": 33, "comparison": 60, "zero_hop": 8, "one_hop": 15, "two_hop": 15,
    "hyper_one_hop": 34, "hyper_two_hop": 10, "single_and": 24, "single_or": 24,
    "same_relate": 54, "return": 18,
}

QUERY_ATTR = {"query_color": "C", "query_material": "M", "query_category": "Y"}
ATTR_SLOT = {"color": "C", "material": "M", "category": "Y"}
FILTER_OF = {"C": "filter_color", "M": "filter_material", "Y": "filter_category"}


# ----------------------------------------------------------------------------------------------
# Object descriptions. Each returns (program fragment, noun phrase without article).


def _filters(i: int, excl=()) -> list[str]:
    return [f"{FILTER_OF[s]}[<{s}{i}>]" for s in ("C", "M", "Y") if s not in excl]


def u_desc(i: int, excl=(), loc: bool = True) -> tuple[str, str]:
    """A unique object by attributes (+ location): 'leftmost red glass cup'."""
    words = [f"<{s}{i}>" for s in ("L", "C", "M") if s not in excl and (s != "L" or loc)]
    words.append("{thing|object}" if "Y" in excl else f"<Y{i}>")
    prog = _filters(i, excl) + ([f"locate[<L{i}>]"] if loc else []) + ["unique"]
    return " ".join(prog), " ".join(words)


def x_desc(i: int) -> tuple[str, str]:
    """A unique object by its instance-level name: 'coca-cola'."""
    return f"filter_category[<X{i}>] unique", f"<X{i}>"


def s_desc(i: int, excl=()) -> tuple[str, str, str]:
    """An object set: (program, plural np, singular np)."""
    adj = [f"<{s}{i}>" for s in ("C", "M") if s not in excl]
    pl = " ".join(adj + ["{things|objects}" if "Y" in excl else f"<Y{i}s>"])
    sg = " ".join(adj + ["{thing|object}" if "Y" in excl else f"<Y{i}>"])
    return " ".join(_filters(i, excl)), pl, sg


def anchor(kind: str, i: int, loc: bool = True) -> tuple[str, str]:
    """A unique anchor object from the scene: 'Z' by attributes, 'X' by open name."""
    p, np_ = u_desc(i, loc=loc) if kind == "Z" else x_desc(i)
    return f"scene {p}", np_


# ----------------------------------------------------------------------------------------------
# Sentence phrasings per task.

REF = ["Where is the {u}?", "Find the {u}.", "Show me the {u}.", "Which object is the {u}?"]
GRASP = ["Grab the {u}.", "Pick up the {u}.", "Hand me the {u}.", "Grasp the {u}.", "Give me the {u}."]
RETURN_REF = ["Where is the {u}?", "Point at the {u}.", "Can you find the {u}?", "Where can I find the {u}?"]
RETURN_GRASP = ["Grab the {u}.", "Pick up the {u}.", "Hand me the {u}.", "Bring me the {u}.",
                "Could you grasp the {u}?", "Fetch the {u}."]
QUERY = {
    "query_color": ["What color is the {u}?", "The {u} has what color?", "What is the color of the {u}?",
                    "Which color does the {u} have?"],
    "query_material": ["What material is the {u}?", "What is the {u} made of?",
                       "The {u} is made of what material?", "What is the material of the {u}?"],
    "query_category": ["What is the {u}?", "What kind of object is the {u}?", "What type of thing is the {u}?",
                       "The {u} is what kind of object?"],
}
IT_QUERY = {"query_color": "what color is it?", "query_material": "what material is it?",
            "query_category": "what is it?"}
IT_QUERY_ALT = {"query_color": "what is its color?", "query_material": "what is it made of?",
                "query_category": "what kind of object is it?"}
TASK_OF = {"count": "count", "exist": "exist", "query_color": "query", "query_material": "query",
           "query_category": "query", "ref": "ref", "grasp": "grasp"}
VQA7 = ("count", "exist", "query_color", "query_material", "query_category", "ref", "grasp")


def unique_texts(task: str, u: str, ret: bool = False) -> list[str]:
    if task == "ref":
        src = RETURN_REF if ret else REF
    elif task == "grasp":
        src = RETURN_GRASP if ret else GRASP
    else:
        src = QUERY[task]
    return [t.format(u=u) for t in src]


def suffix(task: str) -> str:
    return {"ref": "", "grasp": " grasp", "count": " count", "exist": " exist"}.get(task, f" {task}")


def T(task: str, text: list[str], program: str, **extra) -> dict:
    t = {"task": TASK_OF.get(task, task), "text": text, "program": " ".join(program.split())}
    t.update(extra)
    return t


def relative(task: str, head_prefix: str, rel: str, target: int, *, be_pl: str = "are") -> dict:
    """Templates whose target (group ``target``) is chosen from ``head_prefix``'s output set.

    ``rel`` is the predicate text ('<R1> the red cup'), ``head_prefix`` the program producing the set.
    """
    if task in ("count", "exist"):
        p, pl, sg = s_desc(target)
        prog = f"{head_prefix} {p}{suffix(task)}"
        if task == "count":
            text = [f"How many {pl} {be_pl} {rel}?", f"What number of {pl} {be_pl} {rel}?",
                    f"How many {pl} [that {be_pl}] {rel} are there?"]
        else:
            text = [f"Are there any {pl} {rel}?", f"Is there a {sg} [that is] {rel}?",
                    f"Are there {pl} [that {be_pl}] {rel}?"]
        return T(task, text, prog)
    excl = (QUERY_ATTR[task],) if task in QUERY_ATTR else ()
    p, u = u_desc(target, excl)
    prog = f"{head_prefix} {p}{suffix(task)}"
    return T(task, unique_texts(task, f"{u} [that is] {rel}"), prog)


# ----------------------------------------------------------------------------------------------
# Families


def zero_hop() -> list[dict]:
    out = []
    p, pl, sg = s_desc(1)
    out.append(T("count", [f"How many {pl} are there?", f"What number of {pl} are there?",
                           f"How many {pl} are on the table?", f"Count the {pl}."], f"scene {p} count"))
    out.append(T("exist", [f"Are there any {pl}?", f"Is there a {sg}?", f"Is there a {sg} on the table?",
                           f"Do you see any {pl}?"], f"scene {p} exist"))
    for q in ("query_color", "query_material", "query_category"):
        p, u = u_desc(1, (QUERY_ATTR[q],))
        out.append(T(q, unique_texts(q, u), f"scene {p} {q}"))
    p, u = u_desc(1)
    out.append(T("ref", unique_texts("ref", u), f"scene {p}"))
    out.append(T("grasp", unique_texts("grasp", u), f"scene {p} grasp"))
    p, u = x_desc(1)
    out.append(T("grasp", unique_texts("grasp", u), f"scene {p} grasp"))
    return out


def one_hop() -> list[dict]:
    out = []
    for a in ("Z", "X"):
        ap, an = anchor(a, 1)
        for task in VQA7:
            out.append(relative(task, f"{ap} relate[<R1>]", f"<R1> the {an}", 2))
    ap, an = anchor("Z", 1, loc=False)
    out.append(T("exist", [f"There is a {an}; is there a <X2> <R1> it?",
                           f"There is a {an}; is there a <X2> [that is] <R1> it?"],
                 f"{ap} relate[<R1>] filter_category[<X2>] exist"))
    return out


def two_hop() -> list[dict]:
    out = []
    for a in ("Z", "X"):
        ap, an = anchor(a, 1)
        mp, mu = u_desc(2)
        head = f"{ap} relate[<R1>] {mp} relate[<R2>]"
        rel = f"<R2> the {mu} [that is] <R1> the {an}"
        for task in VQA7:
            out.append(relative(task, head, rel, 3))
    ap, an = anchor("Z", 1)
    mp, _, msg = s_desc(2)
    out.append(T("exist", [f"There is a {msg} [that is] <R1> the {an}; is there a <X3> <R2> it?",
                           f"There is a {msg} <R1> the {an}; is there a <X3> [that is] <R2> it?"],
                 f"{ap} relate[<R1>] {mp} unique relate[<R2>] filter_category[<X3>] exist"))
    return out


def hyper_one_hop() -> list[dict]:
    out = []
    for a, b in (("Z", "Z"), ("Z", "X"), ("X", "Z"), ("X", "X")):
        ap, an = anchor(a, 1)
        bp, bn = anchor(b, 2)
        head = f"{ap} {bp} hyper_relate[<H1>]"
        rel = f"<H1> the {an} than the {bn}"
        for task in VQA7:
            out.append(relative(task, head, rel, 3))
    for a, b in (("Z", "X"), ("Z", "Z")):
        ap, an = anchor(a, 1)
        bp, bn = anchor(b, 2)
        for q in ("query_material", "query_color", "query_category"):
            excl = (QUERY_ATTR[q], "Y") if q != "query_category" else ("Y",)
            tp, tu = u_desc(3, excl, loc=False)
            out.append(T(q, [f"There is a {tu} [that is] <H1> the {an} than the {bn}; {IT_QUERY[q]}",
                             f"There is a {tu} [that is] <H1> the {an} than the {bn}; {IT_QUERY_ALT[q]}"],
                         f"{ap} {bp} hyper_relate[<H1>] {tp} {q}"))
    return out


def hyper_two_hop() -> list[dict]:
    out = []
    for b, tasks in (("Z", VQA7), ("X", ("count", "exist", "grasp"))):
        ap, an = anchor("Z", 1)
        bp, bn = anchor(b, 2)
        mp, mu = u_desc(3)
        head = f"{ap} {bp} relate[<R1>] {mp} hyper_relate[<H1>]"
        rel = f"<H1> the {an} than the {mu} [that is] <R1> the {bn}"
        for task in tasks:
            out.append(relative(task, head, rel, 4))
    return out


def single_and() -> list[dict]:
    out = []
    combos = [(("Z", "Z"), VQA7), (("Z", "X"), VQA7), (("X", "Z"), VQA7), (("X", "X"), ("count", "exist", "grasp"))]
    for (a, b), tasks in combos:
        ap, an = anchor(a, 1)
        bp, bn = anchor(b, 2)
        head = f"{ap} relate[<R1>] {bp} relate[<R2>] and"
        rel = f"[both] <R1> the {an} and <R2> the {bn}"
        for task in tasks:
            out.append(relative(task, head, rel, 3))
    return out


def single_or() -> list[dict]:
    out = []
    p1, pl1, sg1 = s_desc(1)
    p2, pl2, sg2 = s_desc(2)
    prog = f"scene {p1} scene {p2} or"
    out.append(T("count", [f"How many {{things|objects}} are [either] {pl1} or {pl2}?",
                           f"What number of {{things|objects}} are [either] {pl1} or {pl2}?"], f"{prog} count"))
    out.append(T("exist", [f"Are there any {pl1} or {pl2}?", f"Is there [either] a {sg1} or a {sg2}?"],
                 f"{prog} exist"))
    # a set or the set related to an anchor
    for a in ("Z", "X"):
        ap, an = anchor(a, 2)
        p3, pl3, sg3 = s_desc(3)
        prog = f"scene {p1} {ap} relate[<R1>] {p3} or"
        out.append(T("count", [f"How many {{things|objects}} are [either] {pl1} or {pl3} [that are] <R1> the {an}?",
                               f"What number of {{things|objects}} are [either] {pl1} or {pl3} <R1> the {an}?"],
                     f"{prog} count"))
        out.append(T("exist", [f"Are there any {pl1} or {pl3} [that are] <R1> the {an}?",
                               f"Is there [either] a {sg1} or a {sg3} [that is] <R1> the {an}?"], f"{prog} exist"))
    # adjectives only (Table 13's example): 'either red plastic or blue things that are left of ...'
    for a in ("Z", "X"):
        ap, an = anchor(a, 2)
        prog = (f"scene filter_color[<C1>] filter_material[<M1>] {ap} relate[<R1>] "
                f"filter_color[<C3>] filter_material[<M3>] or")
        cons = [{"type": "ANY_NOT_NULL", "slots": ["<C1>", "<M1>"]},
                {"type": "ANY_NOT_NULL", "slots": ["<C3>", "<M3>"]}]
        out.append(T("count", [f"How many {{things|objects}} are [either] <C1> <M1> or <C3> <M3> [that are] <R1> the {an}?",
                               f"What number of {{things|objects}} are [either] <C1> <M1> or <C3> <M3> <R1> the {an}?"],
                     f"{prog} count", constraints=cons))
        out.append(T("exist", [f"Are there any {{things|objects}} that are [either] <C1> <M1> or <C3> <M3> "
                               f"[that are] <R1> the {an}?",
                               f"Is there {{a thing|an object}} that is [either] <C1> <M1> or <C3> <M3> <R1> the {an}?"],
                     f"{prog} exist", constraints=cons))
    # the union of two related sets, filtered
    for a, b in (("Z", "Z"), ("Z", "X")):
        ap, an = anchor(a, 1)
        bp, bn = anchor(b, 2)
        head = f"{ap} relate[<R1>] {bp} relate[<R2>] or"
        rel = f"[either] <R1> the {an} or <R2> the {bn}"
        for task in VQA7:
            out.append(relative(task, head, rel, 3))
    return out


SAME_PHRASE = {
    "color": (["that is the same color as", "that has the same color as", "with the same color as"],
              ["that are the same color as", "that have the same color as", "with the same color as"]),
    "material": (["that is made of the same material as", "that has the same material as",
                  "made of the same material as"],
                 ["that are made of the same material as", "that have the same material as",
                  "made of the same material as"]),
    "category": (["that is the same kind of object as", "of the same category as", "that is of the same type as"],
                 ["that are the same kind of object as", "of the same category as", "that are of the same type as"]),
}
SAME_PREDICATE = {  # 'How many cups ... the mug?'
    "color": ["are the same color as", "have the same color as"],
    "material": ["are made of the same material as", "have the same material as"],
    "category": ["are the same kind of object as", "are of the same type as"],
}
OTHER_QUERY = {"color": "query_material", "material": "query_color", "category": "query_color"}


def same_relate() -> list[dict]:
    out = []
    for a in ("Z", "X"):
        ap, an = anchor(a, 1)
        for attr in ("color", "material", "category"):
            s = ATTR_SLOT[attr]
            sg_ph, pl_ph = SAME_PHRASE[attr]
            head = f"{ap} same_{attr}"
            for task in VQA7:
                if task in ("count", "exist"):
                    p, pl, sg = s_desc(2, (s,))
                    if task == "count":
                        text = [f"How many {pl} {ph} the {an}?" for ph in SAME_PREDICATE[attr]]
                        text.append(f"How many other {pl} {pl_ph[2]} the {an} are there?")
                    else:
                        text = [f"Is there another {sg} {ph} the {an}?" for ph in sg_ph[:2]]
                        text.append(f"Are there any other {pl} {pl_ph[2]} the {an}?")
                    out.append(T(task, text, f"{head} {p}{suffix(task)}"))
                else:
                    excl = tuple(dict.fromkeys((s, QUERY_ATTR.get(task, s))))
                    if task in QUERY_ATTR and QUERY_ATTR[task] == s:
                        # querying the shared attribute is answered by the anchor; ask about the other one
                        continue
                    p, u = u_desc(2, excl)
                    text = [t for ph in sg_ph[:2] for t in unique_texts(task, f"{u} {ph} the {an}")[:2]]
                    out.append(T(task, text, f"{head} {p}{suffix(task)}"))
    # the 'There is a ...; what is it?' structure
    for a in ("Z", "X"):
        ap, an = anchor(a, 1)
        for attr in ("color", "material", "category"):
            s = ATTR_SLOT[attr]
            sg_ph, _ = SAME_PHRASE[attr]
            q = OTHER_QUERY[attr]
            p, _, sg = s_desc(2, tuple(dict.fromkeys((s, QUERY_ATTR[q]))))
            out.append(T(q, [f"There is {{a|another}} {sg} {sg_ph[0]} the {an}; {IT_QUERY[q]}",
                             f"There is {{a|another}} {sg} {sg_ph[1]} the {an}; {IT_QUERY_ALT[q]}"],
                         f"{ap} same_{attr} {p} unique {q}"))
            p, _, sg = s_desc(2, (s,))
            out.append(T("ref", [f"There is {{a|another}} {sg} {sg_ph[0]} the {an}; where is it?",
                                 f"There is {{a|another}} {sg} {sg_ph[1]} the {an}; show me where it is."],
                         f"{ap} same_{attr} {p} unique"))
            out.append(T("grasp", [f"There is {{a|another}} {sg} {sg_ph[0]} the {an}; pick it up.",
                                   f"There is {{a|another}} {sg} {sg_ph[1]} the {an}; hand it to me."],
                         f"{ap} same_{attr} {p} unique grasp"))
    return out


def return_family() -> list[dict]:
    out = []

    def both(prog: str, u: str, **extra) -> None:
        out.append(T("ref", unique_texts("ref", u, ret=True), prog, **extra))
        out.append(T("grasp", unique_texts("grasp", u, ret=True), f"{prog} grasp", **extra))

    p, u = u_desc(1)
    both(f"scene {p}", u)
    p, u = x_desc(1)
    both(f"scene {p}", u)
    both("scene locate[<L1>]", "<L1> {thing|object}", constraints=[{"type": "NOT_NULL", "slots": ["<L1>"]}])
    for a in ("Z", "X"):
        ap, an = anchor(a, 1)
        p, u = u_desc(2)
        both(f"{ap} relate[<R1>] {p}", f"{u} [that is] <R1> the {an}")
    ap, an = anchor("Z", 1)
    bp, bn = anchor("X", 2)
    p, u = u_desc(3)
    both(f"{ap} {bp} hyper_relate[<H1>] {p}", f"{u} [that is] <H1> the {an} than the {bn}")
    ap, an = anchor("X", 1)
    p, u = u_desc(2, ("C",))
    both(f"{ap} same_color {p}", f"{u} that has the same color as the {an}")
    ap, an = anchor("Z", 1)
    bp, bn = anchor("X", 2)
    p, u = u_desc(3)
    both(f"{ap} relate[<R1>] {bp} relate[<R2>] and {p}", f"{u} that is [both] <R1> the {an} and <R2> the {bn}")
    ap, an = anchor("X", 1)
    mp, mu = u_desc(2)
    p, u = u_desc(3)
    both(f"{ap} relate[<R1>] {mp} relate[<R2>] {p}", f"{u} [that is] <R2> the {mu} [that is] <R1> the {an}")
    return out


COMPARE_INT = {
    "less": ["Are there fewer {a} than {b}?", "Is the number of {a} less than the number of {b}?",
             "Are there less {a} than {b}?"],
    "greater": ["Are there more {a} than {b}?", "Is the number of {a} greater than the number of {b}?",
                "Are there more {a} than there are {b}?"],
    "equal_integer": ["Are there the same number of {a} and {b}?", "Is the number of {a} the same as the number of {b}?",
                      "Are there an equal number of {a} and {b}?", "Are there as many {a} as {b}?"],
}


def set_operand(kind: str, first: int, r: int, h: int) -> tuple[str, str, int]:
    """(program, plural np, groups used) of a counted set: Zs, RZs, RXs or Hs."""
    if kind == "Zs":
        p, pl, _ = s_desc(first)
        return f"scene {p}", pl, 1
    if kind in ("RZs", "RXs"):
        ap, an = anchor(kind[1], first + 1)
        p, pl, _ = s_desc(first)
        return f"{ap} relate[<R{r}>] {p}", f"{pl} [that are] <R{r}> the {an}", 2
    ap, an = anchor("Z", first + 1)
    bp, bn = anchor("X", first + 2)
    p, pl, _ = s_desc(first)
    return f"{ap} {bp} hyper_relate[<H{h}>] {p}", f"{pl} [that are] <H{h}> the {an} than the {bn}", 3


def compare_integer() -> list[dict]:
    out = []
    combos = [(a, b) for a in ("Zs", "RZs", "RXs") for b in ("Zs", "RZs", "RXs")] + [("Hs", "Zs"), ("Zs", "Hs")]
    for a, b in combos:
        for op in ("equal_integer", "greater", "less"):
            pa, ta, na = set_operand(a, 1, 1, 1)
            pb, tb, _ = set_operand(b, 1 + na, 2 if a in ("RZs", "RXs") else 1, 2 if a == "Hs" else 1)
            text = [t.format(a=ta, b=tb) for t in COMPARE_INT[op]]
            out.append(T("compare_number", text, f"{pa} count {pb} count {op}",
                         constraints=[{"type": "NOT_BOTH_ZERO"}]))
    return out


COMPARE_ATTR = {
    "color": ["Do the {a} and the {b} have the same color?", "Is the {a} the same color as the {b}?",
              "Does the {a} have the same color as the {b}?", "Are the {a} and the {b} the same color?"],
    "material": ["Do the {a} and the {b} have the same material?", "Is the {a} made of the same material as the {b}?",
                 "Does the {a} have the same material as the {b}?", "Are the {a} and the {b} made of the same material?"],
    "category": ["Are the {a} and the {b} the same kind of object?", "Is the {a} the same type of object as the {b}?",
                 "Do the {a} and the {b} belong to the same category?", "Is the {a} the same kind of thing as the {b}?"],
}
COMPARE_IT = {"color": ["does it have the same color as the {b}?", "is it the same color as the {b}?"],
              "material": ["is it made of the same material as the {b}?", "does it have the same material as the {b}?"],
              "category": ["is it the same kind of object as the {b}?", "is it of the same type as the {b}?"]}


def obj_operand(kind: str, first: int, r: int, excl: tuple[str, ...]) -> tuple[str, str, int]:
    """(program, np, groups used) of a compared object: Z, X, RZ or RX."""
    if kind == "Z":
        p, u = u_desc(first, excl)
        return f"scene {p}", u, 1
    if kind == "X":
        p, u = x_desc(first)
        return f"scene {p}", u, 1
    ap, an = anchor(kind[1], first + 1)
    p, u = u_desc(first, excl)
    return f"{ap} relate[<R{r}>] {p}", f"{u} [that is] <R{r}> the {an}", 2


def comparison() -> list[dict]:
    out = []
    kinds = ("Z", "X", "RZ", "RX")
    for attr in ("color", "material", "category"):
        s = ATTR_SLOT[attr]
        for a in kinds:
            for b in kinds:
                pa, ta, na = obj_operand(a, 1, 1, (s,))
                pb, tb, _ = obj_operand(b, 1 + na, 2 if a in ("RZ", "RX") else 1, (s,))
                text = [t.format(a=ta, b=tb) for t in COMPARE_ATTR[attr]]
                out.append(T("compare_attribute", text,
                             f"{pa} query_{attr} {pb} query_{attr} equal_{attr}"))
        for b in kinds:
            p1, _, sg1 = s_desc(1, (s,))
            pb, tb, _ = obj_operand(b, 2, 1, (s,))
            text = [f"There is a {sg1}; " + t.format(b=tb) for t in COMPARE_IT[attr]]
            out.append(T("compare_attribute", text,
                         f"scene {p1} unique query_{attr} {pb} query_{attr} equal_{attr}"))
    return out


BUILDERS = {
    "compare_integer": compare_integer, "comparison": comparison, "zero_hop": zero_hop, "one_hop": one_hop,
    "two_hop": two_hop, "hyper_one_hop": hyper_one_hop, "hyper_two_hop": hyper_two_hop,
    "single_and": single_and, "single_or": single_or, "same_relate": same_relate, "return": return_family,
}


def build() -> dict[str, dict]:
    files = {}
    for family, make in BUILDERS.items():
        templates = make()
        if len(templates) != FAMILIES[family]:
            raise AssertionError(f"{family}: built {len(templates)} templates, Table 13 has {FAMILIES[family]}")
        files[family] = {
            "family": family,
            "templates": [{"id": i, **t} for i, t in enumerate(templates)],
        }
    return files


def render(doc: dict) -> str:
    return json.dumps(doc, indent=1, ensure_ascii=False) + "\n"


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv:  # it takes none (an argument was ignored and the templates rewritten)
        print(f"error: build_templates.py takes no arguments, got {' '.join(argv)!r}", file=sys.stderr)
        return 2
    TEMPLATE_DIR.mkdir(exist_ok=True)
    for family, doc in build().items():
        (TEMPLATE_DIR / f"{family}.json").write_text(render(doc), encoding="utf-8")
    print(f"wrote {len(FAMILIES)} template files, {sum(FAMILIES.values())} templates, to {TEMPLATE_DIR}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
