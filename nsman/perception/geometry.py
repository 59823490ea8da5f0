"""Depth geometry: back-projection, table-plane fit, 3D boxes and top-down heightmaps.

World frame = robot-base frame (DESIGN.md section 5), metres, z up from the table top; boxes are
normalised with :meth:`Workspace.normalise_box`. The camera pose comes from the dataset's
meta.json (:func:`nsman.scene.dataset.camera_from_meta`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from nsman.scene.camera import Camera
from nsman.scene.graph import Workspace
from nsman.scene.io import SceneValidationError, atomic_write_text, finite_numbers, read_json


def world_points(depth_m: np.ndarray, camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    """(H, W) depth in metres (0 = no return) -> (H, W, 3) world points and the (H, W) valid mask."""
    return camera.backproject(depth_m), depth_m > 0


def masked_points(points: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """``points[mask]`` for (..., 3) points and a bool mask of their leading shape: the same rows in the same
    (row-major) order, gathered with np.compress (several times faster than boolean indexing of (H, W, 3))."""
    mask = np.asarray(mask)
    if mask.dtype != bool or mask.shape != points.shape[:-1]:
        return points[mask]
    return np.compress(mask.ravel(), points.reshape(-1, points.shape[-1]), axis=0)


def percentile0(a: np.ndarray, q: float):
    """``np.percentile(a, q, axis=0)`` (method 'linear') for a float64 1-D or 2-D array and a Python number ``q``:
    numpy's own steps (the same copy, partition and interpolation, so the same bits) without its dispatch
    overhead, which dominates on the few hundred points of one object. Anything else (another dtype, NaNs, q
    out of range) is np.percentile's."""
    if type(q) not in (int, float) or type(a) is not np.ndarray or a.dtype != np.float64 or a.ndim not in (1, 2) \
            or len(a) == 0 or not 0 <= q / 100 <= 1:
        return np.percentile(a, q, axis=0)
    n = len(a)
    v = (n - 1) * (q / 100)  # numpy: (n - 1) * true_divide(q, 100)
    lo = hi = -1 if v >= n - 1 else int(np.floor(v))
    if v < n - 1:
        hi = lo + 1
    arr = a.copy()
    arr.partition(np.unique(np.array([0, -1, lo, hi], np.intp)), axis=0)
    if np.isnan(arr[-1]).any():
        return np.percentile(a, q, axis=0)
    t = float(v - lo)
    prev, nxt = arr[lo], arr[hi]
    d = nxt - prev
    return nxt - d * (1 - t) if t >= 0.5 else prev + d * t


def fit_table_plane(points: np.ndarray, valid: np.ndarray, camera: Camera, iters: int = 64,
                    tol: float = 0.004, seed: int = 0) -> np.ndarray:
    """RANSAC plane (a, b, c, d) with unit normal pointing towards the camera, refined by least squares.

    The table is the dominant plane of a tabletop view; heights above it are ``points @ n + d``.
    """
    idx = np.flatnonzero(valid)  # points[valid] without gathering all of them: only the subsample is read
    if len(idx) < 3:
        raise ValueError("depth image has fewer than 3 valid pixels: cannot fit the table plane")
    rng = np.random.default_rng(seed)
    sub = points.reshape(-1, 3)[idx[rng.choice(len(idx), size=min(len(idx), 4000), replace=False)]]
    # the hypotheses' triples are drawn in the order of the loop they replace (one rng.choice per iteration)
    tri = sub[np.array([rng.choice(len(sub), 3, replace=False) for _ in range(iters)], np.intp).reshape(-1, 3)]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])  # row-wise: np.cross's elementwise formula
    best, best_n = None, -1
    for a, n in zip(tri[:, 0], normals):
        norm = np.linalg.norm(n)
        if norm < 1e-9:
            continue
        n = n / norm
        d = -n @ a
        cnt = int(np.count_nonzero(np.abs(sub @ n + d) < tol))
        if cnt > best_n:
            best, best_n = (n, d), cnt
    n, d = best
    inl = sub[np.abs(sub @ n + d) < tol]
    centre = inl.mean(0)
    _, _, vt = np.linalg.svd(inl - centre, full_matrices=False)
    n = vt[-1]
    d = -n @ centre
    if n @ np.asarray(camera.pos) + d < 0:
        n, d = -n, -d
    return np.array([*n, d])


def heights_above(points: np.ndarray, plane: np.ndarray) -> np.ndarray:
    h = points @ plane[:3]
    h += plane[3]  # (in place: points @ n + d without a second (H, W) array)
    return h


# Amodal correction of the visible box (metres): rows = features of :func:`box_features`
# [1, visible x size, visible y size, top, top * tan(view)], columns = corrections of
# [x_lo, x_hi, y_lo, y_hi, top]. Fitted by :func:`fit_box_correction` on the mini TRAIN split (depth
# segmentation, matched detections, 1,383 objects, category-agnostic). Reading: the visible extent misses
# ~5% of the width on each x side (percentile trim, silhouette pixels that fail the height test) and the
# hidden back (y_hi) grows with the object's height times the obliqueness of the view (2.2 * top * tan).
# The numbers live in data/box_correction.json (written atomically by
# PYTHONPATH=. python scripts/fit_box_correction.py --dataset data/mini --split train --write), not in code.
BOX_CORRECTION_FILE = Path(__file__).with_name("data") / "box_correction.json"


def load_box_correction(path: str | Path = BOX_CORRECTION_FILE) -> np.ndarray:
    """The (5, 5) correction matrix of ``path`` (a SceneValidationError naming the file when malformed)."""
    raw = read_json(path)
    m = raw.get("matrix") if isinstance(raw, dict) else None
    if not (isinstance(m, list) and len(m) == 5):
        raise SceneValidationError(f"{path}: matrix: expected 5 rows of 5 numbers")
    return np.array([finite_numbers(row, 5, f"{path}: matrix[{i}]") for i, row in enumerate(m)])


def save_box_correction(W: np.ndarray, path: str | Path = BOX_CORRECTION_FILE, decimals: int = 4) -> None:
    """Write ``W`` (rounded to ``decimals``) into ``path`` atomically, keeping the file's other keys."""
    W = np.asarray(W, dtype=float)
    if W.shape != (5, 5) or not np.isfinite(W).all():
        raise ValueError(f"box correction: expected a finite 5 x 5 matrix, got shape {W.shape}")
    path = Path(path)
    doc = read_json(path) if path.is_file() else {}
    doc = {k: v for k, v in doc.items() if k != "matrix"} if isinstance(doc, dict) else {}
    rows = ",\n".join("  [" + ", ".join(f"{round(float(v), decimals):.{decimals}f}" for v in row) + "]" for row in W)
    head = json.dumps(doc, indent=1)[:-2] + ",\n" if doc else "{\n"
    atomic_write_text(path, head + f' "matrix": [\n{rows}\n ]\n}}\n')


BOX_CORRECTION = load_box_correction()


def _visible_extent(pts: np.ndarray, lo_q: float, hi_q: float) -> tuple[np.ndarray, np.ndarray, float]:
    lo = percentile0(pts, lo_q)
    hi = percentile0(pts, hi_q)
    return lo, hi, max(float(hi[2]), 0.005)


def box_features(pts: np.ndarray, camera_pos, lo_q: float = 2.0, hi_q: float = 98.0) -> np.ndarray:
    """(5,) features of the visible points for :data:`BOX_CORRECTION`: [1, sx, sy, top, top * tan], tan the
    horizontal-over-vertical distance from the camera to the visible box centre at its top (how much of the
    back the top hides)."""
    return _extent_features(*_visible_extent(pts, lo_q, hi_q), camera_pos)


def _extent_features(lo: np.ndarray, hi: np.ndarray, top: float, camera_pos) -> np.ndarray:
    cam = np.asarray(camera_pos, float)
    cy = (lo[1] + hi[1]) / 2
    tan = (cy - cam[1]) / max(cam[2] - top, 1e-3)
    return np.array([1.0, hi[0] - lo[0], hi[1] - lo[1], top, top * tan])


def fit_box_correction(features: np.ndarray, targets: np.ndarray, rounds: int = 3) -> np.ndarray:
    """Least squares of (M, 5) :func:`box_features` on (M, 5) corrections (true - visible x_lo, x_hi, y_lo,
    y_hi, top), refitted ``rounds`` times without outliers (residual > max(1 cm, 3 x median): leaky masks)."""
    X, T = np.asarray(features, float), np.asarray(targets, float)
    W = np.zeros((X.shape[1], T.shape[1]))
    for j in range(T.shape[1]):
        keep = np.ones(len(X), bool)
        for _ in range(rounds):
            A = X[keep]
            W[:, j] = np.linalg.solve(A.T @ A + 1e-6 * np.eye(A.shape[1]), A.T @ T[keep, j])
            r = np.abs(X @ W[:, j] - T[:, j])
            keep = r < max(0.01, 3 * float(np.median(r)))
    return W


def object_box(pts: np.ndarray, workspace: Workspace, lo_q: float = 2.0, hi_q: float = 98.0,
               camera_pos=None, correction: np.ndarray | None = None) -> tuple[float, ...]:
    """Normalised 3D box of one object from its visible world points (M, 3).

    The footprint is the robust (2nd-98th percentile) x/y extent of the visible surface; objects rest
    on the table, so the box spans z in [0, top] (the camera does not see the bottom). With
    ``camera_pos`` (world, metres) the extents are completed amodally by the linear ``correction``
    (default :data:`BOX_CORRECTION`, fitted on train): the visible surface misses the object's back and
    its silhouette rim.
    """
    if len(pts) == 0:
        raise ValueError("object has no valid depth pixels")
    return _extent_box(*_visible_extent(pts, lo_q, hi_q), workspace, camera_pos, correction)


def object_boxes(pts: np.ndarray, workspace: Workspace, camera_pos=None, lo_q: float = 2.0, hi_q: float = 98.0,
                 correction: np.ndarray | None = None) -> tuple[tuple[float, ...], tuple[float, ...] | None]:
    """(:func:`object_box` without ``camera_pos``, the same with it (None when ``camera_pos`` is None)): the
    visible and the amodal box of one object from one computation of its visible extent."""
    if len(pts) == 0:
        raise ValueError("object has no valid depth pixels")
    ext = _visible_extent(pts, lo_q, hi_q)
    return _extent_box(*ext, workspace), None if camera_pos is None else _extent_box(*ext, workspace, camera_pos, correction)


def _extent_box(lo: np.ndarray, hi: np.ndarray, top: float, workspace: Workspace, camera_pos=None,
                correction: np.ndarray | None = None) -> tuple[float, ...]:
    lo_, hi_ = np.array([lo[0], lo[1], 0.0]), np.array([hi[0], hi[1], top])
    if camera_pos is not None:
        d = _extent_features(lo, hi, top, camera_pos) @ (BOX_CORRECTION if correction is None else correction)
        lo_[:2] += d[[0, 2]]
        hi_ += d[[1, 3, 4]]
    size = np.maximum(hi_ - lo_, 0.005)
    return workspace.normalise_box((lo_ + hi_) / 2, size)


@dataclass(frozen=True)
class HeightmapSpec:
    """Top-down orthographic heightmap of the workspace: cell size (m) and per-object crop (cells)."""

    cell: float = 0.004
    crop: int = 48  # per-object crop: crop x crop cells centred on the object's box (0.192 m at 4 mm)


def scene_heightmap(points: np.ndarray, valid: np.ndarray, workspace: Workspace, spec: HeightmapSpec = HeightmapSpec(),
                    labels: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray | None]:
    """Top-down orthographic projection: (rows along y, cols along x) max height per cell in metres.

    Row 0 is y = 0 (the robot's edge), column 0 is x = -width/2. With ``labels`` (H, W) int, also
    returns the per-cell label of the highest point (0 = table / empty). One-cell holes are filled
    with a 3x3 max filter (perspective sampling leaves gaps on steep faces).
    """
    import cv2

    H = int(np.ceil(workspace.depth / spec.cell))
    W = int(np.ceil(workspace.width / spec.cell))
    # per pixel (no gather of the valid points first), compared before the cast: the same cells, same order
    col = np.floor((points[..., 0] + workspace.width / 2) / spec.cell)
    row = np.floor(points[..., 1] / spec.cell)
    ok = valid & (col >= 0) & (col < W) & (row >= 0) & (row < H)
    z = np.clip(points[..., 2][ok], 0, None).astype(np.float32)
    flat = row[ok].astype(int) * W + col[ok].astype(int)
    hm = np.zeros(H * W, np.float32)
    np.maximum.at(hm, flat, z)
    lab = None
    if labels is not None:
        lv = labels[ok]
        lab = np.zeros(H * W, np.int32)
        if np.isnan(z).any():  # (no max to compare with) the highest point of a cell, ties: the last one
            order = np.argsort(z, kind="stable")  # later (higher) writes win
            lab[flat[order]] = lv[order]
        else:  # the same without sorting: a cell's points at its max height, in index order (the last one wins)
            top = np.flatnonzero(z == hm[flat])
            lab[flat[top]] = lv[top]
        lab = lab.reshape(H, W)
    hm = hm.reshape(H, W)
    filled = cv2.dilate(hm, np.ones((3, 3), np.uint8))
    empty = hm == 0
    hm = np.where(empty, filled, hm)
    if lab is not None:
        lab_f = cv2.dilate(lab.astype(np.float32), np.ones((3, 3), np.uint8)).astype(np.int32)
        lab = np.where(empty & (lab == 0), lab_f, lab)
    return hm, lab


def crop_origin(box_norm, workspace: Workspace, spec: HeightmapSpec = HeightmapSpec()) -> tuple[int, int]:
    """Top-left (row, col) of the object's crop in the scene heightmap (may lie outside it)."""
    (x, y, _), _ = workspace.metric_box(box_norm)
    c = int(np.floor((x + workspace.width / 2) / spec.cell)) - spec.crop // 2
    r = int(np.floor(y / spec.cell)) - spec.crop // 2
    return r, c


def object_heightmap(hm: np.ndarray, lab: np.ndarray | None, label: int | None, box_norm, workspace: Workspace,
                     spec: HeightmapSpec = HeightmapSpec()) -> np.ndarray:
    """(crop, crop) heightmap centred on the object's box, other objects' cells set to 0 (masked)."""
    r0, c0 = crop_origin(box_norm, workspace, spec)
    out = np.zeros((spec.crop, spec.crop), np.float32)
    H, W = hm.shape
    rs, re = max(r0, 0), min(r0 + spec.crop, H)
    cs, ce = max(c0, 0), min(c0 + spec.crop, W)
    if rs < re and cs < ce:
        patch = hm[rs:re, cs:ce]
        if lab is not None and label is not None:
            patch = np.where(lab[rs:re, cs:ce] == label, patch, 0.0)
        out[rs - r0 : re - r0, cs - c0 : ce - c0] = patch
    return out


def crop_cell_to_world(r: float, c: float, box_norm, workspace: Workspace, spec: HeightmapSpec = HeightmapSpec()):
    """Crop cell (row, col), cell centres at +0.5, -> world (x, y) in metres."""
    r0, c0 = crop_origin(box_norm, workspace, spec)
    return (c0 + c + 0.5) * spec.cell - workspace.width / 2, (r0 + r + 0.5) * spec.cell


def world_to_crop_cell(x: float, y: float, box_norm, workspace: Workspace, spec: HeightmapSpec = HeightmapSpec()):
    r0, c0 = crop_origin(box_norm, workspace, spec)
    return y / spec.cell - r0 - 0.5, (x + workspace.width / 2) / spec.cell - c0 - 0.5


def pixel_to_plane(camera: Camera, uv: np.ndarray, z: float) -> np.ndarray:
    """Image points (N, 2) (pixel-centre convention of :meth:`Camera.project`) -> world points on z = const."""
    uv = np.atleast_2d(np.asarray(uv, float))
    K = camera.K
    d_cam = np.stack([(uv[:, 0] - K[0, 2]) / K[0, 0], (uv[:, 1] - K[1, 2]) / K[1, 1], np.ones(len(uv))], 1)
    d = d_cam @ camera.rotation.T
    o = np.asarray(camera.pos, float)
    t = (z - o[2]) / d[:, 2]
    return o + t[:, None] * d


def world_grasp_angle(camera: Camera, u: float, v: float, img_angle: float, z: float) -> float:
    """Image-plane grasp angle at (u, v) -> closing direction in the world xy-plane, in [0, pi)."""
    p = pixel_to_plane(camera, np.array([[u, v], [u + 10 * np.cos(img_angle), v + 10 * np.sin(img_angle)]]), z)
    d = p[1] - p[0]
    return float(np.arctan2(d[1], d[0]) % np.pi)
