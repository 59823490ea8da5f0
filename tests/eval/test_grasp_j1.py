"""Table 9's J@1 (:mod:`nsman.eval.grasp_j1`): the rectangle IoU and angle criterion on hand-made grasps, and
the question / annotation / detection plumbing on a tiny fixture built here."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import torch

from nsman.data.features import SceneFeatures
from nsman.eval.grasp_j1 import (
    JAW_M,
    angle_difference_deg,
    gold_object,
    grasp_correct,
    grasp_iou,
    gt_grasps,
    j1_correct,
    perceived_grasps,
    ref_records,
    score,
)
from nsman.scene.camera import Camera
from nsman.scene.graph import Grasp, SceneGraph
from tests.conftest import make_object

W = 0.06  # a 6 cm opening


def g(x=0.0, y=0.5, phi=0.0, width=W, quality=0.8):
    return np.array([x, y, phi, width, quality])


# -- the criterion ----------------------------------------------------------------------------------

def test_jaw_is_the_panda_pad():
    assert JAW_M == pytest.approx(0.02)


@pytest.mark.parametrize("a, b, deg", [(0, 0, 0), (10, 50, 40), (5, 175, 10), (0, 90, 90), (0, 180, 0), (30, 200, 10)])
def test_angle_difference_is_mod_180(a, b, deg):
    assert angle_difference_deg(math.radians(a), math.radians(b)) == pytest.approx(deg, abs=1e-9)


def test_iou_of_exact_cases():
    assert grasp_iou(g(), g()) == pytest.approx(1.0, abs=1e-6)
    # shifted by s along the closing direction: IoU = (W - s) / (W + s)
    for s in (0.01, 0.03, 0.05):
        assert grasp_iou(g(x=s), g()) == pytest.approx((W - s) / (W + s), abs=1e-6)
    # the same rectangle turned by 180 degrees is the same rectangle
    assert grasp_iou(g(phi=math.pi), g()) == pytest.approx(1.0, abs=1e-6)
    # a JAW_M x JAW_M square and itself turned 45 degrees: a regular octagon of area 2 (sqrt 2 - 1) a^2
    sq = g(width=JAW_M)
    octagon = 2 * (math.sqrt(2) - 1) * JAW_M**2
    assert grasp_iou(sq, g(width=JAW_M, phi=math.pi / 4)) == pytest.approx(octagon / (2 * JAW_M**2 - octagon), abs=1e-6)
    # apart: no overlap; a zero-width grasp: a degenerate rectangle
    assert grasp_iou(g(x=0.2), g()) == 0.0
    assert grasp_iou(g(width=0.0), g()) == 0.0
    # across the jaw: overlap (JAW - d) / (JAW + d) whatever the width
    assert grasp_iou(g(y=0.505), g()) == pytest.approx((JAW_M - 0.005) / (JAW_M + 0.005), abs=1e-6)


def test_criterion_thresholds():
    assert grasp_correct(g(), g())
    # IoU threshold 0.25 along the closing direction: (W - s) / (W + s) = 0.25 at s = 0.6 W
    assert grasp_correct(g(x=0.55 * W), g()) and not grasp_correct(g(x=0.65 * W), g())
    # angle threshold 30 degrees, the same centre (the IoU alone would pass: a short turn overlaps a lot)
    assert grasp_iou(g(phi=math.radians(31)), g()) > 0.25
    assert grasp_correct(g(phi=math.radians(25)), g()) and not grasp_correct(g(phi=math.radians(31)), g())
    assert grasp_correct(g(phi=math.radians(175)), g(phi=math.radians(5)))  # 10 degrees apart, mod 180
    # across the jaw: 1.5 cm off fails with the 2 cm jaw, passes with a 4 cm one
    assert not grasp_correct(g(y=0.515), g()) and grasp_correct(g(y=0.515), g(), jaw=0.04)


def test_j1_any_gt_and_no_prediction():
    far = g(x=0.3)
    assert j1_correct(g(), [far, g()]) and not j1_correct(g(), [far])
    assert not j1_correct(g(), []) and not j1_correct(None, [g()])


# -- questions, annotations, detections ---------------------------------------------------------------

def test_gold_object_and_ref_records():
    assert gold_object(3) == 3
    assert gold_object({"action": "grasp", "targets": [8], "relation": None}) == 8
    with pytest.raises(ValueError, match="2 targets"):
        gold_object({"action": "sort", "targets": [1, 2], "relation": None})
    recs = [{"task": "ref"}, {"task": "count"}, {"task": "grasp"}, {"task": "exist"}]
    assert [r["task"] for r in ref_records(recs)] == ["ref", "grasp"]


def test_gt_grasps_read_world_angles_and_drop_infeasible():
    cam = Camera()
    pos = (0.05, 0.55, 0.03)
    uv = cam.project(np.array([pos]))[0][0]
    # the image angle of a world closing direction along +x: project a second point 1 cm along x
    uv2 = cam.project(np.array([[pos[0] + 0.01, pos[1], pos[2]]]))[0][0]
    img_angle = math.atan2(uv2[1] - uv[1], uv2[0] - uv[0])
    ok = Grasp(u=float(uv[0]), v=float(uv[1]), angle=img_angle, width=0.04, quality=0.7, position=pos)
    bad = Grasp(u=1.0, v=1.0, angle=0.0, width=0.12, quality=0.0, position=pos)
    scene = SceneGraph(objects=(replace(make_object(1), grasp=ok), replace(make_object(2), grasp=bad), make_object(3)))
    out = gt_grasps({"s0": scene}, cam)
    assert set(out) == {("s0", 1), ("s0", 2), ("s0", 3)}
    assert out[("s0", 2)] == [] and out[("s0", 3)] == []
    (a,) = out[("s0", 1)]
    assert a[:2] == pytest.approx(pos[:2]) and a[3] == pytest.approx(0.04)
    assert angle_difference_deg(a[2], 0.0) < 1.0  # the world closing direction: along x


def test_perceived_grasps_key_by_matched_id():
    grasps = torch.tensor(np.stack([g(x=0.1), g(x=0.2), g(x=0.3)]), dtype=torch.float32)
    f = SceneFeatures("s0", torch.tensor([4, -1, 2]), torch.zeros(3, 2), torch.zeros(3, 6), grasps)
    out = perceived_grasps({"s0": f})
    assert set(out) == {("s0", 4), ("s0", 2)} and out[("s0", 2)][0] == pytest.approx(0.3)
    with pytest.raises(ValueError, match="no grasps"):
        perceived_grasps({"s0": SceneFeatures("s0", torch.tensor([1]), torch.zeros(1, 2), torch.zeros(1, 6))})


def test_score_counts_misses_undetected_and_no_gt_apart():
    recs = [
        {"scene_id": "s", "answer": 1},  # grounded right, good grasp: a hit
        {"scene_id": "s", "answer": {"action": "grasp", "targets": [1], "relation": None}},  # grounded wrong: a miss
        {"scene_id": "s", "answer": 2},  # grounded right, the grasp is off: a miss for both rows
        {"scene_id": "s", "answer": 3},  # no feasible annotation: not scored
        {"scene_id": "s", "answer": 4},  # gold object not detected: a miss, counted
    ]
    annotations = {("s", 1): [g()], ("s", 2): [g(x=0.2)], ("s", 3): [], ("s", 4): [g(x=0.4)]}
    perceived = {("s", 1): g(x=0.005), ("s", 2): g(x=0.1, quality=0.0), ("s", 3): g(x=0.3)}
    out = score(recs, {"M": [True, False, True, True, True]}, perceived, annotations)
    assert (out["n_ref"], out["n"], out["no_gt_grasp"], out["gold_undetected"], out["perceived_infeasible"]) == (5, 4, 1, 1, 1)
    assert out["rows"]["M"] == {"j1": 25.0, "hits": 1, "grounded": 2}
    assert out["rows"]["GT object"] == {"j1": 50.0, "hits": 2, "grounded": 3}
    with pytest.raises(ValueError, match="2 grounding flags for 5"):
        score(recs, {"M": [True, False]}, perceived, annotations)
