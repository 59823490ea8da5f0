"""Parser-free referring (Table 8's '- / CLIP' row): the grounder names one object per REF question."""

import pytest

from nsman.eval.parser_free import gold_object, ref_accuracy, ref_records
from tests.models.test_clip_grounder import StandIn, backend_for, tiny_clip, toy  # noqa: F401 - fixture


def test_gold_object_of_ref_and_grasp_answers():
    assert gold_object(3) == 3
    assert gold_object({"action": "grasp", "targets": [5], "relation": None}) == 5
    assert gold_object(True) is None and gold_object("red") is None
    assert gold_object({"action": "sort", "targets": [1, 2], "relation": None}) is None


def test_ref_accuracy_over_the_ref_column(tiny_clip):  # noqa: F811
    scene, rgb, ids = toy()
    b = backend_for(tiny_clip, {scene.scene_id: (rgb, ids)})
    StandIn(b)  # deterministic encoders: an expression embeds as its concept word, a crop as its object's words
    sid = scene.scene_id
    records = [
        {"id": "q0", "scene_id": sid, "task": "ref", "question": "Where is the pepsi?", "answer": 4},
        {"id": "q1", "scene_id": sid, "task": "grasp", "question": "Grab the green bowl.",
         "answer": {"action": "grasp", "targets": [2], "relation": None}},
        {"id": "q2", "scene_id": sid, "task": "ref", "question": "Find the mug.", "answer": 2},  # the mug is 1
        {"id": "q3", "scene_id": sid, "task": "count", "question": "How many mugs are there?", "answer": 1},
    ]
    assert [r["id"] for r in ref_records(records)] == ["q0", "q1", "q2"]
    out = ref_accuracy(b, records, {sid: scene})
    assert out["n"] == 3 and out["correct"] == 2 and out["accuracy"] == pytest.approx(200 / 3)
    assert out["per_question"] == [("q0", 4, 4), ("q1", 2, 2), ("q2", 1, 2)]
    assert ref_accuracy(b, records[3:], {sid: scene})["accuracy"] is None  # no REF question: no accuracy
