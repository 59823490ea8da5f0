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
    """(the best grasp, [(key, grasp) of every feasible candidate] when ``keep``).

    A candidate is one run (merged across finger-thin gaps) of one pad position of one angle; all are
    scored at once. The best is the first, in (angle, pad position, run) order, with the largest key
    ``(quality, antipodal, -width)``; ``kept`` lists the feasible ones in that order."""
    pts = np.asarray(points, float)
    top = float(pts[:, 2].max())
    depth = min(gripper.max_depth, 0.5 * top)
    zg = top - depth
    centroid = pts[:, :2].mean(0)
    radius = max(float(np.linalg.norm(pts[:, :2] - centroid, axis=1).max()), 1e-3)
    pad = max(1, int(round(gripper.pad_width / CELL)))
    gap_cells = max(1, int(round(gripper.finger_thickness / CELL)))
    high = pts[pts[:, 2] >= zg]  # only what stands above the grasp height can touch the pads
    rel = high[:, :2] - centroid
    n_ang = gripper.n_angles
    ths = [math.pi * k / n_ang for k in range(n_ang)]
    dirs = np.array([[math.cos(th), math.sin(th)] for th in ths])  # (angles, 2) closing directions
    norms = np.stack([-dirs[:, 1], dirs[:, 0]], 1)  # (angles, 2) along the jaw
    # per angle: the points along the closing direction (a) and the jaw (b), their minima, and the cells they
    # fall in (one matrix-vector product per angle: a batched one may round differently and move a point's cell)
    a = np.stack([rel @ d for d in dirs])  # (angles, points)
    b = np.stack([rel @ n for n in norms])
    a0, b0_ = a.min(1), b.min(1)
    ia = ((a - a0[:, None]) / CELL).astype(int)
    ib = ((b - b0_[:, None]) / CELL).astype(int)
    na, nb = ia.max(1) + 1, ib.max(1) + 1  # each angle's heightmap size (columns along a, rows along b)
    # occupancy (angles, rows, columns), all angles in one array: cells past an angle's own map are
    # empty, with ``pad`` more empty rows where a pad hangs over the map's edge
    n_cols = int(na.max())
    occ = np.zeros((n_ang, int(nb.max()) + pad, n_cols), bool)
    occ[np.arange(n_ang)[:, None], ib, ia] = True
    # pad positions: rows b0, b0 + pad // 2, ... while the pad fits the angle's map (at least one)
    step = max(1, pad // 2)
    starts = np.arange(0, max(1, int(nb.max()) - pad + 1), step)
    valid = starts[None, :] < np.maximum(1, nb - pad + 1)[:, None]  # (angles, pad positions)
    cum = np.zeros((n_ang, occ.shape[1] + 1, n_cols), np.int32)
    np.cumsum(occ, axis=1, dtype=np.int32, out=cum[:, 1:])
    # profile (angles, pad positions, columns): a column holds something under the pad; bordered by zeros
    prof = np.zeros((n_ang, len(starts), n_cols + 2), np.int8)
    prof[:, :, 1:-1] = ((cum[:, starts + pad] - cum[:, starts]) > 0) & valid[:, :, None]
    edges = np.diff(prof, axis=2)
    run_k, run_r, run_s = np.nonzero(edges == 1)  # runs [s, e): (angle, pad position, column) order
    run_e = np.nonzero(edges == -1)[2]
    # merge runs (of one pad position) separated by less than a finger's thickness: a finger cannot go between them
    new = np.ones(len(run_s), bool)
    new[1:] = (run_k[1:] != run_k[:-1]) | (run_r[1:] != run_r[:-1]) | (run_s[1:] - run_e[:-1] >= gap_cells)
    first_run = np.nonzero(new)[0]
    last_run = np.r_[first_run[1:], len(run_s)] - 1
    # the candidates: angle, merged run [s, e), first pad row b0
    k_c, s, e, b0 = run_k[first_run], run_s[first_run], run_e[last_run], starts[run_r[first_run]]
    # first / last contact column of each run in each of its pad rows (candidates, pad), looked up among the
    # occupied cells' flat indices (sorted): the first at or after (row, s) / the last before (row, e)
    cells = np.flatnonzero(occ)
    row0 = (k_c[:, None] * occ.shape[1] + b0[:, None] + np.arange(pad)) * n_cols  # flat index of (row, 0)
    i_first = np.searchsorted(cells, row0 + s[:, None])
    i_last = np.searchsorted(cells, row0 + e[:, None]) - 1
    covered = i_last >= i_first  # pad rows the run occupies
    first = cells[np.minimum(i_first, len(cells) - 1)] - row0  # (meaningful where covered)
    last = cells[i_last] - row0
    i = np.arange(len(s))
    j0 = covered.argmax(1)  # first / last covered pad row
    j1 = pad - 1 - covered[:, ::-1].argmax(1)
    n_cov = covered.sum(1)
    coverage = n_cov / pad
    width = (e - s) * CELL
    # contact faces: their tilt from the jaw (the friction cone) at both fingers, between the first and last
    # covered pad rows (math.atan value by value: np.arctan may differ in the last bit)
    slanted = n_cov >= 2
    ii, jj0, jj1 = i[slanted], j0[slanted], j1[slanted]
    db = (jj1 - jj0).astype(float)
    t_first = np.abs(first[ii, jj1] - first[ii, jj0]) / db
    t_last = np.abs(last[ii, jj1] - last[ii, jj0]) / db
    ratios, inv = np.unique(np.r_[t_first, t_last], return_inverse=True)
    atans = np.array([math.atan(v) for v in ratios.tolist()], float)[inv]
    tilt = np.full(len(s), math.pi / 2)
    tilt[slanted] = np.maximum(atans[: len(ii)], atans[len(ii):])
    antipodal = np.where(coverage >= 0.5, coverage * np.maximum(0.0, 1.0 - tilt / FRICTION_CONE), 0.0)
    ok = antipodal > 0
    fits = (width + 2 * gripper.clearance <= gripper.max_opening) & ok
    # grasp centres (candidates, 2)
    ca = a0[k_c] + (s + e) / 2 * CELL
    cb = b0_[k_c] + (b0 + pad / 2) * CELL
    c = centroid + ca[:, None] * dirs[k_c] + cb[:, None] * norms[k_c]
    # quality of the feasible ones, 0 for the rest (math.hypot value by value: np.hypot may differ in the last bit)
    f = np.nonzero(fits)[0]
    dist = np.array(list(map(math.hypot, (c[f, 0] - centroid[0]).tolist(), (c[f, 1] - centroid[1]).tolist())), float)
    central = np.maximum(0.0, 1.0 - dist / radius)
    q = np.zeros(len(s))
    q[f] = np.minimum(np.maximum(0.4 * central + 0.3 * (1 - width[f] / gripper.max_opening) + 0.3 * antipodal[f], 0.0), 1.0)
    z = float(max(zg, 0.004))

    def grasp(j: int) -> tuple[tuple[float, bool, float], TopDownGrasp]:
        key = (float(q[j]), bool(ok[j]), -float(width[j]))
        return key, TopDownGrasp(float(c[j, 0]), float(c[j, 1]), z, ths[k_c[j]], float(width[j]), key[0])

    # the first candidate with the largest (quality, antipodal, -width)
    best = np.nonzero(q == q.max())[0]  # points always occupy at least one cell at the top height
    best = best[ok[best] == ok[best].max()]
    best = best[width[best] == width[best].min()]
    kept = [grasp(j) for j in np.nonzero(q > 0)[0].tolist()] if keep else []
    return grasp(int(best[0]))[1], kept
