"""Refit ``nsman.perception.geometry.BOX_CORRECTION`` (amodal completion of the visible 3D box extents).

    python scripts/fit_box_correction.py [--dataset data/mini] [--split train] [--max-scenes N]
                                         [--eval-split val] [--write]

For every scene of ``--split``: the depth segmenter (``SceneEncoder(...).segment``, default parameters)
-> detections, matched to the ground-truth objects by mask IoU (``matching.match``, Hungarian, IoU >= 0.5,
all ground-truth ids); each matched detection with >= 3 valid depth pixels gives one pair
(``geometry.box_features`` of its visible world points, the correction true - visible of
[x_lo, x_hi, y_lo, y_hi, top]), ground truth = the scene.json box in metres. The camera (its position
enters the features) comes from the dataset's meta.json. ``geometry.fit_box_correction`` fits the 5 x 5
matrix; it is printed in the format of the constant with its max abs difference from the committed one,
and the box centre / size error (cm, as in ``eval.py task=perception``) of the matched detections of
``--eval-split`` with the visible box, the committed constant and the refit. ``--write`` replaces the
matrix in nsman/perception/data/box_correction.json (atomically; the file geometry.py reads, no code is
rewritten).
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from nsman.perception import geometry
from nsman.perception.geometry import box_features, fit_box_correction, object_box, world_points
from nsman.perception.matching import gt_masks, match
from nsman.perception.scene_encoder import SceneEncoder
from nsman.scene.dataset import camera_from_meta, load_meta, read_rgbd, scene_dirs, workspace_from_meta
from nsman.scene.graph import Workspace
from nsman.scene.io import load_scene


@dataclass
class MatchedDetection:
    """One detection matched to a ground-truth object: its visible world points (M, 3) and the true box (metres)."""

    scene_id: str
    object_id: int
    points: np.ndarray
    gt_lo: np.ndarray  # (3,) true box corner, metres
    gt_hi: np.ndarray


def collect_matched(dataset_dir: Path, split: str, max_scenes: int | None = None, progress: bool = True,
                    segmentation: dict | None = None) -> tuple[list[MatchedDetection], int]:
    """The matched detections of a split (depth segmentation unless ``segmentation`` says otherwise) and the
    number of scenes read."""
    from tqdm import tqdm

    meta = load_meta(dataset_dir)
    camera, ws = camera_from_meta(meta), workspace_from_meta(meta)
    dirs = scene_dirs(dataset_dir, split, max_scenes)
    enc = SceneEncoder({"segmentation": segmentation or {"name": "depth"}, "encoder": {"name": "none"},
                        "grasp": {"name": "none"}}, workspace=ws)
    out = []
    for d in tqdm(dirs, desc=f"segment {split}", unit="scene", disable=not progress):
        rgb, depth, mask = read_rgbd(d, with_mask=True)
        gt = load_scene(d / "scene.json")
        seg = enc.segment(rgb, depth, camera, gt_mask=mask)
        pts, valid = world_points(depth, camera)
        ids = [o.id for o in gt.objects]
        oid, _, _ = match(seg.masks, gt_masks(mask, ids), ids)
        for k, m in enumerate(seg.masks):
            p = pts[m & valid]
            if oid[k] < 0 or len(p) < 3:
                continue
            gc, gs = ws.metric_box(gt.objects[gt.index_of[int(oid[k])]].box)
            out.append(MatchedDetection(gt.scene_id or d.name, int(oid[k]), p.astype(np.float64), gc - gs / 2, gc + gs / 2))
    return out, len(dirs)


def training_pairs(dets: list[MatchedDetection], camera_pos, lo_q: float = 2.0, hi_q: float = 98.0):
    """-> (M, 5) features, (M, 5) targets: true - visible [x_lo, x_hi, y_lo, y_hi, top] (the inverse of how
    :func:`geometry.object_box` applies the correction)."""
    X, T = [], []
    for d in dets:
        lo, hi, top = geometry._visible_extent(d.points, lo_q, hi_q)
        X.append(box_features(d.points, camera_pos, lo_q, hi_q))
        T.append([d.gt_lo[0] - lo[0], d.gt_hi[0] - hi[0], d.gt_lo[1] - lo[1], d.gt_hi[1] - hi[1], d.gt_hi[2] - top])
    return np.asarray(X, float).reshape(-1, 5), np.asarray(T, float).reshape(-1, 5)


def fit(dets: list[MatchedDetection], camera_pos) -> np.ndarray:
    """The (5, 5) correction fitted on the matched detections."""
    X, T = training_pairs(dets, camera_pos)
    if len(X) < X.shape[1]:
        raise ValueError(f"only {len(X)} matched detections: too few to fit a 5 x 5 correction")
    return fit_box_correction(X, T)


def format_matrix(W: np.ndarray) -> str:
    """The matrix as the ``np.array([...])`` literal of geometry.py (4 decimals)."""
    rows = ",\n".join("    [" + ", ".join(f"{v:.4f}" for v in row) + "]" for row in W)
    return f"np.array([\n{rows},\n])"


def box_errors(dets: list[MatchedDetection], ws: Workspace, camera_pos=None, correction=None) -> tuple[float, float]:
    """Mean box centre error (cm, Euclidean) and size error (cm, mean over x/y/z) of :func:`object_box`
    (visible box when ``camera_pos`` is None), as in ``nsman.eval.perception``."""
    cen, size = [], []
    for d in dets:
        pc, ps = ws.metric_box(object_box(d.points, ws, camera_pos=camera_pos, correction=correction))
        gc, gs = (d.gt_lo + d.gt_hi) / 2, d.gt_hi - d.gt_lo
        cen.append(np.linalg.norm(pc - gc) * 100)
        size.append(np.abs(ps - gs).mean() * 100)
    return float(np.mean(cen)), float(np.mean(size))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dataset", default="data/mini", help="dataset folder (meta.json, scenes/<split>/)")
    ap.add_argument("--split", default="train", help="split to fit on")
    ap.add_argument("--max-scenes", type=int, default=None, help="first N scenes of each split (default: all)")
    ap.add_argument("--eval-split", default="val", help="split for the box error comparison ('none': skip)")
    ap.add_argument("--write", action="store_true", help="write the refit into nsman/perception/data/box_correction.json")
    ap.add_argument("--no-progress", action="store_true")
    a = ap.parse_args(argv)
    ds = Path(a.dataset)
    try:
        if not ds.is_dir():
            raise FileNotFoundError(f"{ds}: no such dataset folder")
        meta = load_meta(ds)
        camera, ws = camera_from_meta(meta), workspace_from_meta(meta)
        scene_dirs(ds, a.split)  # fail before any work when the split is missing
        if a.eval_split != "none":
            scene_dirs(ds, a.eval_split)
        t0 = time.perf_counter()
        train, n_train = collect_matched(ds, a.split, a.max_scenes, not a.no_progress)
        t_collect = time.perf_counter() - t0
        t0 = time.perf_counter()
        W = fit(train, camera.pos)
        t_fit = time.perf_counter() - t0
    except (FileNotFoundError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    diff = np.abs(W - geometry.BOX_CORRECTION)
    row, col = np.unravel_index(diff.argmax(), diff.shape)
    print(f"\nfitted on {ds} {a.split}: {n_train} scenes, {len(train)} matched detections, camera at "
          f"{tuple(round(float(v), 4) for v in camera.pos)} (segmentation {t_collect:.1f} s, fit {t_fit:.3f} s)")
    print("BOX_CORRECTION = " + format_matrix(W))
    print(f"max |fitted - committed BOX_CORRECTION| = {diff.max():.5f} (at row {row}, col {col}); after rounding to 4 decimals: "
          f"{np.abs(np.round(W, 4) - geometry.BOX_CORRECTION).max():.5f}")
    if a.eval_split != "none":
        t0 = time.perf_counter()
        ev, n_ev = collect_matched(ds, a.eval_split, a.max_scenes, not a.no_progress)
        print(f"\nbox error on {a.eval_split} ({n_ev} scenes, {len(ev)} matched detections; centre / size cm, mean):")
        for name, kw in (("visible box", {}), ("committed BOX_CORRECTION", {"camera_pos": camera.pos}),
                         ("refit", {"camera_pos": camera.pos, "correction": W})):
            c, s = box_errors(ev, ws, **kw)
            print(f"  {name:26s} {c:.3f} / {s:.3f}")
        print(f"  ({time.perf_counter() - t0:.1f} s)")
    if a.write:
        geometry.save_box_correction(W)
        print(f"\nwrote the refit into {geometry.BOX_CORRECTION_FILE}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
