"""``python eval.py task=perception data=mini [split=val]``: the scene encoder against the simulator's ground truth.

Tables (Markdown):

1. Segmentation, per backend (``depth``; ``maskrcnn`` when its checkpoint exists): recall and
   precision of instance masks at IoU >= 0.5 (Hungarian matching), mean IoU of the matches. Ground
   truth = the objects with at least ``min_gt_area`` visible pixels.
2. 3D boxes from depth: centre and size error (cm, metric robot-base frame) of matched detections,
   for each segmentation backend and for the ground-truth masks (box estimation alone).
3. Grasps: rectangle metric (IoU > 0.25 and angle within 30 degrees, rectangles in the table plane)
   against the analytic annotations of scene.json, on objects whose annotation is feasible
   (quality > 0), crops from the ground-truth masks: GR-ConvNet (``grasp_ckpt``) and, as a
   reference, the analytic planner run on the visible depth points only.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from nsman.perception.grasping import annotated_grasp, rectangle_match
from nsman.perception.matching import gt_masks, match
from nsman.perception.scene_encoder import SceneEncoder
from nsman.scene.dataset import camera_from_meta, load_meta, read_rgbd, scene_dirs, workspace_from_meta
from nsman.scene.io import load_scene


def _missing(path: str, cmd: str) -> str:
    return f"{path}: missing; train it with `{cmd}`"


def run(cfg: Any) -> dict:
    from tqdm import tqdm

    t = cfg.task
    torch.set_num_threads(int(t.get("threads", 1)))
    dataset_dir = Path(cfg.paths.dataset_dir)
    meta = load_meta(dataset_dir)
    camera, ws = camera_from_meta(meta), workspace_from_meta(meta)
    split = cfg.get("split", "val")
    dirs = scene_dirs(dataset_dir, split, t.get("limit"))
    min_area = int(t.get("min_gt_area", 40))
    base = {"encoder": {"name": "none"}, "grasp": {"name": "none"}}
    backends: dict[str, SceneEncoder] = {}
    notes = []
    for name in t.segmentation:
        params = dict(t.get("segmentation_params", {}).get(name, {}) or {})
        try:
            backends[name] = SceneEncoder({**base, "segmentation": {"name": name, **params}}, workspace=ws)
        except FileNotFoundError as e:
            notes.append(f"segmentation {name}: skipped ({e})")
    gt_enc = SceneEncoder({**base, "segmentation": {"name": "gt", "min_area": min_area}}, workspace=ws)
    grconv = None
    if t.get("grasp_ckpt") and Path(t.grasp_ckpt).is_file():
        grconv = SceneEncoder({"encoder": {"name": "none"}, "segmentation": {"name": "gt"},
                               "grasp": {"name": "grconvnet", "ckpt": t.grasp_ckpt},
                               "heightmap": dict(t.get("heightmap", {}) or {})}, workspace=ws)
    else:
        notes.append("grasp grconvnet: skipped (" + _missing(str(t.get("grasp_ckpt")), "python train.py stage=grasp data=" + str(cfg.data.name)) + ")")
    analytic = SceneEncoder({"encoder": {"name": "none"}, "segmentation": {"name": "gt"}, "grasp": {"name": "analytic"}},
                            workspace=ws) if t.get("analytic_reference", True) else None

    seg_stats = {n: {"tp": 0, "n_pred": 0, "n_gt": 0, "iou": [], "centre": [], "size": [], "sec": 0.0} for n in [*backends, "gt"]}
    grasp_stats = {"grconvnet": [], "analytic (visible points)": []}
    for d in tqdm(dirs, desc=f"perception {split}", unit="scene", disable=not t.get("progress", True)):
        rgb, depth, mask = read_rgbd(d, with_mask=True)
        gt = load_scene(d / "scene.json")
        ids = [o.id for o in gt.objects if (mask == o.id).sum() >= min_area]
        gm = gt_masks(mask, ids)
        for name, enc in [*backends.items(), ("gt", gt_enc)]:
            t0 = time.perf_counter()
            s = enc.encode(rgb, depth, camera, gt_mask=mask)
            st = seg_stats[name]
            st["sec"] += time.perf_counter() - t0
            m, iou, _ = match(s.masks, gm, ids, 0.5)
            st["tp"] += int((m >= 0).sum())
            st["n_pred"] += len(s)
            st["n_gt"] += len(ids)
            for i in np.nonzero(m >= 0)[0]:
                st["iou"].append(float(iou[i]))
                pc, ps = ws.metric_box(s.objects[i].box)
                gc, gs = ws.metric_box(gt.objects[gt.index_of[int(m[i])]].box)
                st["centre"].append(float(np.linalg.norm(pc - gc)) * 100)
                st["size"].append(float(np.abs(ps - gs).mean()) * 100)
        for key, enc in (("grconvnet", grconv), ("analytic (visible points)", analytic)):
            if enc is None:
                continue
            s = enc.encode(rgb, depth, camera, gt_mask=mask)
            for i, oid in enumerate(s.gt_ids):
                ann = annotated_grasp(camera, gt.objects[gt.index_of[int(oid)]])
                if ann is None or ann[4] <= 0:
                    continue
                grasp_stats[key].append(bool(rectangle_match(s.grasps[i], ann)))

    results: dict[str, Any] = {"split": split, "scenes": len(dirs), "segmentation": {}, "grasp": {}}
    print(f"\n## Perception on {cfg.data.name} {split} ({len(dirs)} scenes)\n")
    print(f"Segmentation (mask IoU >= 0.5, Hungarian; ground truth: objects with >= {min_area} visible px)\n")
    print("| segmentation | GT objects | detections | recall | precision | mean IoU (matched) | box centre error cm (mean / median) | box size error cm | s/scene |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, st in seg_stats.items():
        rec = st["tp"] / max(st["n_gt"], 1)
        prec = st["tp"] / max(st["n_pred"], 1)
        r = {"recall": rec, "precision": prec, "mean_iou": float(np.mean(st["iou"])) if st["iou"] else 0.0,
             "box_centre_cm_mean": float(np.mean(st["centre"])) if st["centre"] else float("nan"),
             "box_centre_cm_median": float(np.median(st["centre"])) if st["centre"] else float("nan"),
             "box_size_cm_mean": float(np.mean(st["size"])) if st["size"] else float("nan"),
             "n_gt": st["n_gt"], "n_pred": st["n_pred"], "sec_per_scene": st["sec"] / max(len(dirs), 1)}
        results["segmentation"][name] = r
        label = name if name != "gt" else "gt (simulator masks: boxes only)"
        print(f"| {label} | {st['n_gt']} | {st['n_pred']} | {100 * rec:.1f}% | {100 * prec:.1f}% | {r['mean_iou']:.3f} | "
              f"{r['box_centre_cm_mean']:.2f} / {r['box_centre_cm_median']:.2f} | {r['box_size_cm_mean']:.2f} | {r['sec_per_scene']:.2f} |")
    print("\nGrasps vs analytic annotations (rectangle metric: IoU > 0.25, angle < 30 deg; feasible annotations, GT masks)\n")
    print("| grasp backend | objects | accuracy |")
    print("|---|---|---|")
    for key, hits in grasp_stats.items():
        if not hits:
            continue
        acc = float(np.mean(hits))
        results["grasp"][key] = {"accuracy": acc, "n": len(hits)}
        print(f"| {key} | {len(hits)} | {100 * acc:.1f}% |")
    for n in notes:
        print(f"\nnote: {n}")
    results["notes"] = notes
    return results
