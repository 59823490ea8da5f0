"""Grasp candidates checked against an obstacle map: finger landing zones, pre-shaped openings,
raised grasps, occluded cells filled by neighbours' boxes (synthetic point clouds, no physics)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from nsman.robot.grasp_select import FingerSpec, ObstacleMap, rank_grasps
from nsman.scene.graph import Workspace
from nsman.world.grasp import plan_topdown, plan_topdown_candidates

WS = Workspace()
STEP = 0.0025


def block(cx, cy, sx, sy, h) -> np.ndarray:
    """Surface points of an axis-aligned block: its top face and its four sides."""
    xs = np.arange(cx - sx / 2, cx + sx / 2 + 1e-9, STEP)
    ys = np.arange(cy - sy / 2, cy + sy / 2 + 1e-9, STEP)
    X, Y = np.meshgrid(xs, ys)
    top = np.stack([X.ravel(), Y.ravel(), np.full(X.size, h)], 1)
    zs = np.arange(0.0, h, STEP)
    sides = [np.stack([np.full(len(zs) * len(ys), x), np.repeat(ys, len(zs)), np.tile(zs, len(ys))], 1) for x in (xs[0], xs[-1])]
    sides += [np.stack([np.repeat(xs, len(zs)), np.full(len(zs) * len(xs), y), np.tile(zs, len(xs))], 1) for y in (ys[0], ys[-1])]
    return np.concatenate([top, *sides])


def ring(cx, cy, r_out, wall, h) -> np.ndarray:
    """A mug-like open cylinder: its wall's rim and sides, a floor inside."""
    pts = []
    for r in np.arange(r_out - wall, r_out + 1e-9, STEP):
        for a in np.arange(0, 2 * math.pi, STEP / r_out):
            for z in np.arange(0.0, h + 1e-9, STEP):
                pts.append((cx + r * math.cos(a), cy + r * math.sin(a), z))
    inner = r_out - wall - STEP
    for x in np.arange(cx - inner, cx + inner, STEP):
        for y in np.arange(cy - inner, cy + inner, STEP):
            if (x - cx) ** 2 + (y - cy) ** 2 < inner ** 2:
                pts.append((x, y, 0.005))
    return np.array(pts)


def table() -> np.ndarray:
    xs = np.arange(-WS.width / 2, WS.width / 2, 0.003)
    ys = np.arange(0.0, WS.depth, 0.003)
    X, Y = np.meshgrid(xs, ys)
    return np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], 1)


def omap(*objects: np.ndarray, boxes=None) -> ObstacleMap:
    pts = np.concatenate([table(), *objects])
    return ObstacleMap(pts, np.ones(len(pts), bool), WS, boxes)


def test_candidates_start_with_the_planners_best_and_are_distinct():
    pts = block(0.0, 0.4, 0.04, 0.06, 0.08)
    cands = plan_topdown_candidates(pts)
    assert cands[0] == plan_topdown(pts)
    assert len(cands) > 3 and all(c.quality > 0 for c in cands)
    for i, a in enumerate(cands):
        for b in cands[:i]:
            far = math.hypot(a.x - b.x, a.y - b.y) >= 0.01
            turned = abs((a.angle - b.angle + math.pi / 2) % math.pi - math.pi / 2) >= math.radians(20) - 1e-9
            assert far or turned


def test_a_lone_object_keeps_the_full_opening_and_is_clear():
    target = block(0.0, 0.4, 0.04, 0.06, 0.08)
    best = rank_grasps(target, omap(target))[0]
    assert best.clear and best.opening == pytest.approx(0.08)
    assert best.quality == pytest.approx(plan_topdown(target).quality)


def test_a_neighbour_under_a_finger_is_avoided():
    target = block(0.0, 0.4, 0.04, 0.04, 0.08)
    g = plan_topdown(target)
    d = np.array([math.cos(g.angle), math.sin(g.angle)])
    # a tall neighbour right where one finger of the planner's best grasp lands with the full opening
    nx, ny = np.array([g.x, g.y]) + d * (0.04 + 0.008)
    neighbour = block(nx, ny, 0.016, 0.016, 0.12)
    om = omap(target, neighbour)
    assert om.finger_zone_max(g.x, g.y, g.angle, 0.08) > 0.1  # the zone check sees it
    best = rank_grasps(target, om)[0]
    assert best.clear
    assert om.finger_zone_max(best.x, best.y, best.phi, best.opening) < best.z - FingerSpec().tip_below_tcp + 0.004


def test_a_mugs_far_wall_is_cleared_by_a_narrower_opening():
    mug = ring(0.0, 0.4, 0.03, 0.006, 0.09)  # 6 cm across: the inner finger, 4 cm in, lands on the far wall
    om = omap(mug)
    best = rank_grasps(mug, om)[0]
    assert best.width < 0.02  # the wall is grasped
    assert best.clear and best.opening < 0.06
    assert om.finger_zone_max(best.x, best.y, best.phi, 0.08) > 0.08  # the full opening would land on the rim


def test_no_clear_zone_raises_the_grasp_while_the_pads_still_hold_the_object():
    target = block(0.0, 0.4, 0.03, 0.03, 0.10)
    walls = [block(0.0, 0.4 + s * 0.05, 0.2, 0.03, 0.05) for s in (-1, 1)] + \
            [block(s * 0.05, 0.4, 0.03, 0.2, 0.05) for s in (-1, 1)]  # a 5 cm high fence all around
    ranked = rank_grasps(target, omap(target, *walls))
    best = ranked[0]
    assert best.clear
    assert best.z - FingerSpec().tip_below_tcp >= 0.05 - 0.004  # the tips stop above the fence
    assert best.z - FingerSpec().tip_below_tcp <= best.top - FingerSpec().min_grip
    # a fence as high as the object: no grasp is clear, none is raised beyond what the pads need
    tall = [block(0.0, 0.4 + s * 0.05, 0.2, 0.03, 0.099) for s in (-1, 1)] + \
           [block(s * 0.05, 0.4, 0.03, 0.2, 0.099) for s in (-1, 1)]
    ranked = rank_grasps(target, omap(target, *tall))
    assert not any(r.clear for r in ranked) and all(r.z <= r.top for r in ranked)


def test_unseen_cells_take_a_covering_neighbours_box_top():
    pts = table()
    valid = np.ones(len(pts), bool)
    hole = (np.abs(pts[:, 0] - 0.2) < 0.03) & (np.abs(pts[:, 1] - 0.3) < 0.03)
    valid[hole] = False  # the camera sees nothing there (occluded)
    box = np.array([[0.2, 0.3, 0.05, 0.04, 0.04, 0.10]])  # centre (x, y, z), size
    om = ObstacleMap(pts, valid, WS, box)
    assert om.at(np.array([0.2]), np.array([0.3]))[0] == pytest.approx(0.10)
    assert om.at(np.array([0.0]), np.array([0.3]))[0] == pytest.approx(0.0)  # seen table stays the table
    om2 = ObstacleMap(pts, valid, WS, None)
    assert om2.at(np.array([0.2]), np.array([0.3]))[0] == pytest.approx(0.0)


def test_a_neighbour_between_the_fingers_narrows_the_opening():
    target = block(0.0, 0.4, 0.012, 0.10, 0.012)  # a pen-like bar along y: grasped across x
    g = plan_topdown(target)
    assert abs(math.cos(g.angle)) > 0.9
    # a low thin neighbour 3.9 cm beside it, all along it: in the full opening's sweep, clear of the
    # landing zones of the full opening and of the narrowest (width + 2 cm: the fingers land 1.6-3.4 cm out)
    neighbour = block(0.039, 0.4, 0.0, 0.12, 0.02)
    pts = np.concatenate([table(), target, neighbour])
    own = np.zeros(len(pts), bool)
    own[len(table()):len(table()) + len(target)] = True
    full = ObstacleMap(pts, np.ones(len(pts), bool), WS)
    others = ObstacleMap(pts, ~own, WS)
    assert rank_grasps(target, full)[0].opening == pytest.approx(0.08)  # the landing zones alone miss it
    best = rank_grasps(target, full, others=others)[0]
    assert best.clear and best.opening <= 0.04  # the fingers close from inside the gap
