"""Top-down antipodal grasp annotation from an object's heightmap.

The object's settled surface points (visual surface, world frame) are binned into a top-down
heightmap. For each closing direction (12 angles over 180 degrees) and each position of the two
finger pads (2 cm wide) along the object, the gripper closes on the run of cells that stand above
the grasp height (``top - depth``); a candidate is valid if the run fits the opening (Franka: 8 cm)
with clearance. A candidate is antipodal if both contact faces, measured across the pad, tilt less than the
friction cone (friction 0.4) from the jaw. Quality in [0, 1] mixes centrality (near the footprint
centroid: less torque), opening margin, and antipodality (pad coverage x cone margin).
Objects too wide for the gripper in every direction get their narrowest antipodal grasp with
quality 0 (its width says by how much it is too wide).

Only the object itself is considered (neighbours are not obstacles): :func:`plan_topdown_candidates`
gives the alternatives a caller checks against the rest of the scene (the robot's
:mod:`nsman.robot.grasp_select` does, against its depth image).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

CELL = 0.003  # heightmap resolution (m)
FRICTION_CONE = math.atan(0.4)  # contact faces may tilt this much from the jaw (friction 0.4)


@dataclass(frozen=True)
class GripperSpec:
    max_opening: float = 0.08
    pad_width: float = 0.02  # finger pad extent along the jaw (m)
    finger_thickness: float = 0.01  # clearance needed outside each contact (m)
    max_depth: float = 0.02  # how deep the pads go below the object's top (m)
    clearance: float = 0.002  # free opening needed beyond the object on each side (m)
    n_angles: int = 12


@dataclass(frozen=True)
class TopDownGrasp:
    x: float
    y: float
    z: float
    angle: float  # closing direction in the world xy-plane (rad)
    width: float
    quality: float


def plan_topdown(points: np.ndarray, gripper: GripperSpec = GripperSpec()) -> TopDownGrasp:
    """Best top-down antipodal grasp of one object from its surface points (N, 3), world frame."""
    return _search(points, gripper)[0]


def plan_topdown_candidates(points: np.ndarray, gripper: GripperSpec = GripperSpec(), k: int = 16,
                            min_dist: float = 0.01, min_angle: float = math.radians(20)) -> list[TopDownGrasp]:
    """Up to ``k`` feasible (quality > 0) top-down grasps of one object, best first, each at least
    ``min_dist`` or ``min_angle`` from every better one kept (the planner's alternatives, for a
    caller that checks them against the rest of the scene); the first is :func:`plan_topdown`'s
    when that one is feasible."""
    best, cands = _search(points, gripper, keep=True)
    out: list[TopDownGrasp] = []
    for g in [best] + [c for _, c in sorted(cands, key=lambda kc: kc[0], reverse=True)]:
        if g.quality <= 0:
            continue
        near = any(math.hypot(g.x - o.x, g.y - o.y) < min_dist
                   and abs((g.angle - o.angle + math.pi / 2) % math.pi - math.pi / 2) < min_angle for o in out)
        if not near:
            out.append(g)
        if len(out) >= k:
            break
    return out


def _search(points: np.ndarray, gripper: GripperSpec, keep: bool = False):
    """(the best grasp, [(key, grasp) of every feasible candidate] when ``keep``)."""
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
