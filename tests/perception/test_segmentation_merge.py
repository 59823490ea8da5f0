"""Depth segmenter's piece-merging rules on synthetic point sets (no rendering)."""

import numpy as np

from nsman.perception.segmentation import DepthSegmenter, rim_circle


def _arc(cx, cy, r, a0, a1, z, n=60, wall=0.0):
    t = np.linspace(a0, a1, n)
    pts = [np.c_[cx + r * np.cos(t), cy + r * np.sin(t), np.full(n, z)]]
    if wall:  # a vertical wall below the rim
        for h in np.linspace(0.01, z - 0.01, 6):
            pts.append(np.c_[cx + r * np.cos(t), cy + r * np.sin(t), np.full(n, h)])
    return np.concatenate(pts)


def _disc(cx, cy, r, z, n=400, seed=0):
    rng = np.random.default_rng(seed)
    rr, t = r * np.sqrt(rng.random(n)), rng.random(n) * 2 * np.pi
    return np.c_[cx + rr * np.cos(t), cy + rr * np.sin(t), np.full(n, z)]


def test_cup_wall_and_inside_share_one_rim_circle():
    seg = DepthSegmenter()
    front = _arc(0.0, 0.3, 0.04, np.pi * 1.05, np.pi * 1.95, 0.09, wall=0.09)  # near rim + outer wall
    inside = _arc(0.0, 0.3, 0.037, np.pi * 0.1, np.pi * 0.9, 0.088, wall=0.088)  # far rim + inner wall
    res, r = rim_circle(front, inside)
    assert res < 0.003 and abs(r - 0.039) < 0.004
    assert seg._same_shape(front, inside)


def test_two_touching_cans_are_not_one_rim():
    seg = DepthSegmenter()
    a, b = _disc(0.0, 0.3, 0.033, 0.12), _disc(0.066, 0.3, 0.033, 0.12, seed=1)
    assert not seg._same_shape(a, b)
    assert seg._overlap_veto(a, b)  # tall, no common rim: footprint overlap alone must not merge them


def test_knife_blade_and_handle_are_one_line_but_parallel_cutlery_is_not():
    seg = DepthSegmenter()
    x = np.linspace(0, 0.12, 80)
    blade = np.c_[x, np.full_like(x, 0.3) + np.tile([-0.006, 0.0, 0.006], 27)[:80], np.full_like(x, 0.004)]
    handle = np.c_[x + 0.135, blade[:, 1], np.full_like(x, 0.015)]
    assert seg._same_shape(blade, handle)
    fork = blade + np.array([0.0, 0.04, 0.0])  # parallel, 4 cm aside
    assert not seg._same_shape(blade, fork)


def test_overlap_veto_on_height_difference():
    seg = DepthSegmenter()
    pen = _disc(0.0, 0.3, 0.01, 0.01)
    can = _disc(0.0, 0.3, 0.033, 0.12, seed=2)  # a flat object lying against a tall one
    assert seg._overlap_veto(pen, can)
    assert not seg._overlap_veto(_disc(0, 0.3, 0.03, 0.02), _disc(0.01, 0.3, 0.03, 0.021, seed=3))


def test_cores_keep_their_largest_3d_cluster_and_rest_joins_nearest_in_3d():
    seg = DepthSegmenter()
    H, W = 6, 12
    pts = np.zeros((H, W, 3))
    pts[..., 0] = np.arange(W)[None, :] * 0.004
    pts[..., 1] = 0.3 + np.arange(H)[:, None] * 0.004
    pts[..., 2] = 0.01  # a flat object (pen) ...
    pts[:, 8:, 2] = 0.12  # ... next to a tall one's top in the image
    lab = np.zeros((H, W), np.int32)
    lab[:, :6] = 1
    lab[2, 8] = 1  # one tall-object pixel 4-connected into the pen's core
    lab[:, 10:] = 2
    clean = seg._clean_cores(lab, pts)
    assert clean[2, 8] == 0 and (clean[:, :6] == 1).all()
    full = seg._assign_rest(lab, np.ones((H, W), bool), pts)
    assert (full[:, 8:] == 2).all() and (full[:, :7] == 1).all()
    img = DepthSegmenter(assign="image")._assign_rest(lab, np.ones((H, W), bool), pts)
    assert img[2, 8] == 1  # the image-nearest rule keeps the leak
