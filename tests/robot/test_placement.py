"""The placement planner: a free spot where the relation holds by the appendix rules."""

from __future__ import annotations

import pytest

from nsman.domain.spatial import RELATIONS
from nsman.robot.skills import placement
from nsman.scene.relations import relation_tensor


def _scene(objs):
    from nsman.scene.graph import SceneGraph, SceneObject, Workspace

    ws = Workspace()
    return SceneGraph(objects=tuple(SceneObject(id=k, instance="?", category="?", color="?", material="?",
                                                box=ws.normalise_box((x, y, h / 2), (lx, ly, h)))
                                    for k, (x, y, lx, ly, h) in enumerate(objs, 1)), workspace=ws)


@pytest.mark.parametrize("rel", ["left", "right", "front", "behind", "closer", "further", "next"])
def test_placement_makes_relation_true(rel):
    s = _scene([(-0.2, 0.45, 0.06, 0.06, 0.12), (0.05, 0.4, 0.08, 0.05, 0.1), (0.25, 0.3, 0.07, 0.07, 0.07)])
    spot = placement(s, 1, 2, rel)
    assert spot is not None
    import numpy as np

    b = s.boxes.copy()
    b[0, 0], b[0, 1] = spot[0] / s.workspace.width, spot[1] / s.workspace.depth
    R = relation_tensor(b)
    assert R[RELATIONS.index(rel), 0, 1]
    # clear of the third object
    assert abs(spot[0] - 0.25) >= 0.065 or abs(spot[1] - 0.3) >= 0.065
    assert np.isfinite(spot).all()


def test_no_spot_for_size_relations_or_a_full_side():
    s = _scene([(-0.2, 0.45, 0.06, 0.06, 0.12), (0.05, 0.4, 0.08, 0.05, 0.1)])
    assert placement(s, 1, 2, "bigger") is None
    # the reference at the table's right edge: nothing fits right of it
    s = _scene([(-0.2, 0.45, 0.06, 0.06, 0.12), (0.40, 0.4, 0.08, 0.05, 0.1)])
    assert placement(s, 1, 2, "right") is None


def test_a_smaller_margin_finds_a_spot_the_full_one_does_not():
    from nsman.robot.skills import PLACE_TIERS

    # the reference near the front edge: "front" of it leaves a strip of 4.5 cm before the reachable limit
    s = _scene([(-0.2, 0.45, 0.06, 0.06, 0.12), (0.05, 0.26, 0.08, 0.05, 0.1)])
    strict = placement(s, 1, 2, "front", gap=PLACE_TIERS[0][0], margin=PLACE_TIERS[0][1])
    relaxed = placement(s, 1, 2, "front", gap=PLACE_TIERS[-1][0], margin=PLACE_TIERS[-1][1])
    assert strict is None and relaxed is not None
    b = s.boxes.copy()
    b[0, 0], b[0, 1] = relaxed[0] / s.workspace.width, relaxed[1] / s.workspace.depth
    assert relation_tensor(b)[RELATIONS.index("front"), 0, 1]
