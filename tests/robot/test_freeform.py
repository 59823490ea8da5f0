"""The free-form instruction file: at least 50 hand-written instructions whose gold programs execute."""

from __future__ import annotations

from nsman.dsl.executor import execute
from nsman.robot.freeform import fixed_layout, load, task_of


def test_freeform_gold_programs_execute_to_actions():
    d = load()
    assert len(d["instructions"]) >= 50
    tasks = set()
    for r in d["instructions"]:
        scene = fixed_layout(d["scenes"][r["scene"]], r["scene"])
        out = execute(r["program"], scene, trace=False)
        assert out.ok, (r["text"], str(out.failure))
        assert out.answer_json()["action"] == task_of(r["program"])
        tasks.add(task_of(r["program"]))
    assert tasks == {"grasp", "pick_and_place", "sort"}
    assert len({r["text"] for r in d["instructions"]}) == len(d["instructions"])


def test_generated_manipulation_records_are_tagged_consistently(monkeypatch):
    import random

    from nsman.models.lit_parser import example_of
    from nsman.robot import instructions as ins

    monkeypatch.setattr(ins, "graspable", lambda o: True)  # an unsettled layout has no grasp annotation
    scene = fixed_layout(load()["scenes"]["s1"], "s1")
    for query in ("simple", "complex"):
        for make in (ins.pick_and_place_instruction, ins.sort_instruction):
            i = make(scene, random.Random(0), query)
            assert i is not None
            rec = i.record
            assert len(rec["words"]) == len(rec["tags"])
            ex = example_of(rec)  # the parser stage's reader accepts it
            assert tuple(rec["program_abstract"]) == ex.target
            # every concept argument of the program is a tagged span of the words
            for s, e, _kind, value, step in rec["args"]:
                assert rec["tags"][s].startswith("B-") and all(t.startswith("I-") for t in rec["tags"][s + 1:e])
                assert value in rec["program_tokens"][step]
