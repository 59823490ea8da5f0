"""Top-down antipodal grasps from heightmaps of simple synthetic objects."""

from __future__ import annotations

import math

import numpy as np

from nsman.world.grasp import plan_topdown


def box_points(lx, ly, lz, n=20000, yaw=0.0, centre=(0.0, 0.4), seed=0):
    rng = np.random.default_rng(seed)
    p = rng.uniform(-0.5, 0.5, (n, 3)) * [lx, ly, lz]
    p[: n // 2, 2] = lz / 2  # a dense top face
    p[:, 2] += lz / 2
    c, s = math.cos(yaw), math.sin(yaw)
    xy = p[:, :2] @ np.array([[c, s], [-s, c]])
    return np.c_[xy + centre, p[:, 2]]


def test_narrow_box_is_grasped_across_its_width():
    g = plan_topdown(box_points(0.15, 0.04, 0.06, yaw=0.3))
    assert g.quality > 0.5
    assert abs(g.width - 0.04) < 0.01
    # closing direction along the box's short axis (yaw + 90 degrees), modulo pi
    d = (g.angle - (0.3 + math.pi / 2)) % math.pi
    assert min(d, math.pi - d) < math.radians(16)
    assert abs(g.x - 0.0) < 0.03 and abs(g.y - 0.4) < 0.03
    assert 0.03 < g.z < 0.06


def test_box_wider_than_the_gripper_has_quality_zero():
    g = plan_topdown(box_points(0.2, 0.2, 0.03))
    assert g.quality == 0.0
    assert g.width > 0.08


def test_hollow_ring_is_grasped_at_its_wall():
    rng = np.random.default_rng(1)
    a = rng.uniform(0, 2 * math.pi, 30000)
    r = rng.uniform(0.055, 0.06, 30000)
    z = rng.uniform(0, 0.08, 30000)
    pts = np.c_[r * np.cos(a), 0.4 + r * np.sin(a), z]
    pts = np.r_[pts, np.c_[rng.uniform(-0.05, 0.05, (3000, 2)) + [0, 0.4], np.full(3000, 0.005)]]  # low bottom
    g = plan_topdown(pts)
    assert g.quality > 0
    assert g.width < 0.03  # a rim grasp, not the whole 12 cm vessel
