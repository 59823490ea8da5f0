"""Export a generated dataset of HOTS-catalogue scenes (``data=hots_sim``) in the released HOTS layout.

``export_hots(data/hots_sim)`` writes ``data/hots_sim/HOTS_v1/``, the layout :mod:`nsman.data.hots` reads
(``hots_root=data/hots_sim`` finds it), so the stand-in domain and the real HOTS go through one loader::

    HOTS_v1/scene/RGB/<s>.png                                     the scene's rgb.png, as rendered
    HOTS_v1/scene/ObjectDetection/Annotations/<s>.xml             VOC (labelme2voc's schema), one <object> per
                                                                  instance, xmin..ymax the last inclusive pixel
    HOTS_v1/scene/ObjectDetection/class_names.txt                 _background_, then the 46 catalogue names:
                                                                  class id = HOTS catalogue ID (1..46)
    HOTS_v1/scene/SemanticSegmentation/SegmentationClass/<s>.npy  int32 H x W, 0 = background, class ids
    HOTS_v1/scene/InstanceSegmentation/SegmentationObject/<s>.npy int32 H x W, 0 = background, the scene.json ids
    HOTS_v1/scene/Depth/<s>.npy                                   uint16 H x W millimetres (0 = no return)
    HOTS_v1/object/{train,test}/<instance>/<s>_<id>.png           a crop per visible object (box + margin)
    HOTS_v1/index.json                                            our addition: HOTS name -> generated scene, its
                                                                  split, the loader's split, objects kept / dropped

Scene names follow HOTS's ``<kind>_<n>_top_raw_0`` (kind = table | kitchen | office | mix: the table surface
the look gave the scene, :meth:`nsman.world.looks.SceneLook.kind_of`; SynHOTS's look has one, ``table``).
Splits: the generator's ``train`` is HOTS's fine-tune split and ``val`` / ``gen_test`` its test split
(:data:`SPLIT_MAP`). The loader splits scenes by a seeded rule on their names
(:func:`nsman.data.hots.hots_splits`), so the names are handed out to make that rule return the generator's
split: within each kind, the names the rule puts in ``finetune`` go to the kind's fine-tune scenes. That works
whenever each kind holds the number of fine-tune scenes the rule's quota gives it, as ``hots_sim`` does
(22 + 86 scenes, kinds in turn); otherwise ``index.json`` says ``"splits_match": false`` and each scene's own
split stays recorded there.

An object with fewer than ``min_pixels`` visible pixels is left out of the maps, the XML and the crops (HOTS
annotates what is visible; the loader would warn about it) and listed under ``dropped`` in index.json.
The tree is written beside the target and renamed into place, so a killed export leaves the old one whole.

CLI: ``python -m nsman.data.hots_export data/hots_sim [--out DIR]`` (also run by ``scripts/generate_data.py``
for a preset with ``export: hots``).
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any
from xml.sax.saxutils import escape

import numpy as np

from nsman.checkpoint import ConfigError, InputError
from nsman.data.format_problems import errors, raise_on_errors
from nsman.data.hots import (
    CLASS_DIR,
    CLASS_NAMES,
    DEPTH_DIR,
    INSTANCE_DIR,
    MIN_PIXELS,
    RGB_DIR,
    XML_DIR,
    hots_splits,
    validate_hots,
)
from nsman.domain.catalogue import Catalogue, hots
from nsman.scene.dataset import load_meta, read_image, scene_dirs
from nsman.scene.io import atomic_write_text, load_scene

log = logging.getLogger(__name__)

SPLIT_MAP: dict[str, str] = {"train": "finetune", "val": "test", "gen_test": "test"}
CROP_SPLIT = {"finetune": "train", "test": "test"}  # object/<split>/ of a scene's crops
EXPORTS = ("hots",)
CROP_MARGIN = 4  # pixels around an object's box in its crop


def hots_name(kind: str, number: int) -> str:
    return f"{kind}_{number}_top_raw_0"


def _index_of(scene_id: str) -> int:
    tail = scene_id.rsplit("_", 1)[-1]
    if not tail.isdigit():
        raise ConfigError(f"scene {scene_id!r}: expected a generated scene id <split>_<index>")
    return int(tail)


def assign_names(scenes: list[tuple[str, str, int, str]], seed: int = 0,
                 split_map: Mapping[str, str] = SPLIT_MAP) -> tuple[dict[str, tuple[str, str]], bool]:
    """HOTS names for scenes ``(split, scene_id, index, kind)``: ``{name: (split, scene_id)}`` and whether
    :func:`nsman.data.hots.hots_splits` (with ``seed``) gives every scene its own split (module docstring)."""
    by_kind: dict[str, list[tuple[str, str, int, str]]] = {}
    for sc in scenes:
        by_kind.setdefault(sc[3], []).append(sc)
    names = {k: [hots_name(k, j) for j in range(1, len(v) + 1)] for k, v in by_kind.items()}
    rule = set(hots_splits([n for v in names.values() for n in v], seed=seed)["finetune"])  # the loader's call
    out: dict[str, tuple[str, str]] = {}
    match = True
    for kind, members in sorted(by_kind.items()):
        number = lambda n: int(n.split("_")[1])  # noqa: E731
        ft_names = sorted((n for n in names[kind] if n in rule), key=number)
        test_names = sorted((n for n in names[kind] if n not in rule), key=number)
        ft = sorted((s for s in members if split_map[s[0]] == "finetune"), key=lambda s: (s[0], s[2]))
        test = sorted((s for s in members if split_map[s[0]] != "finetune"), key=lambda s: (s[0], s[2]))
        match &= len(ft) == len(ft_names)
        for name, (split, sid, _, _) in zip(ft_names + test_names, ft + test):
            out[name] = (split, sid)
    return out, match


def voc_xml(name: str, width: int, height: int, objects: list[tuple[str, tuple[int, int, int, int]]]) -> str:
    """labelme2voc's VOC annotation; boxes (x0, y0, x1, y1) with x1, y1 exclusive are written inclusive."""
    objs = "".join(
        f"  <object>\n    <name>{escape(n)}</name>\n    <pose></pose>\n    <truncated></truncated>\n"
        f"    <difficult></difficult>\n    <bndbox>\n      <xmin>{x0}</xmin>\n      <ymin>{y0}</ymin>\n"
        f"      <xmax>{x1 - 1}</xmax>\n      <ymax>{y1 - 1}</ymax>\n    </bndbox>\n  </object>\n"
        for n, (x0, y0, x1, y1) in objects)
    return (f"<annotation>\n  <folder></folder>\n  <filename>{escape(name)}.png</filename>\n  <database></database>\n"
            f"  <annotation></annotation>\n  <image></image>\n  <size>\n    <height>{height}</height>\n"
            f"    <width>{width}</width>\n    <depth>3</depth>\n  </size>\n  <segmented></segmented>\n{objs}"
            "</annotation>\n")


def _write_png(path: Path, rgb: np.ndarray) -> None:
    import cv2

    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
        raise OSError(f"{path}: could not write PNG")


def _export_scene(src: Path, name: str, hots_split: str, base: Path, class_id: Mapping[str, int],
                  min_pixels: int, crops: bool) -> dict[str, Any]:
    scene = load_scene(src / "scene.json")
    mask = read_image(src / "mask.png", "mask")
    h, w = mask.shape
    cls = np.zeros((h, w), np.int32)
    inst = np.zeros((h, w), np.int32)
    boxes, kept, dropped = [], [], []
    rgb = read_image(src / "rgb.png", "rgb") if crops else None
    for o in scene.objects:
        if o.instance not in class_id:
            raise ConfigError(f"{src / 'scene.json'}: object {o.id} is {o.instance!r}, not a HOTS catalogue instance; "
                              "the HOTS export needs a dataset generated with data.catalogue=hots")
        sel = mask == o.id
        if int(sel.sum()) < min_pixels:
            dropped.append(o.id)
            continue
        cls[sel], inst[sel] = class_id[o.instance], o.id
        ys, xs = np.nonzero(sel)
        box = (int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1)
        boxes.append((o.instance, box))
        kept.append(o.id)
        if rgb is not None:
            x0, y0, x1, y1 = box
            m = CROP_MARGIN
            crop = rgb[max(0, y0 - m): min(h, y1 + m), max(0, x0 - m): min(w, x1 + m)]
            _write_png(base / "object" / CROP_SPLIT[hots_split] / o.instance / f"{name}_{o.id}.png", crop)
    scene_dir = base / "scene"
    (scene_dir / RGB_DIR).mkdir(parents=True, exist_ok=True)
    shutil.copyfile(src / "rgb.png", scene_dir / RGB_DIR / f"{name}.png")
    for sub, arr in ((CLASS_DIR, cls), (INSTANCE_DIR, inst), (DEPTH_DIR, read_image(src / "depth.png", "depth"))):
        (scene_dir / sub).mkdir(parents=True, exist_ok=True)
        np.save(scene_dir / sub / f"{name}.npy", arr)
    (scene_dir / XML_DIR).mkdir(parents=True, exist_ok=True)
    (scene_dir / XML_DIR / f"{name}.xml").write_text(voc_xml(name, w, h, boxes), encoding="utf-8")
    return {"objects": kept, "dropped": dropped}


def export_hots(dataset_dir: str | Path, out: str | Path | None = None, *, seed: int = 0, crops: bool = True,
                min_pixels: int = MIN_PIXELS, split_map: Mapping[str, str] = SPLIT_MAP, validate: bool = True,
                catalogue: Catalogue | None = None) -> dict[str, Any]:
    """Write ``dataset_dir``'s scenes in the HOTS layout at ``out`` (default ``<dataset_dir>/HOTS_v1``).

    ``seed`` is the seed the loader's :func:`~nsman.data.hots.hots_splits` will be called with (its default 0).
    With ``validate`` the written tree is checked by :func:`~nsman.data.hots.validate_hots`; an error there is
    a DataFormatError. Returns a summary (root, scenes per HOTS split, crops, splits_match, problems, seconds)."""
    t0 = time.time()
    root = Path(dataset_dir)
    out = Path(out) if out is not None else root / "HOTS_v1"
    meta = load_meta(root)
    cat = catalogue or hots()
    class_id = {i.name: k for k, i in enumerate(cat, 1)}
    from nsman.world.looks import get_look

    look = get_look(str((meta.get("scene_look") or {}).get("name", "synhots")))
    splits = meta.get("splits") if isinstance(meta.get("splits"), dict) else {}
    for s in splits:
        if s not in split_map:
            raise ConfigError(f"{root / 'meta.json'}: split {s!r} has no HOTS split (known: {', '.join(split_map)})")
    scenes = []
    for split, n in splits.items():
        if not n:
            continue
        for d in scene_dirs(root, split, meta=meta):
            index = _index_of(d.name)
            scenes.append((split, d.name, index, look.kind_of(index)))
    if not scenes:
        raise InputError(f"{root}: no scenes to export")
    names, match = assign_names(scenes, seed, split_map)
    loader_finetune = set(hots_splits(list(names), seed=seed)["finetune"])
    if not match:
        log.warning("%s: the kinds' fine-tune counts differ from hots_splits' quota; the loader's finetune / test "
                    "split differs from the generator's (index.json keeps each scene's own split)", out)

    tmp = out.parent / f".{out.name}.tmp-{os.getpid()}"
    if tmp.exists():
        shutil.rmtree(tmp)
    (tmp / "scene" / CLASS_NAMES[0]).parent.mkdir(parents=True, exist_ok=True)
    (tmp / "scene" / CLASS_NAMES[0]).write_text("\n".join(["_background_", *class_id]) + "\n", encoding="utf-8")
    index: dict[str, Any] = {}
    n_crops = 0
    for name in sorted(names):
        split, sid = names[name]
        hots_split = split_map[split]
        rec = _export_scene(root / "scenes" / split / sid, name, hots_split, tmp, class_id, min_pixels, crops)
        n_crops += len(rec["objects"]) if crops else 0
        index[name] = {"split": split, "scene_id": sid, "hots_split": hots_split,
                       "loader_split": "finetune" if name in loader_finetune else "test", "kind": name.split("_", 1)[0],
                       **rec}
    atomic_write_text(tmp / "index.json", json.dumps({
        "format": "the released HOTS layout (nsman.data.hots); index.json is ours",
        "source": str(root), "dataset": meta.get("name"), "look": look.name, "hots_splits_seed": seed,
        "split_map": dict(split_map), "splits_match": match, "scenes": index}, indent=1) + "\n")
    if out.exists():
        old = out.parent / f".{out.name}.old-{os.getpid()}"
        os.rename(out, old)
        os.rename(tmp, out)
        shutil.rmtree(old)
    else:
        os.rename(tmp, out)

    summary: dict[str, Any] = {
        "root": str(out), "scenes": len(names), "crops": n_crops, "splits_match": match,
        "finetune": sum(v["hots_split"] == "finetune" for v in index.values()),
        "test": sum(v["hots_split"] == "test" for v in index.values()),
        "dropped_objects": sum(len(v["dropped"]) for v in index.values()),
    }
    if validate:
        problems = validate_hots(out, catalogue=cat)
        raise_on_errors(problems)
        summary["problems"] = {"errors": len(errors(problems)), "warnings": len(problems) - len(errors(problems))}
    summary["seconds"] = time.time() - t0
    return summary


def export_from_config(cfg: Mapping[str, Any], info: Mapping[str, Any] | None = None) -> dict[str, Any] | None:
    """``scripts/generate_data.py``'s hook: export when the data preset says ``export: hots`` and every scene is
    there (a shard that finished early leaves it to the last one)."""
    export = (cfg.get("data") or {}).get("export")
    if not export:
        return None
    if export not in EXPORTS:
        raise ConfigError(f"data.export: {export!r} is not one of {', '.join(EXPORTS)}")
    if info is not None and info.get("missing"):
        log.info("HOTS export skipped: %d scenes of other shards missing", info["missing"])
        return None
    summary = export_hots(cfg["out_dir"])
    log.info("HOTS export: %s (%d scenes: %d finetune, %d test; %d crops) in %.1f s", summary["root"],
             summary["scenes"], summary["finetune"], summary["test"], summary["crops"], summary["seconds"])
    return summary


def main(argv: list[str] | None = None) -> int:
    import argparse
    import sys

    from nsman.checkpoint import exit_on_input_error

    ap = argparse.ArgumentParser(prog="python -m nsman.data.hots_export", description=__doc__.split("\n", 1)[0])
    ap.add_argument("dataset", help="a generated dataset folder, e.g. data/hots_sim")
    ap.add_argument("--out", default=None, help="where to write (default <dataset>/HOTS_v1)")
    ap.add_argument("--no-crops", action="store_true")
    args = ap.parse_args(argv)
    with exit_on_input_error():
        s = export_hots(args.dataset, args.out, crops=not args.no_crops)
    print(json.dumps(s, indent=1), file=sys.stdout)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
