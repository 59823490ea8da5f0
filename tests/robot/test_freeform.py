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

