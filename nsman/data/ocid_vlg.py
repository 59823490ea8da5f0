"""OCID-VLG (referring expressions + grasps over OCID scenes), read without the original loader's bugs.

Format (the spec's REALDATA.md section 2; sources: gtziafas/OCID-VLG README.md and
dataset.py, the root from OCID-VLG issue #2, the class dictionary as copied in HilbertXu/CROG)::

    <root>/OCID_sub_class_dict.py                      cnames, subnames, instance_to_class (optional here)
    <root>/refer/<version>/<split>_expressions.json    {"data": [record, ...]}
    <root>/<seq>/rgb/<img>.png                         8-bit colour (480 x 640 in the release)
    <root>/<seq>/depth/<img>.png                       uint16 millimetres -> float32 metres here
    <root>/<seq>/seg_mask_instances_combi/<img>.png    instance ids; the target is ``mask == answer``

    version in multiple | unique | novel-instances | novel-classes; split in train | val | test

A record: ``question_index`` (int, sentence id), ``question`` (the expression), ``image_filename``
(``"<seq>,<img>"``, comma-joined), ``target`` (instance name, a key of ``subnames``, e.g. ``marker_1``),
``answer`` (the target's pixel value in the instance mask), ``box`` ([x, y, w, h] pixels; returned as
x1y1x2y2 = [x, y, x + w, y + h]), ``grasps`` (M rectangles x 4 corners x [x, y] pixels, kept raw and
converted by :func:`grasp_rects`), ``program`` (optional; kept as a string).

Grasp conversion (the reference ``GraspTransforms``): with corners p1..p4, centre = (p1 + p3) / 2,
w = |p4 - p1|, h = |p2 - p1|, theta = degrees(atan2(dx, dy)) of p4 - p1 (x first), then theta - 90 if
theta > 0 else theta + 90. So theta is 0 when p1 -> p4 points along +x, +90 along +y (image down), and
-53.13 for p4 - p1 = (3, 4): counter-clockwise on screen is positive; the range is [-90, 90].

Not copied from the reference loader: the ``os.chdir`` + import of OCID_sub_class_dict.py (we parse its
literal dicts with :mod:`ast` or take a class map argument), the unbounded per-image ``lru_cache`` (here
``cache_size`` images per dataset), the README's "grasps are (N, 6)" (they are the raw (M, 4, 2) corners).

Not verified (no released file available): the ``program`` format and any record keys beyond those
above (kept in ``OcidRecord.extra``), whether the mask png is 8- or 16-bit (both are read), and the
split sizes.
"""

from __future__ import annotations

import ast
import json
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path, PurePosixPath
from typing import Any

import numpy as np

from nsman.checkpoint import ConfigError, MissingInput
from nsman.data.format_problems import DataFormatError, Problem, raise_on_errors
from nsman.scene.graph import UNKNOWN, SceneGraph, SceneObject, pixel_box

VERSIONS = ("multiple", "unique", "novel-instances", "novel-classes")
SPLITS = ("train", "val", "test")
IMAGE_DIRS = {"rgb": "rgb", "depth": "depth", "mask": "seg_mask_instances_combi"}
CLASS_DICT = "OCID_sub_class_dict.py"
DEPTH_SCALE = 1e-3  # depth png millimetres -> metres
FIELDS: dict[str, type] = {"question_index": int, "question": str, "image_filename": str, "target": str,
                           "answer": int, "box": list, "grasps": list}
CACHE_SIZE = 16
DEPTH_MODES = ("I;16", "I;16B", "I;16L", "I")  # PIL modes of a 16-bit grey png


# ---------------------------------------------------------------------------------------- class map
@dataclass(frozen=True)
class OcidClassMap:
    """OCID_sub_class_dict.py as data: class name -> id, instance name -> id, instance id -> class id."""

    classes: dict[str, int]
    instances: dict[str, int]
    instance_to_class: dict[int, int] = field(default_factory=dict)

    def class_of(self, target: str) -> str | None:
        """The class name of instance ``target`` (``marker_1`` -> ``marker``), None when unknown."""
        idx = self.instances.get(target)
        cid = self.instance_to_class.get(idx) if idx is not None else None
        if cid is None:
            return None
        return next((k for k, v in self.classes.items() if v == cid), None)


def parse_class_dict(path: str | Path) -> OcidClassMap:
    """Read ``cnames``, ``subnames`` and ``instance_to_class`` (or CROG's ``sub_to_class``) from the literal
    assignments of OCID_sub_class_dict.py, never importing it; a malformed one is a DataFormatError."""
    path = Path(path)
    try:
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    except FileNotFoundError:
        raise MissingInput(f"{path}: no such file (the OCID-VLG class dictionary)") from None
    except (OSError, UnicodeDecodeError, SyntaxError) as e:
        raise DataFormatError([Problem(path, "python", f"unreadable ({type(e).__name__})")]) from None
    values: dict[str, Any] = {}
    for node in tree.body:
        if isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(node.targets[0], ast.Name):
            try:
                values[node.targets[0].id] = ast.literal_eval(node.value)
            except (ValueError, TypeError, SyntaxError, MemoryError, RecursionError):
                continue  # not a literal (e.g. numpy colour arrays): not needed

    def int_dict(name: str, keys: type) -> dict:
        d = values.get(name)
        if not isinstance(d, dict):
            raise DataFormatError([Problem(path, name, "missing or not a literal dict")])
        try:
            return {keys(k): int(v) for k, v in d.items()}
        except (TypeError, ValueError):
            raise DataFormatError([Problem(path, name, "keys or values are not integers / names")]) from None

    to_class = "instance_to_class" if "instance_to_class" in values else "sub_to_class"
    return OcidClassMap(classes=int_dict("cnames", str), instances=int_dict("subnames", str),
                        instance_to_class=int_dict(to_class, int) if to_class in values else {})


def _default_class_map(root: Path) -> OcidClassMap | None:
    return parse_class_dict(root / CLASS_DICT) if (root / CLASS_DICT).is_file() else None


# ---------------------------------------------------------------------------------------- records
@dataclass(frozen=True, eq=False)
class OcidRecord:
    question_index: int
    question: str
    sequence: str  # e.g. ARID20/floor/bottom/seq13
    image: str  # e.g. result_2018-08-24-16-38-44.png
    target: str
    answer: int
    box_xywh: tuple[float, float, float, float]
    grasps: np.ndarray  # (M, 4, 2) float64 corners, as written
    program: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def image_filename(self) -> str:
        return f"{self.sequence},{self.image}"

    @property
    def box_xyxy(self) -> np.ndarray:
        x, y, w, h = self.box_xywh
        return np.array([x, y, x + w, y + h], dtype=np.float64)

    def image_path(self, root: str | Path, kind: str) -> Path:
        """``kind`` in rgb | depth | mask."""
        return Path(root) / self.sequence / IMAGE_DIRS[kind] / self.image


def grasp_rects(corners: np.ndarray) -> np.ndarray:
    """(M, 4, 2) corners -> (M, 5) [cx, cy, w, h, theta_deg], as the module docstring defines them."""
    c = np.asarray(corners, dtype=np.float64).reshape(-1, 4, 2)
    p1, p2, p3, p4 = c[:, 0], c[:, 1], c[:, 2], c[:, 3]
    centre = (p1 + p3) / 2
    w = np.linalg.norm(p4 - p1, axis=1)
    h = np.linalg.norm(p2 - p1, axis=1)
    theta = np.degrees(np.arctan2(p4[:, 0] - p1[:, 0], p4[:, 1] - p1[:, 1]))
    theta = np.where(theta > 0, theta - 90, theta + 90)
    return np.stack([centre[:, 0], centre[:, 1], w, h, theta], axis=1)


def _numbers(value: Any) -> np.ndarray | None:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        return None
    return arr if np.all(np.isfinite(arr)) else None


def _program(value: Any) -> str | None:
    if value is None or isinstance(value, str):
        return value
    return json.dumps(value, sort_keys=True, separators=(",", ":"))


def parse_record(rec: Any, path: Path, i: int) -> tuple[OcidRecord | None, list[Problem]]:
    """One expression record, checked field by field (the problems name ``path`` and ``data[i].<field>``)."""
    where = f"data[{i}]"
    if not isinstance(rec, dict):
        return None, [Problem(path, where, f"expected an object, got {type(rec).__name__}")]
    problems = []
    for k, t in FIELDS.items():
        v = rec.get(k)
        if k not in rec:
            problems.append(Problem(path, f"{where}.{k}", "missing"))
        elif isinstance(v, bool) or not isinstance(v, t) or (t is str and not v.strip()):
            problems.append(Problem(path, f"{where}.{k}", f"expected a{' non-empty' if t is str else ''} "
                                                          f"{t.__name__}, got {json.dumps(v)[:40]}"))
    if problems:
        return None, problems
    parts = rec["image_filename"].split(",")
    seq = PurePosixPath(parts[0].strip()) if len(parts) == 2 else None
    if seq is None or not parts[1].strip() or seq.is_absolute() or ".." in seq.parts or "/" in parts[1]:
        problems.append(Problem(path, f"{where}.image_filename",
                                f"expected '<sequence>,<image>.png' (relative, one comma), got {rec['image_filename']!r}"))
    box = _numbers(rec["box"])
    if box is None or box.shape != (4,):
        problems.append(Problem(path, f"{where}.box", f"expected [x, y, w, h] finite numbers, got {str(rec['box'])[:40]}"))
    elif box[2] <= 0 or box[3] <= 0:
        problems.append(Problem(path, f"{where}.box", f"width and height must be positive, got {box.tolist()}"))
    grasps = np.zeros((0, 4, 2)) if rec["grasps"] == [] else _numbers(rec["grasps"])
    if grasps is None or grasps.ndim != 3 or grasps.shape[1:] != (4, 2):
        shape = "ragged or non-numeric" if grasps is None else f"shape {grasps.shape}"
        problems.append(Problem(path, f"{where}.grasps", f"expected M x 4 x 2 finite corner coordinates, got {shape}"))
    else:
        rects = grasp_rects(grasps)
        for k in np.nonzero((rects[:, 2] <= 0) | (rects[:, 3] <= 0))[0]:
            problems.append(Problem(path, f"{where}.grasps[{k}]", "degenerate rectangle (zero width or height)"))
    if problems:
        return None, problems
    assert seq is not None and box is not None and grasps is not None
    extra = {k: v for k, v in rec.items() if k not in FIELDS and k != "program"}
    return OcidRecord(question_index=rec["question_index"], question=rec["question"].strip(), sequence=str(seq),
                      image=parts[1].strip(), target=rec["target"], answer=rec["answer"],
                      box_xywh=(float(box[0]), float(box[1]), float(box[2]), float(box[3])), grasps=grasps,
                      program=_program(rec.get("program")), extra=extra), []


def expressions_path(root: str | Path, version: str, split: str) -> Path:
    if version not in VERSIONS:
        raise ConfigError(f"version: {version!r} is not an OCID-VLG version ({', '.join(VERSIONS)})")
    if split not in SPLITS:
        raise ConfigError(f"split: {split!r} is not an OCID-VLG split ({', '.join(SPLITS)})")
    return Path(root) / "refer" / version / f"{split}_expressions.json"


def _read_file(path: Path, class_map: OcidClassMap | None) -> tuple[list[tuple[int, OcidRecord]], list[Problem]]:
    """(position in ``data``, record) of the good records of one file, and the problems of the others."""
    from nsman.scene.io import SceneValidationError, read_json

    try:
        data = read_json(path)
    except SceneValidationError as e:
        return [], [Problem(path, "json", str(e).removeprefix(f"{path}: "))]
    if not isinstance(data, dict) or not isinstance(data.get("data"), list):
        return [], [Problem(path, "data", 'expected {"data": [record, ...]} at the top level')]
    records, problems = [], []
    seen: dict[int, int] = {}
    for i, rec in enumerate(data["data"]):
        r, p = parse_record(rec, path, i)
        problems += p
        if r is None:
            continue
        if r.question_index in seen:
            problems.append(Problem(path, f"data[{i}].question_index",
                                    f"duplicate {r.question_index} (also data[{seen[r.question_index]}])"))
            continue
        seen[r.question_index] = i
        if class_map is not None and r.target not in class_map.instances:
            problems.append(Problem(path, f"data[{i}].target", f"{r.target!r} is not an instance of {CLASS_DICT}"))
            continue
        records.append((i, r))
    return records, problems


def read_expressions(root: str | Path, version: str = "multiple", split: str = "train",
                     class_map: OcidClassMap | None = None) -> list[OcidRecord]:
    """The records of one version's split; a missing file is MissingInput, a bad record a DataFormatError."""
    path = expressions_path(root, version, split)
    if not path.is_file():
        raise MissingInput(f"{path}: no such file (OCID-VLG {version} {split} expressions; root is the folder "
                           "holding refer/, e.g. OCID_VLG/OCID_Grasp)")
    records, problems = _read_file(path, class_map)
    raise_on_errors(problems)
    return [r for _, r in records]


# ---------------------------------------------------------------------------------------- images
def _read_png(path: Path, kind: str) -> tuple[np.ndarray | None, list[Problem]]:
    """``kind`` rgb (-> H, W, 3 uint8 RGB), depth (uint16 2-D) or mask (uint8 / uint16 2-D)."""
    import cv2

    if not path.is_file():
        return None, [Problem(path, "file", "missing")]
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        return None, [Problem(path, "image", "cannot decode (corrupt or not an image)")]
    ok = {"rgb": img.ndim == 3 and img.shape[2] in (3, 4) and img.dtype == np.uint8,
          "depth": img.ndim == 2 and img.dtype == np.uint16,
          "mask": img.ndim == 2 and img.dtype in (np.uint8, np.uint16)}[kind]
    if not ok:
        want = {"rgb": "an 8-bit colour image", "depth": "a 2-D uint16 image (mm)",
                "mask": "a 2-D uint8/uint16 instance-id image"}[kind]
        return None, [Problem(path, "dtype/shape", f"expected {want}, got {img.dtype} {img.shape}")]
    if kind == "rgb":
        img = cv2.cvtColor(img[..., :3], cv2.COLOR_BGR2RGB)
    return img, []


def _image_header(path: Path) -> tuple[tuple[int, int], str] | None:
    """((H, W), PIL mode) from the png header, None when unreadable."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as im:
            return (im.size[1], im.size[0]), im.mode
    except (OSError, UnidentifiedImageError):
        return None


def _box_problem(r: OcidRecord, path: Path, i: int, size: tuple[int, int], image: Path) -> Problem | None:
    h, w = size
    x0, y0, x1, y1 = r.box_xyxy
    if x0 < 0 or y0 < 0 or x1 > w or y1 > h:
        return Problem(path, f"data[{i}].box", f"{list(r.box_xywh)} (x, y, w, h) extends outside the {w}x{h} image "
                                               f"{image}")
    return None


@dataclass(frozen=True, eq=False)
class OcidSample:
    record: OcidRecord
    target_class: str | None  # from the class map, None without one
    target_idx: int | None  # the target's instance index in ``subnames``
    rgb: np.ndarray | None  # (H, W, 3) uint8
    depth: np.ndarray | None  # (H, W) float32 metres
    mask: np.ndarray | None  # (H, W) bool, the target's pixels
    box_xyxy: np.ndarray  # (4,) float64 pixels
    grasp_corners: np.ndarray  # (M, 4, 2) as written
    grasp_rects: np.ndarray  # (M, 5) [cx, cy, w, h, theta_deg]
    instances: np.ndarray | None = None  # (H, W) the image's instance ids (0 background); the target's is ``answer``

    @property
    def expression(self) -> str:
        return self.record.question

    @property
    def target(self) -> str:
        return self.record.target

    @property
    def program(self) -> str | None:
        return self.record.program


class OCIDVLGDataset(Sequence[OcidSample]):
    """One version's split; images are read when indexed, the last ``cache_size`` images' arrays are kept
    (read-only) because several expressions share a scene."""

    def __init__(self, root: str | Path, split: str = "train", version: str = "multiple", *,
                 class_map: OcidClassMap | None = None, with_rgb: bool = True, with_depth: bool = True,
                 with_mask: bool = True, cache_size: int = CACHE_SIZE):
        self.root = Path(root)
        if not self.root.is_dir():
            raise MissingInput(f"{self.root}: no such folder (the OCID-VLG root, holding refer/)")
        if isinstance(cache_size, bool) or not isinstance(cache_size, int) or cache_size < 0:
            raise ConfigError(f"cache_size: expected a non-negative integer, got {cache_size!r}")
        self.split, self.version = split, version
        self.class_map = class_map if class_map is not None else _default_class_map(self.root)
        self.records = read_expressions(self.root, version, split, self.class_map)  # every record, in file order
        self.with_rgb, self.with_depth, self.with_mask = with_rgb, with_depth, with_mask
        self._images = lru_cache(maxsize=cache_size)(self._read_images)

    def __len__(self) -> int:
        return len(self.records)

    def _read_images(self, sequence: str, image: str) -> tuple[np.ndarray | None, ...]:
        """(rgb, depth in metres, instance mask) of one image, each None when not asked for."""
        base = self.root / sequence
        out: list[np.ndarray | None] = []
        problems: list[Problem] = []
        size = None
        for kind, wanted in (("rgb", self.with_rgb), ("depth", self.with_depth), ("mask", self.with_mask)):
            if not wanted:
                out.append(None)
                continue
            path = base / IMAGE_DIRS[kind] / image
            arr, p = _read_png(path, kind)
            problems += p
            if arr is not None:
                if size is not None and arr.shape[:2] != size:
                    problems.append(Problem(path, "shape", f"{arr.shape[:2]} differs from the scene's other images' "
                                                           f"{size} (H, W)"))
                size = size or arr.shape[:2]
                if kind == "depth":
                    arr = arr.astype(np.float32) * np.float32(DEPTH_SCALE)
                arr.flags.writeable = False
            out.append(arr)
        raise_on_errors(problems)
        return tuple(out)

    def __getitem__(self, n):  # type: ignore[override]
        if isinstance(n, slice):
            return [self[k] for k in range(*n.indices(len(self)))]
        r = self.records[n]
        rgb, depth, inst = self._images(r.sequence, r.image)
        path = expressions_path(self.root, self.version, self.split)
        i = range(len(self))[n]  # the record's position in the file's data list
        mask = None
        if inst is not None:
            mask = inst == r.answer
            if not mask.any():
                raise DataFormatError([Problem(path, f"data[{i}].answer", f"{r.answer} is absent from "
                                                                          f"{r.image_path(self.root, 'mask')}")])
        size = next((a.shape[:2] for a in (rgb, depth, inst) if a is not None), None)
        if size is not None:
            p = _box_problem(r, path, i, size, r.image_path(self.root, "rgb"))
            if p is not None:
                raise DataFormatError([p])
        cm = self.class_map
        return OcidSample(record=r, target_class=cm.class_of(r.target) if cm else None,
                          target_idx=cm.instances.get(r.target) if cm else None, rgb=rgb, depth=depth, mask=mask,
                          box_xyxy=r.box_xyxy, grasp_corners=r.grasps, grasp_rects=grasp_rects(r.grasps), instances=inst)

    def __iter__(self) -> Iterator[OcidSample]:
        return (self[i] for i in range(len(self)))


# ---------------------------------------------------------------------------------------- as a scene
@dataclass(frozen=True)
class OcidScene(SceneGraph):
    """One OCID image as a scene graph: an object per instance id of seg_mask_instances_combi (its id the pixel
    value, so a record's ``answer`` is an object id), attributes unknown (OCID-VLG has no attribute labels; a model
    grounds them), the pixel box as ``bbox2d``, an image-plane box stand-in (the layout has no camera model). The
    ``rgb`` and the instance map ``masks`` travel with it: what a grounder of mask crops reads."""

    rgb: np.ndarray | None = None
    masks: np.ndarray | None = None  # (H, W) instance ids


def scene_of(sample: OcidSample) -> OcidScene:
    """The :class:`OcidScene` of a sample read with rgb and the mask (``with_rgb``, ``with_mask``)."""
    from nsman.data.hots import image_plane_box

    if sample.rgb is None or sample.instances is None:
        raise ConfigError("scene_of: the sample was read without its rgb or instance mask (with_rgb / with_mask)")
    inst, (h, w) = sample.instances, sample.instances.shape
    objects = []
    for oid in (int(v) for v in np.unique(inst) if v > 0):
        bbox = pixel_box(inst == oid)
        objects.append(SceneObject(id=oid, instance=UNKNOWN, category=UNKNOWN, color=UNKNOWN, material=UNKNOWN,
                                   box=image_plane_box(bbox, w, h), bbox2d=bbox))
    return OcidScene(objects=tuple(objects), scene_id=sample.record.image_filename, rgb=sample.rgb, masks=inst)


# ---------------------------------------------------------------------------------------- validation
def _check_images(root: Path, path: Path, records: list[tuple[int, OcidRecord]],
                  seen: dict[tuple[str, str], tuple[tuple[int, int] | None, set[int] | None]]) -> list[Problem]:
    """Per record: its three images exist and agree in size, the answer is a mask value, the box is inside.
    ``seen`` carries what was learnt of each image across files (each image is read once)."""
    problems = []
    for i, r in records:
        key = (r.sequence, r.image)
        if key not in seen:
            sizes: dict[str, tuple[int, int]] = {}
            for kind, modes in (("rgb", ("RGB", "RGBA")), ("depth", DEPTH_MODES)):
                p = r.image_path(root, kind)
                header = _image_header(p) if p.is_file() else None
                if not p.is_file():
                    problems.append(Problem(p, "file", f"missing ({path.name} data[{i}] refers to it)"))
                elif header is None:
                    problems.append(Problem(p, "image", "cannot decode (corrupt or not an image)"))
                elif header[1] not in modes:
                    problems.append(Problem(p, "mode", f"expected {' or '.join(modes)} pixels, got {header[1]}"))
                else:
                    sizes[kind] = header[0]
            mask_path = r.image_path(root, "mask")
            mask, p = _read_png(mask_path, "mask")
            if p and p[0].field == "file":
                p = [Problem(mask_path, "file", f"missing ({path.name} data[{i}] refers to it)")]
            problems += p
            if mask is not None:
                sizes["mask"] = (mask.shape[0], mask.shape[1])
            if len(set(sizes.values())) > 1:
                problems.append(Problem(root / r.sequence, r.image, f"image sizes (H, W) differ: {sizes}"))
            ids = set(np.unique(mask).tolist()) if mask is not None else None
            seen[key] = (sizes.get("rgb") or sizes.get("mask"), ids)
        size, ids = seen[key]
        if ids is not None and r.answer not in ids:
            problems.append(Problem(path, f"data[{i}].answer", f"{r.answer} is absent from {r.image_path(root, 'mask')} "
                                                               f"(values {sorted(ids)})"))
        if size is not None and (b := _box_problem(r, path, i, size, r.image_path(root, "rgb"))) is not None:
            problems.append(b)
    return problems


def validate_ocid_vlg(root: str | Path, versions: Sequence[str] | None = None, splits: Sequence[str] | None = None,
                      *, check_images: bool = True, class_map: OcidClassMap | None = None,
                      raise_on_error: bool = False) -> list[Problem]:
    """Walk an OCID-VLG root; every problem, each naming the file and the field.

    Without ``versions`` / ``splits``, every version folder of ``refer/`` and every split file in it is
    checked (an unknown folder or file is a warning); a version or split asked for by name that is unknown
    or missing is an error. With ``raise_on_error`` a DataFormatError lists the errors instead."""
    root = Path(root)
    problems: list[Problem] = []
    refer = root / "refer"
    if not refer.is_dir():
        problems.append(Problem(refer, "folder", "missing (the expressions; root is the folder holding refer/)"))
    cm = class_map
    if cm is None and (root / CLASS_DICT).is_file():
        try:
            cm = parse_class_dict(root / CLASS_DICT)
        except DataFormatError as e:
            problems += e.problems
    files: list[Path] = []
    if refer.is_dir():
        asked_v = list(versions) if versions is not None else sorted(p.name for p in refer.iterdir()
                                                                    if p.is_dir() and not p.name.startswith("."))
        asked_s = list(splits) if splits is not None else list(SPLITS)
        for v in asked_v:
            if v not in VERSIONS:
                problems.append(Problem(refer / v, "version", f"unknown OCID-VLG version (known: {', '.join(VERSIONS)})",
                                        "error" if versions is not None else "warning"))
                continue
            for s in asked_s:
                if s not in SPLITS:
                    problems.append(Problem(refer / v / f"{s}_expressions.json", "split",
                                            f"unknown OCID-VLG split (known: {', '.join(SPLITS)})"))
                    continue
                p = expressions_path(root, v, s)
                if p.is_file():
                    files.append(p)
                elif versions is not None or splits is not None:
                    problems.append(Problem(p, "file", "missing"))
            if splits is None and (refer / v).is_dir():
                known = {f"{s}_expressions.json" for s in SPLITS}
                problems += [Problem(f, "file", "not a <train|val|test>_expressions.json file (ignored)", "warning")
                             for f in sorted((refer / v).iterdir()) if f.name not in known and not f.name.startswith(".")]
    seen: dict = {}
    for p in files:
        records, probs = _read_file(p, cm)
        problems += probs
        if check_images:
            problems += _check_images(root, p, records, seen)
    if raise_on_error:
        raise_on_errors(problems)
    return problems


__all__ = [
    "CLASS_DICT", "IMAGE_DIRS", "SPLITS", "VERSIONS", "OCIDVLGDataset", "OcidClassMap", "OcidRecord", "OcidSample",
    "expressions_path", "grasp_rects", "parse_class_dict", "parse_record", "read_expressions", "validate_ocid_vlg",
]
