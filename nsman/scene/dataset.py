"""The dataset folder (DESIGN.md section 3), read in one place.

    data/<name>/meta.json                          catalogue, camera, workspace, generator version, seed
    data/<name>/scenes/<split>/<scene_id>/         rgb.png, depth.png (uint16 mm), mask.png (ids), scene.json
    data/<name>/questions/<split>.jsonl            question records

:mod:`nsman.world.dataset` writes this layout (atomically); everything that reads it (perception,
the question engine, feature extraction, datamodules, evaluation, the dataset card) goes through
the functions here. Every reader validates and names the file and field of a problem: the errors
derive from :class:`nsman.checkpoint.InputError`, so entry points print them in one line.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from nsman.checkpoint import InputError, MissingInput
from nsman.scene.camera import Camera
from nsman.scene.graph import SceneGraph, Workspace
from nsman.scene.io import SceneValidationError, finite_numbers, load_scene, parse_json, read_json, read_text

META = "meta.json"
SCENE_FILES = ("rgb.png", "depth.png", "mask.png", "scene.json")
GENERATE = "generate the dataset: python scripts/generate_data.py data=<name>"


class ImageError(InputError, ValueError):
    """A scene image is missing or unreadable; the message names its path."""


class QuestionDataError(InputError, ValueError):
    """A question file is missing or a record lacks a field; the message names the file and record."""


# ---------------------------------------------------------------------------------------- layout
def scene_id(split: str, index: int) -> str:
    return f"{split}_{index:06d}"


def split_dir(dataset_dir: str | Path, split: str) -> Path:
    return Path(dataset_dir) / "scenes" / split


def scene_dir(dataset_dir: str | Path, split: str, sid: str) -> Path:
    return split_dir(dataset_dir, split) / sid


def questions_path(dataset_dir: str | Path, split: str) -> Path:
    return Path(dataset_dir) / "questions" / f"{split}.jsonl"


def scene_dirs(dataset_dir: str | Path, split: str, limit: int | None = None, must_exist: bool = True,
               meta: dict | None = None) -> list[Path]:
    """The scene folders of a split, sorted (hidden / temporary folders skipped).

    With the dataset's ``meta`` (:func:`load_meta`), the folders must be exactly the ``meta["splits"][split]``
    scenes it records (SceneValidationError naming the missing and unexpected ones), so that a deleted
    scene folder is not silently left out."""
    root = split_dir(dataset_dir, split)
    if not root.is_dir() and must_exist:
        raise MissingInput(f"{root}: no such split folder ({GENERATE})")
    dirs = sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith(".")) if root.is_dir() else []
    n = (meta or {}).get("splits", {}).get(split) if isinstance((meta or {}).get("splits"), dict) else None
    if n is not None:
        names, expected = [d.name for d in dirs], [scene_id(split, i) for i in range(int(n))]
        if names != expected:
            extra, missing = sorted(set(names) - set(expected)), sorted(set(expected) - set(names))
            raise SceneValidationError(f"{root}: meta.json records {n} scenes; missing {missing[:5]}, "
                                       f"unexpected {extra[:5]} ({GENERATE}, which resumes)")
    return dirs[:limit] if limit else dirs


# ---------------------------------------------------------------------------------------- meta
def load_meta(dataset_dir: str | Path) -> dict:
    path = Path(dataset_dir) / META
    if not path.is_file():
        raise MissingInput(f"{path}: no such file ({GENERATE})")
    meta = read_json(path)
    if not isinstance(meta, dict):
        raise SceneValidationError(f"{path}: expected a JSON object at the top level")
    return meta


def camera_from_meta(meta: dict) -> Camera:
    """The dataset camera (intrinsics + pose) from meta.json's ``camera`` block; a missing or malformed
    field is a SceneValidationError naming it."""
    c = meta.get("camera")
    if not isinstance(c, dict):
        raise SceneValidationError("meta.json: camera: missing")
    for k in ("width", "height", "position", "target", "fovy_deg"):
        if k not in c:
            raise SceneValidationError(f"meta.json: camera.{k}: missing")
    width, height = (c[k] for k in ("width", "height"))
    if any(isinstance(v, bool) or not isinstance(v, int) or v <= 0 for v in (width, height)):
        raise SceneValidationError(f"meta.json: camera.width/height: expected positive integers, got {width!r}, {height!r}")
    cam = replace(Camera(), width=width, height=height, pos=finite_numbers(c["position"], 3, "meta.json: camera.position"),
                  target=finite_numbers(c["target"], 3, "meta.json: camera.target"),
                  fovy=finite_numbers([c["fovy_deg"]], 1, "meta.json: camera.fovy_deg")[0])
    if abs(cam.fy - float(c.get("fy", cam.fy))) > 1e-3:
        raise SceneValidationError(f"meta.json: camera.fy: {c['fy']} disagrees with fovy_deg {cam.fovy} (expected {cam.fy:.4f})")
    return cam


def workspace_from_meta(meta: dict) -> Workspace:
    w = meta.get("workspace", {})
    return Workspace(**{k: float(w[k]) for k in ("width", "depth", "height") if k in w})


# ---------------------------------------------------------------------------------------- scenes
def load_scenes(dataset_dir: str | Path, split: str, scene_ids=None) -> dict[str, SceneGraph]:
    """scene id -> ground-truth scene graph, for ``scene_ids`` (default: every scene of the split)."""
    ids = sorted(scene_ids) if scene_ids is not None else [d.name for d in scene_dirs(dataset_dir, split)]
    return {sid: load_scene(scene_dir(dataset_dir, split, sid) / "scene.json") for sid in ids}


def read_image(path: str | Path, kind: str) -> np.ndarray:
    """``kind``: ``rgb`` (H, W, 3 uint8, RGB order), ``depth`` (H, W uint16 mm) or ``mask`` (H, W uint8)."""
    import cv2

    path = Path(path)
    if not path.is_file():
        raise ImageError(f"{path}: no such image")
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise ImageError(f"{path}: cannot decode (corrupt or not an image)")
    if kind == "rgb":
        if img.ndim != 3 or img.shape[2] not in (3, 4) or img.dtype != np.uint8:
            raise ImageError(f"{path}: expected an 8-bit RGB image, got {img.dtype} {img.shape}")
        return cv2.cvtColor(img[..., :3], cv2.COLOR_BGR2RGB)
    if kind == "depth":
        if img.ndim != 2 or img.dtype != np.uint16:
            raise ImageError(f"{path}: expected a uint16 depth image (mm), got {img.dtype} {img.shape}")
        return img
    if kind == "mask":
        if img.ndim != 2 or img.dtype != np.uint8:
            raise ImageError(f"{path}: expected a uint8 instance-id image, got {img.dtype} {img.shape}")
        return img
    raise ValueError(f"unknown image kind {kind!r}")


def read_rgbd(scene_dir: str | Path, with_mask: bool = False):
    """-> (rgb uint8 (H,W,3), depth in metres float32 (H,W), mask uint8 or None)."""
    d = Path(scene_dir)
    rgb = read_image(d / "rgb.png", "rgb")
    depth = read_image(d / "depth.png", "depth")
    if depth.shape != rgb.shape[:2]:
        raise ImageError(f"{d / 'depth.png'}: size {depth.shape[::-1]} differs from rgb.png {rgb.shape[1::-1]}")
    mask = read_image(d / "mask.png", "mask") if with_mask else None
    if mask is not None and mask.shape != rgb.shape[:2]:
        raise ImageError(f"{d / 'mask.png'}: size {mask.shape[::-1]} differs from rgb.png {rgb.shape[1::-1]}")
    return rgb, depth.astype(np.float32) / 1000.0, mask


def validate_scene_dir(path: str | Path, width: int | None = None, height: int | None = None) -> SceneGraph:
    """Check a scene folder: files present, images readable with the right type/shape, mask ids
    matching scene.json objects, 2D boxes and grasps filled. Errors (SceneValidationError) name the file and field."""
    path = Path(path)
    for f in SCENE_FILES:
        if not (path / f).is_file():
            raise SceneValidationError(f"{path / f}: missing")
    import cv2

    scene = load_scene(path / "scene.json")
    rgb = cv2.imread(str(path / "rgb.png"), cv2.IMREAD_UNCHANGED)
    depth = cv2.imread(str(path / "depth.png"), cv2.IMREAD_UNCHANGED)
    mask = cv2.imread(str(path / "mask.png"), cv2.IMREAD_UNCHANGED)
    if rgb is None or rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise SceneValidationError(f"{path / 'rgb.png'}: expected an 8-bit RGB image")
    h, w = rgb.shape[:2]
    if (width and w != width) or (height and h != height):
        raise SceneValidationError(f"{path / 'rgb.png'}: size {w}x{h}, expected {width}x{height}")
    if depth is None or depth.dtype != np.uint16 or depth.shape != (h, w):
        raise SceneValidationError(f"{path / 'depth.png'}: expected a {w}x{h} uint16 image (mm)")
    if mask is None or mask.dtype != np.uint8 or mask.shape != (h, w):
        raise SceneValidationError(f"{path / 'mask.png'}: expected a {w}x{h} uint8 instance-id image")
    ids = set(np.unique(mask).tolist()) - {0}
    known = {o.id for o in scene.objects}
    if not ids <= known:
        raise SceneValidationError(f"{path / 'mask.png'}: ids {sorted(ids - known)} are not objects of scene.json")
    if not scene.objects:
        raise SceneValidationError(f"{path / 'scene.json'}: objects: empty scene")
    for i, o in enumerate(scene.objects):
        if o.bbox2d is None:
            raise SceneValidationError(f"{path / 'scene.json'}: objects[{i}].bbox2d: missing")
        if o.grasp is None:
            raise SceneValidationError(f"{path / 'scene.json'}: objects[{i}].grasp: missing")
    return scene


# ---------------------------------------------------------------------------------------- questions
QUESTION_FIELDS = ("words", "tags", "abstract", "program_abstract", "args", "family", "template", "task", "answer")


def read_jsonl(path: Path | str, fields: tuple[str, ...] = ()) -> list[dict]:
    """The records of a JSON-lines file, each a JSON object holding ``fields``; a missing, non-UTF-8 or
    truncated file, a record that is not an object or lacks a field is one QuestionDataError naming the
    file and line."""
    out = []
    for n, line in enumerate(read_text(path, QuestionDataError).splitlines(), 1):
        if line.strip():
            rec = parse_json(line, f"{path}:{n}", QuestionDataError)
            if not isinstance(rec, dict):
                raise QuestionDataError(f"{path}:{n}: expected a JSON object, got a {type(rec).__name__}")
            missing = [k for k in fields if k not in rec]
            if missing:
                raise QuestionDataError(f"{path}:{n}: record {rec.get('id', '?')!r} lacks {', '.join(missing)}")
            out.append(rec)
    return out


def load_questions(dataset_dir: str | Path, split: str) -> list[dict[str, Any]]:
    """The question records of a split, each checked for the fields the stages read."""
    path = questions_path(dataset_dir, split)
    if not path.is_file():
        raise QuestionDataError(
            f"{path}: no such question file; generate the dataset first (python scripts/generate_data.py data=<name>)"
        )
    records = read_jsonl(path, QUESTION_FIELDS)
    for n, r in enumerate(records, 1):
        if len(r["words"]) != len(r["tags"]):
            raise QuestionDataError(f"{path}:{n}: {len(r['words'])} words but {len(r['tags'])} tags")
    return records
