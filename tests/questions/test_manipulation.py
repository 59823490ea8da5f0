"""The pick_and_place / sort instruction generators: tagged records whose programs give the intended action."""

from __future__ import annotations

import random

import pytest

from nsman.dsl.executor import execute
from nsman.questions import manipulation as ins
from nsman.questions.generate import sampled_scenes


@pytest.fixture
def scenes(monkeypatch):
    monkeypatch.setattr(ins, "graspable", lambda o: True)  # a sampled layout has no grasp annotation
    return list(sampled_scenes(6, "train", seed=3))


def test_generated_records_are_tagged_consistently(scenes):
    from nsman.models.lit_parser import example_of

    made = 0
    for scene in scenes:
        for query in ("simple", "complex"):
            for make in (ins.pick_and_place_instruction, ins.sort_instruction):
                i = make(scene, random.Random(0), query)
                if i is None:
                    continue
                made += 1
                rec = i.record
                assert len(rec["words"]) == len(rec["tags"])
                ex = example_of(rec)  # the parser stages' reader accepts it
                assert tuple(rec["program_abstract"]) == ex.target
                # every concept argument of the program is a tagged span of the words
                for s, e, _kind, value, step in rec["args"]:
                    assert rec["tags"][s].startswith("B-") and all(t.startswith("I-") for t in rec["tags"][s + 1:e])
                    assert value in rec["program_tokens"][step]
                assert ins.query_kind(i.program) == query
                # the program gives exactly the intended action on the ground-truth scene
                assert execute(i.program, scene, trace=False).answer_json() == i.action
    assert made >= 12


def test_manipulation_records_alternate_tasks_and_are_distinct(scenes):
    recs = [r for s in scenes for r in ins.manipulation_records(s, random.Random(1), 6)]
    assert recs
    for s in scenes:
        mine = [r for r in recs if r["scene_id"] == s.scene_id]
        assert len(mine) <= 6 and len({r["question"] for r in mine}) == len(mine)
    assert {r["task"] for r in recs} == {"pick_and_place", "sort"}
    assert {r["query"] for r in recs} == {"simple", "complex"}


def test_ungraspable_objects_are_never_targets(monkeypatch):
    monkeypatch.setattr(ins, "graspable", lambda o: False)
    scene = next(iter(sampled_scenes(1, "train", seed=3)))
    assert ins.manipulation_records(scene, random.Random(0), 10) == []


def test_variety_phrasings_are_tagged_consistently_and_leave_the_default_alone(scenes):
    """Training pairs' wider phrasings: locations, plural heads, containers, relational and union sorts;
    without ``variety`` the generators give exactly what they gave before (the robot trials' instructions)."""
    from nsman.models.lit_parser import example_of

    texts, programs, trial_texts = [], [], []
    for scene in scenes:
        for seed in range(4):
            for query in ("simple", "complex"):
                for make in (ins.pick_and_place_instruction, ins.sort_instruction):
                    a, b = make(scene, random.Random(seed), query), make(scene, random.Random(seed), query)
                    assert (a is None) == (b is None) and (a is None or a.record == b.record)  # deterministic
                    trial_texts += [] if a is None else [a.text.lower()]
                    i = make(scene, random.Random(seed), query, variety=True)
                    if i is None:
                        continue
                    rec = i.record
                    assert tuple(rec["program_abstract"]) == example_of(rec).target
                    for s, _e, _kind, value, step in rec["args"]:
                        assert rec["tags"][s].startswith("B-") and value in rec["program_tokens"][step]
                    assert execute(i.program, scene, trace=False).answer_json() == i.action
                    assert ins.query_kind(i.program) == i.query
                    texts.append(i.text.lower())
                    programs.append(i.program)
    assert any("locate[" in p and "pick_and_place" in p for p in programs)  # "move the smallest thing ..."
    assert any(" or sort" in p for p in programs) and any("relate[" in p and p.endswith("sort") for p in programs)
    assert any(t.endswith(("container.", "box.", "bin.", "basket.")) for t in texts)
    assert any(t.startswith(ins.SORT_PLURAL) for t in texts)
    # placing verbs beyond the trials' ("bring the ...", "take the X and put it ..."), in the training pairs only
    def new_frame(t: str) -> bool:
        return t.startswith(("bring ", "drop ", "take ", "grab ")) or " and set it " in t or " and place it " in t

    assert {v.split()[0] for v in ins.PP_VARIETY} == {"bring", "drop", "take", "grab", "pick"}
    assert sum(map(new_frame, texts)) >= 5 and not any(map(new_frame, trial_texts))
