"""Top-down antipodal grasps from heightmaps of simple synthetic objects; the vectorised search gives exactly
the per-run loop's grasps (a verbatim copy of it is kept here as the reference)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from nsman.world import grasp as grasp_mod
from nsman.world.grasp import CELL, FRICTION_CONE, GripperSpec, TopDownGrasp, plan_topdown, plan_topdown_candidates

MINI_DATA = Path(__file__).resolve().parents[2] / "data" / "mini"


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


# -- the vectorised search against the per-run loop it replaced ----------------------------------------

def _search_reference(points: np.ndarray, gripper: GripperSpec, keep: bool = False):
    """The per-run loop that :func:`nsman.world.grasp._search` replaced (verbatim): its outputs, exactly."""
    kept: list[tuple[tuple, TopDownGrasp]] = []
    pts = np.asarray(points, float)
    top = float(pts[:, 2].max())
    depth = min(gripper.max_depth, 0.5 * top)
    zg = top - depth
    centroid = pts[:, :2].mean(0)
    radius = max(float(np.linalg.norm(pts[:, :2] - centroid, axis=1).max()), 1e-3)
    pad = max(1, int(round(gripper.pad_width / CELL)))
    gap_cells = max(1, int(round(gripper.finger_thickness / CELL)))
    best: tuple[tuple[float, bool, float], TopDownGrasp] | None = None  # ((quality, antipodal, -width), grasp)
    rel = pts[:, :2] - centroid
    high = pts[pts[:, 2] >= zg]  # only what stands above the grasp height can touch the pads
    rel = high[:, :2] - centroid
    for k in range(gripper.n_angles):
        th = math.pi * k / gripper.n_angles
        d = np.array([math.cos(th), math.sin(th)])  # closing direction
        n = np.array([-d[1], d[0]])  # along the jaw
        a, b = rel @ d, rel @ n
        a0, b0_ = a.min(), b.min()
        ia = ((a - a0) / CELL).astype(int)
        ib = ((b - b0_) / CELL).astype(int)
        occ = np.zeros((ib.max() + 1, ia.max() + 1), bool)
        occ[ib, ia] = True
        nb, na = occ.shape
        cols = np.arange(na)
        starts = np.arange(0, max(1, nb - pad + 1), max(1, pad // 2))
        cum = np.vstack([np.zeros((1, na), np.int32), np.cumsum(occ, axis=0, dtype=np.int32)])
        prof_all = np.zeros((len(starts), na + 2), np.int8)
        prof_all[:, 1:-1] = (cum[np.minimum(starts + pad, nb)] - cum[starts]) > 0
        edges = np.diff(prof_all, axis=1)
        run_rows, run_s = np.nonzero(edges == 1)
        _, run_e = np.nonzero(edges == -1)  # row-major order: pairs with the starts
        by_row: dict[int, list[tuple[int, int]]] = {}
        for r_, s_, e_ in zip(run_rows.tolist(), run_s.tolist(), run_e.tolist()):
            by_row.setdefault(r_, []).append((s_, e_))
        for r_, runs in by_row.items():
            b0 = int(starts[r_])
            band = occ[b0 : b0 + pad]
            # merge runs separated by less than a finger's thickness: a finger cannot go between them
            merged = [list(runs[0])]
            for s, e in runs[1:]:
                if s - merged[-1][1] < gap_cells:
                    merged[-1][1] = e
                else:
                    merged.append([s, e])
            rows_any = band.any(1)
            for s, e in merged:
                width = (e - s) * CELL
                fits = width + 2 * gripper.clearance <= gripper.max_opening
                if best is not None and not fits and best[0][0] > 0:
                    continue
                rows = band[:, s:e]
                covered = rows.any(1) & rows_any
                r_idx = np.nonzero(covered)[0]
                coverage = len(r_idx) / pad
                if len(r_idx) >= 2 and r_idx[-1] > r_idx[0]:
                    sub = rows[covered]
                    first = np.where(sub, cols[None, : e - s], e - s).min(1)
                    last = np.where(sub, cols[None, : e - s], -1).max(1)
                    db = float(r_idx[-1] - r_idx[0])
                    # contact faces: their tilt from the jaw (the friction cone) at both fingers
                    tilt = max(math.atan(abs(first[-1] - first[0]) / db), math.atan(abs(last[-1] - last[0]) / db))
                else:
                    tilt = math.pi / 2
                antipodal = coverage * max(0.0, 1.0 - tilt / FRICTION_CONE) if coverage >= 0.5 else 0.0
                ok = antipodal > 0
                fits = fits and ok
                ca = a0 + (s + e) / 2 * CELL
                cb = b0_ + (b0 + pad / 2) * CELL
                c = centroid + ca * d + cb * n
                central = max(0.0, 1.0 - math.hypot(c[0] - centroid[0], c[1] - centroid[1]) / radius)
                q = (0.4 * central + 0.3 * (1 - width / gripper.max_opening) + 0.3 * antipodal) if fits else 0.0
                key = (min(max(q, 0.0), 1.0), ok, -width)
                if keep and key[0] > 0:
                    kept.append((key, TopDownGrasp(float(c[0]), float(c[1]), float(max(zg, 0.004)), th, float(width), key[0])))
                if best is None or key > best[0]:
                    g = TopDownGrasp(float(c[0]), float(c[1]), float(max(zg, 0.004)), th, float(width), key[0])
                    best = (key, g)
    assert best is not None  # points always occupy at least one cell at the top height
    return best[1], kept


def cylinder_points(r, h, n=8000, hollow=0.0, centre=(0.1, 0.5), seed=0):
    rng = np.random.default_rng(seed)
    a = rng.uniform(0, 2 * math.pi, n)
    rr = r * np.sqrt(rng.uniform(hollow ** 2, 1.0, n))
    z = np.where(rng.random(n) < 0.5, h, rng.uniform(0, h, n))
    return np.c_[centre[0] + rr * np.cos(a), centre[1] + rr * np.sin(a), z]


def synthetic_clouds():
    """Boxes and (hollow) cylinders at random sizes, rotations and densities, objects too wide for the gripper,
    one-cell and one-point objects, scattered and two-part clouds (gaps to merge or not)."""
    rng = np.random.default_rng(7)
    for i in range(40):
        lx, ly = rng.uniform(0.005, 0.16, 2)
        yield box_points(lx, ly, rng.uniform(0.01, 0.12), n=int(rng.integers(50, 6000)), yaw=rng.uniform(0, math.pi),
                         centre=rng.uniform(-0.3, 0.3, 2), seed=i)
    for i in range(15):
        yield cylinder_points(rng.uniform(0.005, 0.07), rng.uniform(0.01, 0.15), n=int(rng.integers(50, 6000)),
                              hollow=rng.choice([0.0, 0.8]), seed=i)
    yield box_points(0.2, 0.2, 0.03)
    yield box_points(0.3, 0.12, 0.05, yaw=0.7)  # too wide in every direction
    yield np.array([[0.1, 0.2, 0.05]])  # one point
    yield np.array([[0.1, 0.2, 0.05], [0.1 + CELL / 3, 0.2 + CELL / 4, 0.049]])  # one cell
    yield np.c_[rng.uniform(0, 2 * CELL, (5, 2)), rng.uniform(0.02, 0.03, 5)]  # a few cells
    for i in range(8):
        p = np.c_[rng.uniform(-0.05, 0.05, (300, 2)), rng.uniform(0.0, 0.06, 300)]  # scattered
        yield p if i % 2 else np.r_[p[:150], p[150:] + [rng.uniform(0.005, 0.02), 0, 0]]  # or two parts
    yield np.r_[box_points(0.03, 0.05, 0.04, n=2000), box_points(0.03, 0.05, 0.04, n=2000, centre=(0.009, 0.4))]


def mini_clouds(n_scenes=4):
    """The visible points of the objects of a few data/mini val scenes (depth back-projected under each
    ground-truth mask), as the SceneEncoder gives the analytic grasper."""
    from nsman.perception.scene_encoder import as_depth_m
    from nsman.scene.dataset import camera_from_meta, load_meta, read_image, scene_dir

    meta = load_meta(MINI_DATA)
    cam = camera_from_meta(meta)
    for sid in sorted(p.name for p in (MINI_DATA / "scenes" / "val").iterdir())[:n_scenes]:
        d = scene_dir(MINI_DATA, "val", sid)
        depth = as_depth_m(read_image(d / "depth.png", "depth"))
        pts, mask = cam.backproject(depth), read_image(d / "mask.png", "mask")
        for k in np.unique(mask[mask > 0]):
            p = pts[(mask == k) & (depth > 0)]
            if len(p) >= 3:
                yield p


def assert_same_search(points, gripper, monkeypatch):
    best, kept = grasp_mod._search(points, gripper, keep=True)
    ref_best, ref_kept = _search_reference(points, gripper, keep=True)
    assert best == ref_best and kept == ref_kept  # exact floats, same order
    for g in [best] + [g for _, g in kept]:
        assert all(type(v) is float for v in (g.x, g.y, g.z, g.angle, g.width, g.quality))
    assert all(tuple(map(type, key)) == (float, bool, float) for key, _ in kept)
    assert plan_topdown(points, gripper) == ref_best
    got = plan_topdown_candidates(points, gripper)
    with monkeypatch.context() as m:
        m.setattr(grasp_mod, "_search", _search_reference)
        assert got == plan_topdown_candidates(points, gripper)


GRIPPERS = [GripperSpec(), GripperSpec(max_opening=0.04, pad_width=0.01, n_angles=5),
            GripperSpec(pad_width=0.003, finger_thickness=0.003, n_angles=1), GripperSpec(pad_width=0.03, n_angles=7)]


@pytest.mark.parametrize("gripper", GRIPPERS, ids=["franka", "small", "thin_pad", "wide_pad"])
def test_search_equals_the_per_run_loop_on_synthetic_objects(gripper, monkeypatch):
    for p in synthetic_clouds():
        assert_same_search(p, gripper, monkeypatch)


@pytest.mark.skipif(not (MINI_DATA / "meta.json").is_file(), reason="data/mini not generated (make demo)")
def test_search_equals_the_per_run_loop_on_mini_scenes(monkeypatch):
    n = 0
    for p in mini_clouds():
        assert_same_search(p, GripperSpec(), monkeypatch)
        n += 1
    assert n > 10
