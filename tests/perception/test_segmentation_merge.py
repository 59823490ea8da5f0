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


def _flat_scene(H=40, W=60, px=0.004):
    """World points of a flat table patch seen from above: pixel (y, x) at (x * px, 0.3 + y * px, 0)."""
    pts = np.zeros((H, W, 3))
    pts[..., 0] = np.arange(W)[None, :] * px
    pts[..., 1] = 0.3 + np.arange(H)[:, None] * px
    return pts


def test_a_lone_pen_the_opening_removed_becomes_its_own_core():
    seg = DepthSegmenter()
    pts = _flat_scene()
    fg = np.zeros(pts.shape[:2], bool)
    fg[5:25, 5:20] = True  # a laptop, kept as core 1
    fg[30, 30:58] = True  # a pen 1 px wide, 28 px, 4 cm+ from the laptop (0.4 cm a pixel)
    pts[fg, 2] = 0.01
    lab = np.where(fg & (np.arange(60)[None, :] < 25), 1, 0).astype(np.int32)  # the opening kept the laptop only
    out, thin = seg._thin_cores(lab, fg.astype(np.uint8), pts, fg)
    assert out.max() == 2 and (out[30, 30:58] == 2).all() and thin.sum() == 28
    assert (out[5:25, 5:20] == 1).all()
    off, none = DepthSegmenter(thin_area=0)._thin_cores(lab, fg.astype(np.uint8), pts, fg)
    assert off.max() == 1 and not none.any()
    short, _ = DepthSegmenter(thin_area=30)._thin_cores(lab, fg.astype(np.uint8), pts, fg)
    assert short.max() == 1  # under thin_area: left to the nearest component as before


def test_a_thin_piece_near_other_foreground_stays_with_it_and_thin_pieces_near_each_other_are_one():
    seg = DepthSegmenter()
    pts = _flat_scene()
    fg = np.zeros(pts.shape[:2], bool)
    fg[5:25, 5:20] = True
    fg[10, 22:50] = True  # a blade 2 px (0.8 cm) from the core's foreground: part of it, not an object
    pts[fg, 2] = 0.01
    lab = np.where(fg & (np.arange(60)[None, :] < 20), 1, 0).astype(np.int32)
    out, thin = seg._thin_cores(lab, fg.astype(np.uint8), pts, fg)
    assert out.max() == 1 and not thin.any()
    # scissors alone: a blade and a ring piece 1 cm apart, far from everything else -> one new core
    fg2 = np.zeros(pts.shape[:2], bool)
    fg2[5:25, 5:10] = True
    fg2[30, 30:55] = True
    fg2[33, 30:55] = True  # 3 px = 1.2 cm below the first piece
    pts[fg2, 2] = 0.01
    lab2 = np.where(fg2 & (np.arange(60)[None, :] < 10), 1, 0).astype(np.int32)
    out2, thin2 = seg._thin_cores(lab2, fg2.astype(np.uint8), pts, fg2)
    assert out2.max() == 2 and (out2[30, 30:55] == 2).all() and (out2[33, 30:55] == 2).all()
