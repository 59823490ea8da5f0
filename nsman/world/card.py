"""Dataset card: ``data/<name>/README.md`` with statistics, a contact sheet of sample scenes beside
their masks (``contact_sheet.png``) and a gallery of one crop per category (``categories.png``)."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from nsman.domain.spatial import HYPER_RELATIONS, RELATIONS
from nsman.scene.dataset import load_meta, read_image, scene_dirs
from nsman.scene.io import atomic_write_text, load_scene


def _palette(n: int = 256) -> np.ndarray:
    rng = np.random.default_rng(3)
    pal = rng.integers(40, 255, (n, 3)).astype(np.uint8)
    pal[0] = 0
    return pal


def _atomic_png(path: Path, img: np.ndarray) -> None:
    import os

    import cv2

    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}.png")
    cv2.imwrite(str(tmp), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    os.replace(tmp, path)


def collect_stats(root: Path, splits) -> dict[str, Any]:
    per_split: dict[str, Any] = {}
    cats, cols, mats, inst = Counter(), Counter(), Counter(), Counter()
    rel_true = np.zeros(len(RELATIONS))
    rel_pairs = 0
    hyper_true = np.zeros(len(HYPER_RELATIONS))
    hyper_triples = 0
    n_obj, quality, graspable, visible_frac = [], [], [], []
    for split, _ in splits:
        dirs = scene_dirs(root, split, must_exist=False)
        per_split[split] = len(dirs)
        for d in dirs:
            sc = load_scene(d / "scene.json")
            n = len(sc)
            n_obj.append(n)
            for o in sc.objects:
                cats[o.category] += 1
                cols[o.color] += 1
                mats[o.material] += 1
                inst[o.instance] += 1
                quality.append(o.grasp.quality if o.grasp else 0.0)
                graspable.append(bool(o.grasp and o.grasp.quality > 0))
            if n >= 2:
                rel_true += sc.relations.reshape(len(RELATIONS), -1).sum(1)
                rel_pairs += n * (n - 1)
            if n >= 3 and split == "train" and len(n_obj) <= 400:
                hyper_true += sc.hyper_relations.reshape(len(HYPER_RELATIONS), -1).sum(1)
                hyper_triples += n * (n - 1) * (n - 2)
            if split == "train" and len(n_obj) <= 200:
                m = read_image(d / "mask.png", "mask")
                ids, counts = np.unique(m, return_counts=True)
                visible_frac.append(float(np.isin([o.id for o in sc.objects], ids).mean()))
    return {
        "scenes": per_split,
        "objects": int(sum(n_obj)),
        "objects_per_scene": {"min": int(min(n_obj, default=0)), "mean": float(np.mean(n_obj) if n_obj else 0),
                              "max": int(max(n_obj, default=0))},
        "categories": dict(sorted(cats.items())),
        "colors": dict(sorted(cols.items())),
        "materials": dict(sorted(mats.items())),
        "instances_used": len(inst),
        "relation_rate": {r: float(v / max(rel_pairs, 1)) for r, v in zip(RELATIONS, rel_true)},
        "hyper_relation_rate": {h: float(v / max(hyper_triples, 1)) for h, v in zip(HYPER_RELATIONS, hyper_true)},
        "grasp": {"mean_quality": float(np.mean(quality) if quality else 0), "graspable_fraction": float(np.mean(graspable) if graspable else 0)},
        "visible_object_fraction": float(np.mean(visible_frac) if visible_frac else 0),
    }


def contact_sheet(dirs: list[Path], cols: int = 3, label: bool = True) -> np.ndarray:
    """Sample scenes, each RGB beside its colourised instance mask, with category names on the mask."""
    import cv2

    pal = _palette()
    tiles = []
    for d in dirs:
        rgb = read_image(d / "rgb.png", "rgb")
        mask = read_image(d / "mask.png", "mask")
        mvis = pal[mask]
        if label:
            sc = load_scene(d / "scene.json")
            for o in sc.objects:
                if o.bbox2d is None:
                    continue
                u0, v0, u1, v1 = o.bbox2d
                cv2.putText(mvis, o.category, (int(u0), max(8, int((v0 + v1) / 2))), cv2.FONT_HERSHEY_PLAIN, 0.7,
                            (255, 255, 255), 1, cv2.LINE_AA)
            cv2.putText(rgb, d.name, (4, 12), cv2.FONT_HERSHEY_PLAIN, 0.8, (255, 255, 255), 1, cv2.LINE_AA)
        tiles.append(np.concatenate([rgb, mvis, np.full((rgb.shape[0], 6, 3), 255, np.uint8)], 1))
    while len(tiles) % cols:
        tiles.append(np.full_like(tiles[0], 255))
    rows = [np.concatenate(tiles[i : i + cols], 1) for i in range(0, len(tiles), cols)]
    rows = [np.concatenate([r, np.full((6, r.shape[1], 3), 255, np.uint8)], 0) for r in rows]
    return np.concatenate(rows, 0)


def category_gallery(root: Path, split: str, size: int = 96, per_row: int = 9) -> tuple[np.ndarray, list[str]]:
    """One crop per category and colour seen (the biggest visible instance), labelled."""
    import cv2

    best: dict[tuple[str, str], tuple[float, Path, tuple]] = {}
    for d in scene_dirs(root, split, must_exist=False)[:300]:
        sc = load_scene(d / "scene.json")
        for o in sc.objects:
            if o.bbox2d is None:
                continue
            u0, v0, u1, v1 = o.bbox2d
            area = (u1 - u0) * (v1 - v0)
            key = (o.category, o.instance)
            if key not in best or area > best[key][0]:
                best[key] = (area, d, o.bbox2d)
    tiles, names = [], []
    for (_cat, name), (_, d, (u0, v0, u1, v1)) in sorted(best.items()):
        rgb = read_image(d / "rgb.png", "rgb")
        pad = 4
        crop = rgb[max(0, int(v0) - pad) : int(v1) + pad, max(0, int(u0) - pad) : int(u1) + pad]
        h, w = crop.shape[:2]
        s = (size - 4) / max(h, w)
        crop = cv2.resize(crop, (max(1, int(w * s)), max(1, int(h * s))), interpolation=cv2.INTER_CUBIC)
        tile = np.full((size + 14, size, 3), 255, np.uint8)
        tile[:crop.shape[0], :crop.shape[1]] = crop
        cv2.putText(tile, name[:16], (2, size + 10), cv2.FONT_HERSHEY_PLAIN, 0.75, (0, 0, 0), 1, cv2.LINE_AA)
        tiles.append(tile)
        names.append(name)
    if not tiles:
        return np.full((size, size, 3), 255, np.uint8), []
    while len(tiles) % per_row:
        tiles.append(np.full_like(tiles[0], 255))
    rows = [np.concatenate(tiles[i : i + per_row], 1) for i in range(0, len(tiles), per_row)]
    return np.concatenate(rows, 0), names


def pick_covering(root: Path, split: str, k: int = 9) -> list[Path]:
    """Greedy: scenes that together show as many categories as possible."""
    dirs = scene_dirs(root, split, must_exist=False)[:400]
    cats = {d: {o.category for o in load_scene(d / "scene.json").objects} for d in dirs}
    chosen, seen = [], set()
    for _ in range(min(k, len(dirs))):
        d = max((d for d in dirs if d not in chosen), key=lambda d: (len(cats[d] - seen), -dirs.index(d)))
        chosen.append(d)
        seen |= cats[d]
    return chosen


def write_card(cfg, root: Path, info: dict[str, Any]) -> dict[str, Any]:
    stats = collect_stats(root, cfg.splits)
    split = next((s for s, n in cfg.splits if n > 0), None)
    sheet_cats: set[str] = set()
    if split is not None:
        chosen = pick_covering(root, split, 9)
        sheet_cats = {o.category for d in chosen for o in load_scene(d / "scene.json").objects}
        _atomic_png(root / "contact_sheet.png", contact_sheet(chosen))
        gallery, _ = category_gallery(root, split)
        _atomic_png(root / "categories.png", gallery)
    stats["contact_sheet_categories"] = len(sheet_cats)
    cat = cfg.catalogue_obj() if hasattr(cfg, "catalogue_obj") else None
    n_inst, n_cat = (len(cat), len(cat.categories)) if cat is not None else (58, 25)
    lines = [
        f"# Dataset `{cfg.name}`",
        "",
        f"Generated by `python scripts/generate_data.py data={cfg.name}` (generator `{load_meta(root).get('generator_version')}`, "
        f"seed {cfg.seed}); MuJoCo renderer, {cfg.width}x{cfg.height} RGB-D, layout modes scattered/crowded "
        f"(crowded fraction {cfg.crowded_fraction}), {cfg.n_objects[0]}-{cfg.n_objects[1]} objects per scene.",
        "Format: DESIGN.md section 3; camera intrinsics and pose in `meta.json`.",
        "",
        "## Statistics",
        "",
        "| split | scenes |", "|---|---|",
        *[f"| {s} | {n} |" for s, n in stats["scenes"].items()],
        "",
        f"- objects: {stats['objects']} (per scene min {stats['objects_per_scene']['min']}, "
        f"mean {stats['objects_per_scene']['mean']:.2f}, max {stats['objects_per_scene']['max']}); "
        f"instances used: {stats['instances_used']} of {n_inst}; categories: {len(stats['categories'])} of {n_cat}",
        f"- objects visible in their scene's mask (first 200 train scenes): {stats['visible_object_fraction']:.3f}",
        f"- grasp annotations: mean quality {stats['grasp']['mean_quality']:.3f}; "
        f"fraction with a feasible top-down grasp (quality > 0): {stats['grasp']['graspable_fraction']:.3f}",
        f"- render time of the last run: {info.get('rendered', 0)} scenes in {info.get('seconds', 0):.1f} s",
        "",
        "Relation rate (fraction of ordered object pairs for which the relation holds):",
        "",
        "| " + " | ".join(stats["relation_rate"]) + " |",
        "|" + "---|" * len(stats["relation_rate"]),
        "| " + " | ".join(f"{v:.3f}" for v in stats["relation_rate"].values()) + " |",
        "",
        "Hyper-relation rate (ordered triples, first 400 train scenes): "
        + ", ".join(f"{k} {v:.3f}" for k, v in stats["hyper_relation_rate"].items()),
        "",
        "| category | objects |", "|---|---|", *[f"| {k} | {v} |" for k, v in stats["categories"].items()],
        "",
        "| colour | objects |", "|---|---|", *[f"| {k} | {v} |" for k, v in stats["colors"].items()],
        "",
        "| material | objects |", "|---|---|", *[f"| {k} | {v} |" for k, v in stats["materials"].items()],
        "",
        "## Samples",
        "",
        f"`contact_sheet.png`: scenes chosen to cover the categories ({len(sheet_cats)} of {n_cat} shown), each RGB beside its "
        "instance mask labelled with the category names. `categories.png`: the largest crop of every instance seen.",
        "",
        "![contact sheet](contact_sheet.png)",
        "",
        "![categories](categories.png)",
        "",
    ]
    atomic_write_text(root / "README.md", "\n".join(lines))
    atomic_write_text(root / "stats.json", json.dumps(stats, indent=1) + "\n")
    return stats
