"""HOTS (Household Objects in Tabletop Scenes), the released layout, read into our SceneGraph.

Format (the spec's REALDATA.md section 1; sources: the gtziafas/HOTS README and hots.py)::

    HOTS_v1/scene/RGB/<s>.png                                    s = kitchen_5_top_raw_0 (table|kitchen|office|mix)
    HOTS_v1/scene/ObjectDetection/Annotations/<s>.xml            VOC boxes, one <object> per instance
    HOTS_v1/scene/ObjectDetection/class_names.txt                (or scene/class_names.txt) line k = class id k
    HOTS_v1/scene/SemanticSegmentation/SegmentationClass/<s>.npy     H x W int, 0 = background, value = class id
    HOTS_v1/scene/InstanceSegmentation/SegmentationObject/<s>.npy    H x W int, 0 = background, value = instance id
    HOTS_v1/scene/Depth/<s>.npy                                  optional depth (``depth_unit``: mm by default)
    HOTS_v1/scene/SceneGraphs/<s>.json                           optional attribute overrides (our convention)
    HOTS_v1/object/{train,test}/<cls>/<n>.png | object/RGB/<cls>/<n>.png | object/<cls>/<n>.png   crops

What each scene becomes: one :class:`~nsman.scene.graph.SceneObject` per *instance id* of the instance
map (same-class instances stay apart, unlike the original hots.py, which merged them through the class
map), its class the majority non-zero class id under the instance's pixels, its attributes (category,
colour, material) from the HOTS catalogue (``nsman/domain/data/hots_catalogue.tsv`` through
:func:`nsman.domain.catalogue.hots`), its pixel box ``bbox2d`` = (x0, y0, x1, y1) from the instance mask
with x1, y1 exclusive (one past the last pixel, as the renderer writes them), cross-checked against the VOC
box of the same name (a disagreement beyond ``box_tolerance`` pixels is a warning naming the XML object).

Class ids. ``id_source="names"`` (default) follows the documented rule [H]: class id k is line k of
class_names.txt (line 0 a background name such as ``_background_``; without one, line 0 is read as id 1),
and the name is looked up in the catalogue. ``id_source="catalogue"`` reads class id k as catalogue row k
(1-based, the catalogue's file order). Both must give the same instance if the ids are the catalogue IDs
[J]; where class_names.txt disagrees with the catalogue order, the validator says so (a warning).

Not verified against the released files (no copy was available): the VOC schema (we read
``annotation/size/{width,height}`` and ``object/{name,bndbox/{xmin,ymin,xmax,ymax}}``, the labelme2voc
output; the pixel convention of xmax is absorbed by ``box_tolerance``), whether class_names.txt has a
background line, that class ids are the catalogue IDs, the image resolution, whether depth exists at all
and in which unit (an older README listed ``scene/Depth/<s>.npy``; ``depth_unit`` says how to read it:
``"mm"`` (default, the ASUS Xtion's native unit) or ``"m"``), the crops layout, and the scene-graph
attribute JSON, which no repository holds (we read ``{"objects": [{"id": <instance id>, "category" |
"color" | "material": str}]}``, values replacing the catalogue's). Negative map values (labelme's
``__ignore__`` = -1) are read as background.

There are no 3D boxes in HOTS. ``SceneObject.box`` is an image-plane stand-in (:func:`image_plane_box`):
x, y from the pixel box centre with the image bottom nearest the robot (a top-down view, as the ``top``
in the scene names suggests; unverified), a fixed height ``lz``. Relations computed on it are 2D only.

Splits (:func:`hots_splits`): the paper's 108 scenes are 22 fine-tune and 86 test. The rule is
deterministic and seeded (no randomness at import): round(N * 22 / 108) fine-tune scenes, shared among
the scene kinds (the name up to its first ``_``) in proportion to their sizes by largest remainder; within
a kind, the scenes with the smallest sha256(f"{seed}:{scene_id}") are fine-tune.
"""

from __future__ import annotations

import hashlib
import math
import re
import xml.etree.ElementTree as ET
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from nsman.checkpoint import ConfigError, MissingInput
from nsman.data.format_problems import DataFormatError, Problem, errors, raise_on_errors
from nsman.domain.catalogue import Catalogue, Instance, hots
from nsman.scene.graph import SceneGraph, SceneObject, pixel_box

IdSource = Literal["names", "catalogue"]
DepthUnit = Literal["mm", "m"]

RGB_DIR = "RGB"
DEPTH_DIR = "Depth"
XML_DIR = "ObjectDetection/Annotations"
CLASS_DIR = "SemanticSegmentation/SegmentationClass"
INSTANCE_DIR = "InstanceSegmentation/SegmentationObject"
ATTRIBUTE_DIR = "SceneGraphs"  # our convention: no released file is known
CLASS_NAMES = ("ObjectDetection/class_names.txt", "class_names.txt")  # both appear in the README
BACKGROUND_NAMES = frozenset({"_background_", "__background__", "background", "bg"})
DEPTH_UNITS: dict[str, float] = {"mm": 1e-3, "m": 1.0}
ID_SOURCES = ("names", "catalogue")
ATTRIBUTE_KEYS = ("category", "color", "material")

PAPER_SCENES, PAPER_FINETUNE = 108, 22
SPLITS = ("finetune", "test", "all")
BOX_TOLERANCE = 3.0  # pixels between the mask box and the VOC box
MIN_PIXELS = 4  # an instance smaller than this is reported (kept)
CLASS_PURITY = 0.9  # an instance whose majority class holds less than this share of its pixels is reported
OBJECT_HEIGHT = 0.1  # lz of the image-plane box


# ---------------------------------------------------------------------------------------- records
@dataclass(frozen=True)
class VOCObject:
    name: str
    box: tuple[float, float, float, float]  # xmin, ymin, xmax, ymax as written


@dataclass(frozen=True, eq=False)
class HOTSScene:
    """One loaded scene. ``masks[i]`` and ``class_ids[i]`` belong to ``graph.objects[i]``."""

    scene_id: str
    graph: SceneGraph
    masks: np.ndarray  # (N, H, W) bool
    class_ids: tuple[int, ...]
    rgb: np.ndarray  # (H, W, 3) uint8, RGB order
    depth: np.ndarray | None  # (H, W) float32 metres, or None without a depth file
    xml_boxes: tuple[tuple[float, float, float, float] | None, ...]  # the matched VOC box per object
    problems: tuple[Problem, ...] = ()  # warnings met while loading

    @property
    def image_size(self) -> tuple[int, int]:
        """(H, W)."""
        return self.rgb.shape[0], self.rgb.shape[1]


@dataclass(frozen=True)
class HOTSCrop:
    path: Path
    instance: str  # catalogue instance name
    split: str  # train | test | all


@dataclass(frozen=True)
class ClassTable:
    """class_names.txt: class id -> the name written there (normalised), and the line it is on (1-based)."""

    path: Path
    names: dict[int, str]
    lines: dict[int, int]


# ---------------------------------------------------------------------------------------- layout
def hots_root(root: str | Path) -> Path:
    """The folder holding ``scene/`` (``root`` itself or ``root/HOTS_v1``); MissingInput otherwise."""
    root = Path(root)
    for cand in (root, root / "HOTS_v1"):
        if (cand / "scene").is_dir():
            return cand
    raise MissingInput(f"{root}: no HOTS tree here (expected {root}/scene/ or {root}/HOTS_v1/scene/; "
                       "download HOTS from github.com/gtziafas/HOTS)")


def normalise_name(name: str) -> str:
    """``"Juice Box-Green "`` -> ``"juice_box_green"``: how names are compared with the catalogue."""
    return re.sub(r"[\s\-]+", "_", name.strip().lower())


def _files(folder: Path, ext: str) -> tuple[dict[str, Path], list[Path]]:
    """(stem -> path of the ``ext`` files, other visible files) of a folder; hidden names skipped."""
    if not folder.is_dir():
        return {}, []
    wanted, other = {}, []
    for p in sorted(folder.iterdir()):
        if p.name.startswith("."):
            continue
        if p.is_file() and p.suffix.lower() == ext:
            wanted[p.stem] = p
        else:
            other.append(p)
    return wanted, other


def hots_scene_ids(root: str | Path) -> list[str]:
    """The scene ids (stems of ``scene/RGB/*.png``), sorted; other files are ignored."""
    rgb = hots_root(root) / "scene" / RGB_DIR
    if not rgb.is_dir():
        raise MissingInput(f"{rgb}: no such folder (the HOTS scene images)")
    return sorted(_files(rgb, ".png")[0])


# ---------------------------------------------------------------------------------------- splits
def scene_kind(scene_id: str) -> str:
    """``kitchen_5_top_raw_0`` -> ``kitchen``."""
    return scene_id.split("_", 1)[0]


def _rank(seed: int, scene_id: str) -> str:
    return hashlib.sha256(f"{seed}:{scene_id}".encode()).hexdigest()


def hots_splits(scene_ids: Sequence[str], seed: int = 0, n_finetune: int | None = None) -> dict[str, list[str]]:
    """``{"finetune": [...], "test": [...], "all": [...]}``, each sorted; the rule is in the module docstring."""
    ids = sorted(set(scene_ids))
    n = round(len(ids) * PAPER_FINETUNE / PAPER_SCENES) if n_finetune is None else n_finetune
    if not 0 <= n <= len(ids):
        raise ConfigError(f"n_finetune: {n} is outside 0..{len(ids)} (the number of scenes)")
    kinds: dict[str, list[str]] = {}
    for s in ids:
        kinds.setdefault(scene_kind(s), []).append(s)
    quota = {k: n * len(v) / len(ids) for k, v in kinds.items()} if ids else {}
    take = {k: math.floor(q) for k, q in quota.items()}
    by_remainder = sorted(kinds, key=lambda k: (-(quota[k] - take[k]), k))
    for k in by_remainder[: n - sum(take.values())]:
        take[k] += 1
    finetune = sorted(s for k, v in kinds.items() for s in sorted(v, key=lambda s: _rank(seed, s))[: take[k]])
    chosen = set(finetune)
    return {"finetune": finetune, "test": [s for s in ids if s not in chosen], "all": ids}


# ---------------------------------------------------------------------------------------- small readers
def _check_options(id_source: str, depth_unit: str) -> None:
    if id_source not in ID_SOURCES:
        raise ConfigError(f"id_source: {id_source!r} is not one of {', '.join(ID_SOURCES)}")
    if depth_unit not in DEPTH_UNITS:
        raise ConfigError(f"depth_unit: {depth_unit!r} is not one of {', '.join(DEPTH_UNITS)}")


def _read_rgb(path: Path) -> tuple[np.ndarray | None, list[Problem]]:
    from nsman.scene.dataset import ImageError, read_image

    if not path.is_file():
        return None, [Problem(path, "file", "missing: the scene's RGB image (annotations exist for it)")]
    try:
        return read_image(path, "rgb"), []
    except ImageError as e:
        return None, [Problem(path, "image", str(e).removeprefix(f"{path}: "))]


def _read_map(path: Path, what: str, shape: tuple[int, int] | None, numeric: bool = False
              ) -> tuple[np.ndarray | None, list[Problem]]:
    """A 2-D .npy map (integer, or any real number with ``numeric``) of ``shape`` (H, W)."""
    if not path.is_file():
        return None, [Problem(path, "file", f"missing: the scene's {what}")]
    try:
        arr = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError) as e:
        return None, [Problem(path, "npy", f"unreadable ({type(e).__name__}: {str(e)[:80]})")]
    kinds = "iuf" if numeric else "iu"
    if not isinstance(arr, np.ndarray) or arr.ndim != 2 or arr.dtype.kind not in kinds:
        got = f"{arr.dtype} {arr.shape}" if isinstance(arr, np.ndarray) else type(arr).__name__
        return None, [Problem(path, "dtype/shape", f"expected a 2-D {'numeric' if numeric else 'integer'} {what} "
                                                  f"array, got {got}")]
    if shape is not None and arr.shape != shape:
        return None, [Problem(path, "shape", f"{arr.shape} differs from the RGB image's {shape} (H, W)")]
    return arr, []


def read_class_names(scene_dir: Path) -> tuple[ClassTable | None, list[Problem]]:
    """class_names.txt (whichever of :data:`CLASS_NAMES` exists; two that differ is an error)."""
    found = [scene_dir / c for c in CLASS_NAMES if (scene_dir / c).is_file()]
    if not found:
        return None, [Problem(scene_dir / CLASS_NAMES[0], "file", "missing (class id -> name)")]
    problems: list[Problem] = []
    texts = []
    for p in found:
        try:
            texts.append(p.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError) as e:
            return None, [Problem(p, "file", f"unreadable ({type(e).__name__})")]
    if len(texts) == 2 and texts[0].split() != texts[1].split():
        problems.append(Problem(found[1], "lines", f"differs from {found[0]}; one class table is needed"))
    path, lines = found[0], texts[0].splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    if not lines:
        return None, [Problem(path, "lines", "empty file")]
    offset = 0 if normalise_name(lines[0]) in BACKGROUND_NAMES else 1
    if offset:
        problems.append(Problem(path, "line 1", f"{lines[0].strip()!r} is not a background name; "
                                                "line 1 is read as class id 1", "warning"))
    names: dict[int, str] = {}
    where: dict[int, int] = {}
    seen: dict[str, int] = {}
    for n, raw in enumerate(lines, 1):
        cid = n - 1 + offset
        name = normalise_name(raw)
        if cid == 0:
            continue
        if not name:
            problems.append(Problem(path, f"line {n}", "empty class name"))
            continue
        if name in seen:
            problems.append(Problem(path, f"line {n}", f"duplicate class name {name!r} (also line {seen[name]})"))
            continue
        seen[name] = n
        names[cid], where[cid] = name, n
    return ClassTable(path, names, where), problems


def class_table_problems(table: ClassTable, catalogue: Catalogue) -> list[Problem]:
    """Warnings: a class_names.txt name that is not a catalogue instance, or whose catalogue ID differs."""
    ids = {i.name: k for k, i in enumerate(catalogue, 1)}
    out = []
    for cid, name in table.names.items():
        field = f"line {table.lines[cid]}"
        if name not in ids:
            out.append(Problem(table.path, field, f"{name!r} (class id {cid}) is not a HOTS catalogue instance",
                               "warning"))
        elif ids[name] != cid:
            out.append(Problem(table.path, field, f"{name!r} is class id {cid} here but catalogue ID {ids[name]}",
                               "warning"))
    return out


def resolve_class(cid: int, table: ClassTable | None, id_source: IdSource, catalogue: Catalogue
                  ) -> Instance | str:
    """The catalogue instance of class id ``cid``, or a message saying why there is none."""
    if not 1 <= cid <= len(catalogue):
        return f"class id {cid} is outside 1..{len(catalogue)} (the HOTS catalogue IDs)"
    if id_source == "catalogue":
        return catalogue.instances[cid - 1]
    if table is None:
        return f"class id {cid}: no class_names.txt to name it (or pass id_source='catalogue')"
    if cid not in table.names:
        return f"class id {cid} is not in {table.path.name} (ids {min(table.names, default=0)}.." \
               f"{max(table.names, default=0)})"
    name = table.names[cid]
    if name not in catalogue:
        return f"class id {cid} is {name!r} in {table.path.name} line {table.lines[cid]}, not a catalogue instance"
    return catalogue[name]


def read_voc(path: Path) -> tuple[list[VOCObject], tuple[int, int] | None, list[Problem]]:
    """The objects and the (H, W) size of a VOC XML file (schema in the module docstring)."""
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as e:
        return [], None, [Problem(path, "xml", f"unreadable ({str(e)[:80]})")]
    if root.tag != "annotation":
        return [], None, [Problem(path, "annotation", f"root element is <{root.tag}>, expected <annotation>")]
    problems: list[Problem] = []
    size = None
    s = root.find("size")
    if s is not None:
        try:
            size = (int(float(s.findtext("height", ""))), int(float(s.findtext("width", ""))))
        except ValueError:
            problems.append(Problem(path, "size", "width/height are not numbers"))
    objects = []
    for i, o in enumerate(root.findall("object")):
        name = (o.findtext("name") or "").strip()
        if not name:
            problems.append(Problem(path, f"object[{i}].name", "missing or empty"))
            continue
        vals = []
        for k in ("xmin", "ymin", "xmax", "ymax"):
            text = o.findtext(f"bndbox/{k}")
            try:
                v = float(text) if text is not None else math.nan
            except ValueError:
                v = math.nan
            if not math.isfinite(v):
                problems.append(Problem(path, f"object[{i}].bndbox.{k}", f"expected a number, got {text!r}"))
                break
            vals.append(v)
        else:
            if vals[0] > vals[2] or vals[1] > vals[3]:
                problems.append(Problem(path, f"object[{i}].bndbox", f"min > max in {vals}"))
                continue
            objects.append(VOCObject(name, (vals[0], vals[1], vals[2], vals[3])))
    return objects, size, problems


def _iou(a: Sequence[float], b: Sequence[float]) -> float:
    iw = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    ih = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = iw * ih
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0


def image_plane_box(bbox: Sequence[float], width: int, height: int, lz: float = OBJECT_HEIGHT
                    ) -> tuple[float, float, float, float, float, float]:
    """A normalised (x, y, z, lx, ly, lz) box from a pixel box: x = u / W - 0.5, y = 1 - v / H (image bottom
    nearest the robot), z = lz / 2. A stand-in for the 3D box HOTS lacks."""
    x0, y0, x1, y1 = (float(v) for v in bbox)
    return ((x0 + x1) / 2 / width - 0.5, 1.0 - (y0 + y1) / 2 / height, lz / 2,
            (x1 - x0) / width, (y1 - y0) / height, lz)


# ---------------------------------------------------------------------------------------- one scene
def _attribute_overrides(path: Path, ids: set[int]) -> tuple[dict[int, dict[str, str]], list[Problem]]:
    from nsman.scene.io import SceneValidationError, known_values, read_json

    try:
        data = read_json(path)
    except SceneValidationError as e:
        return {}, [Problem(path, "json", str(e).removeprefix(f"{path}: "))]
    objs = data.get("objects") if isinstance(data, dict) else None
    if not isinstance(objs, list):
        return {}, [Problem(path, "objects", "expected a list of {id, category|color|material}")]
    out: dict[int, dict[str, str]] = {}
    problems = []
    for i, o in enumerate(objs):
        oid = o.get("id") if isinstance(o, dict) else None
        if isinstance(oid, bool) or not isinstance(oid, int):
            problems.append(Problem(path, f"objects[{i}].id", f"expected an instance id, got {oid!r}"))
            continue
        if oid not in ids:
            problems.append(Problem(path, f"objects[{i}].id", f"{oid} is not an instance of SegmentationObject "
                                                              f"(ids {sorted(ids)})"))
            continue
        for k, v in o.items():
            if k == "id":
                continue
            if k not in ATTRIBUTE_KEYS:
                problems.append(Problem(path, f"objects[{i}].{k}", "unknown key (ignored)", "warning"))
            elif not isinstance(v, str) or not v.strip():
                problems.append(Problem(path, f"objects[{i}].{k}", f"expected a non-empty string, got {v!r}"))
            elif v.strip() not in known_values(k):
                problems.append(Problem(path, f"objects[{i}].{k}", f"{v!r} is not a known {k}"))
            else:
                out.setdefault(oid, {})[k] = v.strip()
    return out, problems


def _majority(values: np.ndarray) -> tuple[int, float, dict[int, int]]:
    """(majority value (ties: the smallest), its share, value -> count) of non-empty ``values``."""
    vals, counts = np.unique(values, return_counts=True)
    best = int(np.argmax(counts))  # first maximum: the smallest value among ties
    return int(vals[best]), float(counts[best] / counts.sum()), {int(v): int(c) for v, c in zip(vals, counts)}


def _match_boxes(xml_path: Path, voc: list[VOCObject], objects: list[tuple[int, str, set[str], tuple]],
                 tolerance: float) -> tuple[list[tuple | None], list[Problem]]:
    """Pair instances (id, catalogue name, accepted names, box) with same-name VOC objects, best IoU first."""
    pairs = sorted(((_iou(box, v.box), i, j) for i, (_, _, names, box) in enumerate(objects)
                    for j, v in enumerate(voc) if normalise_name(v.name) in names), key=lambda t: (-t[0], t[1], t[2]))
    matched: list[tuple | None] = [None] * len(objects)
    used: set[int] = set()
    problems = []
    for _, i, j in pairs:
        if matched[i] is None and j not in used:
            matched[i] = voc[j].box
            used.add(j)
            iid, name, _, box = objects[i]
            diff = max(abs(a - b) for a, b in zip(box, voc[j].box))
            if diff > tolerance:
                problems.append(Problem(xml_path, f"object[{j}].bndbox",
                                        f"{_fmt(voc[j].box)} disagrees with instance {iid} ({name})'s mask box "
                                        f"{_fmt(box)} by {diff:.1f} px (tolerance {tolerance:g})", "warning"))
    for i, (iid, name, _, _) in enumerate(objects):
        if matched[i] is None:
            problems.append(Problem(xml_path, "object", f"no <object> named {name!r} for instance {iid}", "warning"))
    for j, v in enumerate(voc):
        if j not in used:
            problems.append(Problem(xml_path, f"object[{j}]", f"{v.name!r} matches no instance of "
                                                              "SegmentationObject", "warning"))
    return matched, problems


def _fmt(box: Sequence[float]) -> str:
    return "(" + ", ".join(f"{v:g}" for v in box) + ")"


def _build_scene(scene_dir: Path, sid: str, table: ClassTable | None, catalogue: Catalogue, *,
                 id_source: IdSource, depth_unit: DepthUnit, box_tolerance: float, min_pixels: int
                 ) -> tuple[HOTSScene | None, list[Problem]]:
    """Read and check one scene; (the scene or None when an error stops it, every problem met)."""
    problems: list[Problem] = []
    rgb, p = _read_rgb(scene_dir / RGB_DIR / f"{sid}.png")
    problems += p
    shape = None if rgb is None else (rgb.shape[0], rgb.shape[1])
    inst_path, cls_path = scene_dir / INSTANCE_DIR / f"{sid}.npy", scene_dir / CLASS_DIR / f"{sid}.npy"
    inst, p = _read_map(inst_path, "instance map", shape)
    problems += p
    cls, p = _read_map(cls_path, "class map", shape)
    problems += p
    if rgb is None or inst is None or cls is None:
        return None, problems
    assert shape is not None
    h, w = shape

    ids = [int(v) for v in np.unique(inst) if v > 0]
    if not ids:
        return None, problems + [Problem(inst_path, "instances", "no object instances (no pixel above 0)")]
    stray = int(((cls > 0) & (inst <= 0)).sum())
    if stray:
        problems.append(Problem(cls_path, "pixels", f"{stray} class pixels lie outside every instance", "warning"))

    rows: list[tuple[int, int, Instance, tuple[float, float, float, float], np.ndarray]] = []
    for iid in ids:
        mask = inst == iid
        n = int(mask.sum())
        if n < min_pixels:
            problems.append(Problem(inst_path, f"instance {iid}", f"only {n} pixels (< {min_pixels})", "warning"))
        under = cls[mask]
        under = under[under > 0]
        if under.size == 0:
            problems.append(Problem(cls_path, f"instance {iid}", "no class pixels under the instance (all 0)"))
            continue
        cid, share, counts = _majority(under)
        if share < CLASS_PURITY:
            problems.append(Problem(cls_path, f"instance {iid}", f"mixed classes under the instance {counts}; "
                                                                 f"read as the majority {cid}", "warning"))
        resolved = resolve_class(cid, table, id_source, catalogue)
        if isinstance(resolved, str):
            problems.append(Problem(cls_path, f"instance {iid}", resolved))
            continue
        rows.append((iid, cid, resolved, pixel_box(mask), mask))

    xml_path = scene_dir / XML_DIR / f"{sid}.xml"
    xml_boxes: list[tuple | None] = [None] * len(rows)
    if xml_path.is_file():
        voc, size, p = read_voc(xml_path)
        problems += p
        if size is not None and size != shape:
            problems.append(Problem(xml_path, "size", f"height x width {size} differs from the RGB image's {shape}"))
        if not errors(problems):  # with an instance unresolved, every pairing would be reported twice
            named = [(iid, ins.name, {ins.name} | ({table.names[cid]} if table and cid in table.names else set()),
                      box) for iid, cid, ins, box, _ in rows]
            xml_boxes, p = _match_boxes(xml_path, voc, named, box_tolerance)
            problems += p
    else:
        problems.append(Problem(xml_path, "file", "missing: boxes not cross-checked", "warning"))

    depth = None
    depth_path = scene_dir / DEPTH_DIR / f"{sid}.npy"
    if depth_path.is_file():
        raw, p = _read_map(depth_path, "depth map", shape, numeric=True)
        problems += p
        if raw is not None:
            depth = raw.astype(np.float32) * np.float32(DEPTH_UNITS[depth_unit])
            finite = depth[np.isfinite(depth) & (depth > 0)]
            top = float(finite.max()) if finite.size else 0.0
            if top and not 0.05 <= top <= 20.0:
                problems.append(Problem(depth_path, "values", f"the farthest point reads {top:g} m with "
                                                              f"depth_unit={depth_unit!r}; is the unit right?",
                                        "warning"))

    overrides: dict[int, dict[str, str]] = {}
    attr_path = scene_dir / ATTRIBUTE_DIR / f"{sid}.json"
    if attr_path.is_file():
        overrides, p = _attribute_overrides(attr_path, set(ids))
        problems += p

    if errors(problems):
        return None, problems
    objects = tuple(
        SceneObject(id=iid, instance=ins.name, category=overrides.get(iid, {}).get("category", ins.category),
                    color=overrides.get(iid, {}).get("color", ins.color),
                    material=overrides.get(iid, {}).get("material", ins.material),
                    box=image_plane_box(box, w, h), bbox2d=box)
        for iid, _, ins, box, _ in rows
    )
    masks = np.stack([r[4] for r in rows]) if rows else np.zeros((0, h, w), bool)
    scene = HOTSScene(scene_id=sid, graph=SceneGraph(objects=objects, scene_id=sid), masks=masks,
                      class_ids=tuple(r[1] for r in rows), rgb=rgb, depth=depth, xml_boxes=tuple(xml_boxes),
                      problems=tuple(problems))
    return scene, problems


def _class_table_for(scene_dir: Path, id_source: IdSource) -> tuple[ClassTable | None, list[Problem]]:
    table, problems = read_class_names(scene_dir)
    if table is None and id_source == "catalogue":  # not needed to name classes
        problems = [Problem(p.path, p.field, p.message, "warning") for p in problems]
    return table, problems


# ---------------------------------------------------------------------------------------- public API
def load_hots_scene(root: str | Path, scene_id: str, *, id_source: IdSource = "names", depth_unit: DepthUnit = "mm",
                    box_tolerance: float = BOX_TOLERANCE, min_pixels: int = MIN_PIXELS,
                    catalogue: Catalogue | None = None) -> HOTSScene:
    """Load one scene; a missing or malformed file is a DataFormatError naming it and the field."""
    _check_options(id_source, depth_unit)
    scene_dir = hots_root(root) / "scene"
    if not (scene_dir / RGB_DIR / f"{scene_id}.png").is_file() and not (scene_dir / INSTANCE_DIR /
                                                                         f"{scene_id}.npy").is_file():
        raise MissingInput(f"{scene_dir / RGB_DIR / (scene_id + '.png')}: no such HOTS scene")
    cat = catalogue or hots()
    table, problems = _class_table_for(scene_dir, id_source)
    raise_on_errors(problems)
    scene, p = _build_scene(scene_dir, scene_id, table, cat, id_source=id_source, depth_unit=depth_unit,
                            box_tolerance=box_tolerance, min_pixels=min_pixels)
    raise_on_errors(p)
    assert scene is not None
    return scene


class HOTSScenes(Sequence[HOTSScene]):
    """The scenes of a split (``finetune``, ``test`` or ``all``), loaded when indexed (nothing is cached)."""

    def __init__(self, root: str | Path, split: str = "test", *, seed: int = 0, id_source: IdSource = "names",
                 depth_unit: DepthUnit = "mm", box_tolerance: float = BOX_TOLERANCE, min_pixels: int = MIN_PIXELS):
        if split not in SPLITS:
            raise ConfigError(f"split: {split!r} is not one of {', '.join(SPLITS)}")
        _check_options(id_source, depth_unit)
        self.root, self.split = hots_root(root), split
        self.scene_ids: list[str] = hots_splits(hots_scene_ids(self.root), seed=seed)[split]
        self.options = dict(id_source=id_source, depth_unit=depth_unit, box_tolerance=box_tolerance,
                            min_pixels=min_pixels)

    def __len__(self) -> int:
        return len(self.scene_ids)

    def __getitem__(self, i):  # type: ignore[override]
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(len(self)))]
        return load_hots_scene(self.root, self.scene_ids[i], **self.options)  # type: ignore[arg-type]

    def __iter__(self) -> Iterator[HOTSScene]:
        return (self[i] for i in range(len(self)))


def _crop_dirs(object_dir: Path) -> dict[str, Path]:
    """split -> folder of class folders, by the layouts of the module docstring."""
    splits = {s: object_dir / s for s in ("train", "test") if (object_dir / s).is_dir()}
    if splits:
        return splits
    if (object_dir / "RGB").is_dir():
        return {"all": object_dir / "RGB"}
    return {"all": object_dir}


def _crops(root: Path, catalogue: Catalogue) -> tuple[dict[str, list[HOTSCrop]], list[Problem]]:
    object_dir = root / "object"
    out: dict[str, list[HOTSCrop]] = {}
    problems: list[Problem] = []
    if not object_dir.is_dir():
        return out, [Problem(object_dir, "folder", "missing: no object crops", "warning")]
    for split, folder in _crop_dirs(object_dir).items():
        out[split] = []
        for d in sorted(p for p in folder.iterdir() if not p.name.startswith(".")):
            if not d.is_dir():
                if folder != object_dir or d.name != "labels.txt":
                    problems.append(Problem(d, "file", "not a class folder (ignored)", "warning"))
                continue
            if folder == object_dir and d.name in ("RGB", "Depth"):
                continue
            name = normalise_name(d.name)
            if name not in catalogue:
                problems.append(Problem(d, "class folder", f"{d.name!r} is not a HOTS catalogue instance"))
                continue
            pngs, other = _files(d, ".png")
            for o in other:
                problems.append(Problem(o, "file", "not a .png crop (ignored)", "warning"))
            out[split] += [HOTSCrop(p, name, split) for p in pngs.values()]
    return out, problems


def hots_object_crops(root: str | Path, catalogue: Catalogue | None = None) -> dict[str, list[HOTSCrop]]:
    """split (train / test, or all for an unsplit layout) -> the object crops, sorted by class then file."""
    crops, problems = _crops(hots_root(root), catalogue or hots())
    raise_on_errors(problems)
    if not crops:
        raise MissingInput(f"{hots_root(root) / 'object'}: no such folder (the HOTS object crops)")
    return crops


def validate_hots(root: str | Path, *, id_source: IdSource = "names", depth_unit: DepthUnit = "mm",
                  box_tolerance: float = BOX_TOLERANCE, min_pixels: int = MIN_PIXELS, raise_on_error: bool = False,
                  catalogue: Catalogue | None = None) -> list[Problem]:
    """Walk a HOTS tree; every problem, each naming the file and the field (warnings included).

    With ``raise_on_error`` a DataFormatError lists the errors instead (warnings never raise)."""
    _check_options(id_source, depth_unit)
    cat = catalogue or hots()
    try:
        base = hots_root(root)
    except MissingInput as e:
        problems = [Problem(Path(root), "folder", str(e).removeprefix(f"{root}: "))]
        if raise_on_error:
            raise DataFormatError(problems) from None
        return problems
    scene_dir = base / "scene"
    table, problems = _class_table_for(scene_dir, id_source)
    if table is not None:
        problems += class_table_problems(table, cat)
    rgb, other = _files(scene_dir / RGB_DIR, ".png")
    if not (scene_dir / RGB_DIR).is_dir():
        problems.append(Problem(scene_dir / RGB_DIR, "folder", "missing: the scene images"))
    problems += [Problem(o, "file", "not a .png scene image (ignored)", "warning") for o in other]
    for sub, ext in ((CLASS_DIR, ".npy"), (INSTANCE_DIR, ".npy"), (XML_DIR, ".xml"), (DEPTH_DIR, ".npy"),
                     (ATTRIBUTE_DIR, ".json")):
        found, other = _files(scene_dir / sub, ext)
        problems += [Problem(o, "file", f"not a {ext} file (ignored)", "warning") for o in other]
        problems += [Problem(p, "file", f"annotation without an RGB image ({RGB_DIR}/{s}.png is missing)")
                     for s, p in found.items() if s not in rgb]
    for sid in sorted(rgb):
        problems += _build_scene(scene_dir, sid, table, cat, id_source=id_source, depth_unit=depth_unit,
                                 box_tolerance=box_tolerance, min_pixels=min_pixels)[1]
    problems += _crops(base, cat)[1]
    if raise_on_error:
        raise_on_errors(problems)
    return problems


__all__ = [
    "ATTRIBUTE_DIR", "BOX_TOLERANCE", "CLASS_DIR", "CLASS_NAMES", "DEPTH_DIR", "DEPTH_UNITS", "INSTANCE_DIR",
    "RGB_DIR", "SPLITS", "XML_DIR", "ClassTable", "DataFormatError", "HOTSCrop", "HOTSScene", "HOTSScenes",
    "Problem", "VOCObject", "class_table_problems", "hots_object_crops", "hots_root",
    "hots_scene_ids", "hots_splits", "image_plane_box", "load_hots_scene", "normalise_name", "read_class_names",
    "read_voc", "resolve_class", "scene_kind", "validate_hots",
]
