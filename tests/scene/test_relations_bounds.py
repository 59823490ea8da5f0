"""Issue 17: hyper relations of a 1,000-object scene: the executor's one pair in O(N), the full tensor refused
with a message (it tried to allocate 7.5 GiB)."""

import numpy as np
import pytest

from nsman.dsl.executor import execute
from nsman.scene.graph import SceneGraph, SceneObject
from nsman.scene.relations import MAX_HYPER_OBJECTS, hyper_relation_slice, hyper_relation_tensor
from nsman.scene.sample import LayoutConfig, sample_layout


def _crowd(n: int) -> SceneGraph:
    rng = np.random.default_rng(0)
    objs = [SceneObject(id=i + 1, instance="x", category="apple" if i else "mug", color="red", material="organic",
                        box=(float(rng.uniform(-0.5, 0.5)), float(rng.uniform(0, 1)), 0.05, 0.02, 0.02, 0.05))
            for i in range(n)]
    objs[1] = SceneObject(id=2, instance="b", category="book", color="white", material="paper", box=(0.4, 0.9, 0.05, 0.1, 0.1, 0.05))
    return SceneGraph(objects=tuple(objs))


def test_hyper_relation_slice_equals_the_full_tensor():
    scene = sample_layout(5, LayoutConfig(n_objects=9, mode="crowded"))
    full = hyper_relation_tensor(scene.boxes)
    for m in range(len(scene)):
        for k in range(len(scene)):
            assert np.array_equal(hyper_relation_slice(scene.boxes, m, k), full[:, :, m, k]), (m, k)


def test_hyper_relate_on_1000_objects_runs_in_linear_memory():
    scene = _crowd(1000)
    r = execute("scene filter_category[mug] unique scene filter_category[book] unique hyper_relate[closer] count", scene)
    assert r.failure is None and 0 < r.answer < 1000


def test_full_hyper_tensor_of_1000_objects_is_refused_with_a_message():
    with pytest.raises(ValueError, match=rf"hyper relations of 1000 objects: the full tensor is bounded to {MAX_HYPER_OBJECTS}"):
        hyper_relation_tensor(_crowd(1000).boxes)
