"""Semantics of every primitive on the hand-placed toy scene of conftest.py, failures included."""

import numpy as np
import pytest

from nsman.dsl.executor import ActionRequest, execute
from nsman.dsl.primitives import PRIMITIVES, Type
from nsman.dsl.sampling import random_program
from nsman.scene.sample import sample_layout


def answer(scene, text):
    r = execute(text, scene)
    assert r.ok, r.failure
    return r.answer


@pytest.mark.parametrize("text, expected", [
    ("scene", frozenset({1, 2, 3, 4, 5})),
    ("scene filter_color[red]", frozenset({1, 3})),
    ("scene filter_material[ceramic]", frozenset({1, 5})),
    ("scene filter_category[soda_can]", frozenset({3, 4})),
    ("scene filter_category[coca-cola]", frozenset({3})),  # instance-level (open) name
    ("scene filter_category[can_pepsi]", frozenset({4})),
    ("scene filter_color[cyan]", frozenset({4})),  # held-out synonym grounds symbolically
    ("scene filter_category[soda drink] filter_color[red]", frozenset({3})),
    ("scene filter_color[red] unique", None),  # ambiguous: tested below
])
def test_filter(toy_scene, text, expected):
    if expected is None:
        return
    assert answer(toy_scene, text) == expected


def test_unique_and_query(toy_scene):
    assert answer(toy_scene, "scene filter_color[blue] unique") == 4
    assert answer(toy_scene, "scene filter_color[blue] unique query_material") == "aluminium"
    assert answer(toy_scene, "scene filter_category[book] unique query_color") == "white"
    assert answer(toy_scene, "scene filter_category[coca-cola] unique query_category") == "soda_can"


def test_same(toy_scene):
    assert answer(toy_scene, "scene filter_category[mug] unique same_color") == frozenset({3})
    assert answer(toy_scene, "scene filter_category[book] unique same_material") == frozenset()
    assert answer(toy_scene, "scene filter_color[red] filter_category[soda_can] unique same_category") == frozenset({4})


def test_relate(toy_scene):
    coke = "scene filter_category[coca-cola] unique"
    assert answer(toy_scene, f"{coke} relate[left]") == frozenset({1, 2})
    assert answer(toy_scene, f"{coke} relate[right]") == frozenset({5})
    assert answer(toy_scene, f"{coke} relate[behind]") == frozenset({4})
    assert answer(toy_scene, f"{coke} relate[front]") == frozenset()
    assert answer(toy_scene, f"{coke} relate[bigger]") == frozenset({2, 5})
    assert answer(toy_scene, f"{coke} relate[next]") == frozenset()
    assert answer(toy_scene, f"{coke} relate[to the left of]") == frozenset({1, 2})  # a phrasing as argument


def test_locate(toy_scene):
    assert answer(toy_scene, "scene locate[left]") == 1
    assert answer(toy_scene, "scene locate[leftmost]") == 1
    assert answer(toy_scene, "scene locate[right]") == 5
    assert answer(toy_scene, "scene locate[behind]") == 4
    assert answer(toy_scene, "scene filter_material[ceramic] locate[biggest]") == 5
    assert answer(toy_scene, "scene filter_color[red] locate[right]") == 3  # within the set only


def test_locate_tie_and_empty_are_failures(toy_scene):
    r = execute("scene locate[closest]", toy_scene)
    assert not r.ok and r.failure.kind == "tie" and set(r.failure.objects) == {1, 3}
    assert "tie for 'closest' between ids 1, 3" in str(r.failure)
    r = execute("scene locate[biggest]", toy_scene)  # 2 and 5 are both bigger than 1, 3, 4, not than each other
    assert not r.ok and set(r.failure.objects) == {2, 5}
    r = execute("scene filter_category[knife] locate[left]", toy_scene)
    assert not r.ok and r.failure.kind == "empty" and r.failure.step == 2


def test_hyper_relate(toy_scene):
    coke, bowl = "scene filter_category[coca-cola] unique", "scene filter_category[bowl] unique"
    assert answer(toy_scene, f"{coke} {bowl} hyper_relate[closer]") == frozenset({1, 2})
    assert answer(toy_scene, f"{coke} {bowl} hyper_relate[further]") == frozenset({4})


def test_set_logic_count_exist(toy_scene):
    red, white = "scene filter_color[red]", "scene filter_color[white]"
    assert answer(toy_scene, f"{red} {white} or") == frozenset({1, 2, 3, 5})
    assert answer(toy_scene, f"{red} scene filter_material[ceramic] and") == frozenset({1})
    assert answer(toy_scene, f"{red} count") == 2
    assert answer(toy_scene, "scene filter_category[knife] exist") is False
    assert answer(toy_scene, "scene filter_category[bowl] exist") is True


def test_comparisons(toy_scene):
    red, soda, white = "scene filter_color[red] count", "scene filter_category[soda_can] count", "scene filter_color[white] count"
    assert answer(toy_scene, f"{red} {soda} equal_integer") is True
    assert answer(toy_scene, f"{red} scene count greater") is False
    assert answer(toy_scene, f"{red} scene count less") is True
    assert answer(toy_scene, f"scene count {white} greater") is True
    mug, coke = "scene filter_category[mug] unique", "scene filter_category[coca-cola] unique"
    assert answer(toy_scene, f"{mug} query_color {coke} query_color equal_color") is True
    assert answer(toy_scene, f"{mug} query_material {coke} query_material equal_material") is False
    assert answer(toy_scene, f"{mug} query_category {coke} query_category equal_category") is False


def test_actions(toy_scene):
    coke, bowl = "scene filter_category[coca-cola] unique", "scene filter_category[bowl] unique"
    assert answer(toy_scene, f"{coke} grasp") == ActionRequest("grasp", (3,))
    assert answer(toy_scene, f"{coke} {bowl} pick_and_place[left of]") == ActionRequest("pick_and_place", (3, 5), "left")
    assert answer(toy_scene, "scene filter_category[soda_can] sort") == ActionRequest("sort", (3, 4))
    r = execute(f"{coke} {coke} pick_and_place[left]", toy_scene)
    assert not r.ok and "relative to itself" in r.failure.reason
    r = execute("scene filter_category[knife] sort", toy_scene)
    assert not r.ok and r.failure.kind == "empty"


def test_unique_failures_name_step_and_objects(toy_scene):
    r = execute("scene filter_category[book] filter_color[white] unique relate[behind] filter_category[soda_can] unique", toy_scene)
    assert r.ok is False
    r = execute("scene filter_color[red] filter_category[soda_can] unique relate[behind] filter_category[soda_can] count", toy_scene)
    assert r.ok and r.answer == 1
    r = execute("scene filter_category[soda_can] unique query_color", toy_scene)
    assert not r.ok and r.failure.step == 2 and r.failure.primitive == "unique" and r.failure.objects == (3, 4)
    assert str(r.failure) == "step 2 `unique`: 2 objects match 'soda_can' (ids 3, 4)"
    r = execute("scene filter_category[book] filter_color[red] unique", toy_scene)
    assert r.failure.kind == "empty" and "no object matches 'red book'" in str(r.failure)


@pytest.mark.parametrize("arg, phrase", [("left", "left of mug"), ("left of", "left of mug")])
def test_failure_descriptions_name_a_relation_phrase_once(toy_scene, arg, phrase):
    """The parser binds words ('left of', 'closer to'); the connector is not repeated after them."""
    r = execute(f"scene filter_category[mug] unique relate[{arg}] filter_color[blue] unique", toy_scene)
    assert r.failure.kind == "empty" and f"no object matches 'blue {phrase}'" in str(r.failure)


def test_unknown_concept_word_is_a_failure(toy_scene):
    r = execute("scene filter_color[zebra] count", toy_scene)
    assert not r.ok and r.failure.kind == "concept" and r.failure.step == 1
    assert "'zebra'" in r.failure.reason
    assert execute("scene filter_color[mauve] count", toy_scene).ok  # a colour name: read through the colour lexicon
    r = execute("scene unique relate[aboveish]", toy_scene)
    assert not r.ok


def test_type_mismatch_is_a_failure_before_running(toy_scene):
    r = execute("scene count unique", toy_scene)
    assert not r.ok and r.failure.kind == "type" and r.failure.step == 2 and r.trace == []


def test_trace_records_every_step(toy_scene):
    r = execute("scene filter_color[red] filter_category[mug] unique query_material", toy_scene)
    assert [str(t.step) for t in r.trace] == ["scene", "filter_color[red]", "filter_category[mug]", "unique", "query_material"]
    assert r.trace[1].inputs == (frozenset({1, 2, 3, 4, 5}),) and r.trace[1].output == frozenset({1, 3})
    assert r.trace[3].output == 1 and r.trace[3].type is Type.OBJ
    text = r.format_trace(toy_scene)
    assert "1 mug_red" in text and "answer: ceramic" in text
    assert r.answer_json() == "ceramic"
    assert execute("scene filter_color[red] exist", toy_scene).answer_json() == "yes"
    assert execute("scene filter_color[red]", toy_scene).answer_json() == [1, 3]


def test_execution_does_not_mutate_the_scene(toy_scene):
    before = toy_scene.relations.copy()
    execute("scene filter_color[red] unique same_color", toy_scene)
    execute("scene filter_category[mug] unique relate[right] count", toy_scene)
    assert (toy_scene.relations == before).all()


def test_random_programs_never_crash():
    rng = np.random.default_rng(2)
    outcomes = {"ok": 0, "failed": 0}
    for i in range(300):
        scene = sample_layout(i % 20)
        r = execute(random_program(rng, scene), scene)
        outcomes["ok" if r.ok else "failed"] += 1
        if r.ok:
            assert r.answer_type is not None
            assert len(r.trace) == len(r.program)
    assert outcomes["ok"] > 50


def test_every_primitive_is_exercised_by_these_tests():
    import inspect
    import sys
    src = inspect.getsource(sys.modules[__name__])
    missing = [p for p in PRIMITIVES if p not in src]
    assert not missing, missing
