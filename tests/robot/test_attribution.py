"""Failure attribution on hand-made cases (pure logic; the physical case is in test_skills.py)."""

from __future__ import annotations

import numpy as np

from nsman.robot.trials import TrialRecord, attribute, detection_to_gt, table5, table6

GOLD = {"action": "grasp", "targets": [3], "relation": None}


def test_wrong_program_is_reasoning():
    wrong = {"action": "grasp", "targets": [2], "relation": None}
    assert attribute(GOLD, wrong, {"action": "grasp", "targets": [7], "relation": None}, {7: 2}, True)[0] == "reasoning"
    assert attribute(GOLD, None, None, {}, None, "no program")[0] == "reasoning"


def test_missing_detection_is_perception():
    # the program is right on the GT scene, but the perceived scene has no detection of object 3
    out, why = attribute(GOLD, GOLD, None, {1: 1, 2: 2}, None, "step 2 `unique`: no object matches 'red mug'")
    assert out == "perception" and "unique" in why
    # ... or the grounders matched another detection (id 5 = GT object 4)
    assert attribute(GOLD, GOLD, {"action": "grasp", "targets": [5], "relation": None}, {5: 4, 6: 3}, True)[0] == "perception"


def test_failed_physics_is_grasping_and_success():
    det = {"action": "grasp", "targets": [6], "relation": None}
    assert attribute(GOLD, GOLD, det, {6: 3}, False)[0] == "grasping"
    assert attribute(GOLD, GOLD, det, {6: 3}, True) == ("success", "")


def test_sort_sets_compare_unordered():
    gold = {"action": "sort", "targets": [2, 4], "relation": None}
    det = {"action": "sort", "targets": [9, 8], "relation": None}
    assert attribute(gold, {"action": "sort", "targets": [4, 2], "relation": None}, det, {8: 2, 9: 4}, True)[0] == "success"
    assert attribute(gold, gold, {"action": "sort", "targets": [8], "relation": None}, {8: 2, 9: 4}, True)[0] == "perception"


def test_pick_and_place_relation_must_match():
    gold = {"action": "pick_and_place", "targets": [1, 2], "relation": "left"}
    right = {"action": "pick_and_place", "targets": [1, 2], "relation": "right"}
    assert attribute(gold, right, right, {1: 1, 2: 2}, True)[0] == "reasoning"


def test_detection_matching_by_mask_iou():
    class P:
        masks = np.zeros((2, 10, 10), bool)
        objects = [type("O", (), {"id": 1})(), type("O", (), {"id": 2})()]

    P.masks[0, :5, :5] = True
    P.masks[1, 6:, 6:] = True
    gt = np.zeros((10, 10), np.uint8)
    gt[:5, :5] = 7
    gt[:2, 8:] = 8  # object 8 is not detected (no overlap)
    assert detection_to_gt(P, gt, [7, 8]) == {1: 7}


def test_tables_count_outcomes():
    recs = [TrialRecord("grasp", "simple", "scattered", k, f"s{k}", outcome=o, parse_ok=o != "reasoning")
            for k, o in enumerate(["success", "perception", "reasoning", "grasping", "success"])]
    t5 = table5(recs)
    assert "| simple | scattered | 5 | 3 (60.0%) | 1 (20.0%) | 1 (20.0%) | 1 (20.0%) |" in t5
    t6 = table6(recs, "sort")
    assert "| **total** |  | 5 | 80.0 | 40.0 |" in t6
