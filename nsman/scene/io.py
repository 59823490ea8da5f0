"""SceneGraph <-> JSON, with validation that names the bad field, and atomic writes."""

from __future__ import annotations

import json
import math
import os
import tempfile
from functools import cache
from pathlib import Path
from typing import Any

from nsman.checkpoint import InputError
from nsman.scene.graph import Grasp, SceneGraph, SceneObject, Workspace

FORMAT_VERSION = 1


class SceneValidationError(InputError, ValueError):
    """A scene file or dict is malformed; the message names the source and the field."""


def scene_to_dict(scene: SceneGraph) -> dict[str, Any]:
    """JSON-ready dict; floats are written unrounded so that a round trip is exact."""

    def obj(o: SceneObject) -> dict[str, Any]:
        d: dict[str, Any] = {
            "id": o.id,
            "instance": o.instance,
            "category": o.category,
            "color": o.color,
            "material": o.material,
            "box": list(o.box),
            "pose": list(o.pose),
        }
        if o.bbox2d is not None:
            d["bbox2d"] = list(o.bbox2d)
        if o.grasp is not None:
            g = o.grasp
            d["grasp"] = {"u": g.u, "v": g.v, "angle": g.angle, "width": g.width, "quality": g.quality}
            if g.position is not None:
                d["grasp"]["position"] = list(g.position)
        return d

    ws = scene.workspace
    return {
        "version": FORMAT_VERSION,
        "scene_id": scene.scene_id,
        "workspace": {"width": ws.width, "depth": ws.depth, "height": ws.height},
        "objects": [obj(o) for o in scene.objects],
    }


MAX_ID = 2**31  # object ids are instance ids of mask.png; a bound keeps them in an int array


def _shown(v: Any) -> str:
    """``repr(v)``, a huge int as its digit count (so an error stays one short line)."""
    if isinstance(v, int) and not isinstance(v, bool) and abs(v) >= 10**30:
        return f"a {len(str(abs(v)))}-digit integer"
    r = repr(v)
    return r if len(r) <= 60 else r[:57] + "..."


def finite_numbers(value: Any, n: int, where: str) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or len(value) != n:
        got = f"{len(value)} values" if isinstance(value, (list, tuple)) else type(value).__name__
        raise SceneValidationError(f"{where}: expected a list of {n} numbers, got {got}")
    out = []
    for i, v in enumerate(value):
        try:
            f = float(v) if not isinstance(v, bool) and isinstance(v, (int, float)) else math.nan
        except OverflowError:  # an int beyond float range
            f = math.inf
        if not math.isfinite(f):
            raise SceneValidationError(f"{where}[{i}]: expected a finite number, got {_shown(v)}")
        out.append(f)
    return tuple(out)


def _number(d: dict, key: str, where: str) -> float:
    if key not in d:
        raise SceneValidationError(f"{where}.{key}: missing")
    return finite_numbers([d[key]], 1, f"{where}.{key}")[0]


def _string(d: dict, key: str, where: str) -> str:
    v = d.get(key)
    if not isinstance(v, str) or not v:
        raise SceneValidationError(f"{where}.{key}: expected a non-empty string, got {v!r}")
    return v


ATTRIBUTES = ("category", "color", "material")
# Normalised box centres of objects on the table are x in [-0.5, 0.5], y in [0, 1], z in [0, 1]; a centre
# farther out than this margin is a unit or hand-editing mistake (metres, pixels) that no relation would match.
CENTRE_RANGE = ((-1.0, 1.0), (-0.5, 1.5), (-0.5, 1.5))


@cache
def known_values(attribute: str) -> frozenset[str]:
    """The values of ``attribute`` a scene may hold: the vocabulary's concepts and both catalogues' values."""
    from nsman.domain.catalogue import hots, synhots
    from nsman.domain.vocabulary import vocabulary

    cats = (synhots(), hots())
    return frozenset(vocabulary().values(attribute)) | {getattr(i, attribute) for c in cats for i in c}


def _known(value: str, attribute: str, where: str) -> str:
    known = known_values(attribute)
    if value not in known:
        near = [k for k in sorted(known) if k.lower() == value.lower().strip()]
        hint = f"did you mean {near[0]!r}?" if near else f"known: {', '.join(sorted(known))}"
        raise SceneValidationError(f"{where}.{attribute}: {value!r} is not a known {attribute} ({hint})")
    return value


def scene_from_dict(d: Any, source: str = "scene") -> SceneGraph:
    """Build a SceneGraph from its JSON dict; every error names ``source`` and the field path."""
    if not isinstance(d, dict):
        raise SceneValidationError(f"{source}: expected a JSON object at the top level")
    version = d.get("version", FORMAT_VERSION)
    if version != FORMAT_VERSION:
        raise SceneValidationError(f"{source}: version: unsupported scene format {version!r}")
    ws_raw = d.get("workspace", {})
    if not isinstance(ws_raw, dict):
        raise SceneValidationError(f"{source}: workspace: expected an object")
    ws_vals = {k: _number(ws_raw, k, f"{source}: workspace") for k in ("width", "depth", "height") if k in ws_raw}
    if any(v <= 0 for v in ws_vals.values()):
        raise SceneValidationError(f"{source}: workspace: extents must be positive")
    objs_raw = d.get("objects")
    if not isinstance(objs_raw, list):
        raise SceneValidationError(f"{source}: objects: expected a list")
    objects = []
    seen: set[int] = set()
    for i, o in enumerate(objs_raw):
        where = f"{source}: objects[{i}]"
        if not isinstance(o, dict):
            raise SceneValidationError(f"{where}: expected an object")
        oid = o.get("id")
        if isinstance(oid, bool) or not isinstance(oid, int) or not 0 < oid < MAX_ID:
            raise SceneValidationError(f"{where}.id: expected a positive integer below 2**31, got {_shown(oid)}")
        if oid in seen:
            raise SceneValidationError(f"{where}.id: duplicate id {oid}")
        seen.add(oid)
        box = finite_numbers(o.get("box"), 6, f"{where}.box")
        if min(box[3:]) <= 0:
            raise SceneValidationError(f"{where}.box: sizes lx, ly, lz must be positive, got {box[3:]}")
        for axis, v, (lo, hi) in zip("xyz", box[:3], CENTRE_RANGE):
            if not lo <= v <= hi:
                raise SceneValidationError(f"{where}.box: centre {axis}={v:g} is outside the workspace (normalised: "
                                           "x in [-0.5, 0.5], y and z in [0, 1]; metres divide by the workspace extents)")
        grasp = None
        if o.get("grasp") is not None:
            g = o["grasp"]
            gw = f"{where}.grasp"
            if not isinstance(g, dict):
                raise SceneValidationError(f"{gw}: expected an object")
            pos = finite_numbers(g["position"], 3, f"{gw}.position") if g.get("position") is not None else None
            grasp = Grasp(*(_number(g, k, gw) for k in ("u", "v", "angle", "width", "quality")), position=pos)
        objects.append(
            SceneObject(
                id=oid,
                instance=_string(o, "instance", where),
                category=_known(_string(o, "category", where), "category", where),
                color=_known(_string(o, "color", where), "color", where),
                material=_known(_string(o, "material", where), "material", where),
                box=box,  # type: ignore[arg-type]
                pose=finite_numbers(o.get("pose", [0, 0, 0, 0]), 4, f"{where}.pose"),  # type: ignore[arg-type]
                bbox2d=finite_numbers(o["bbox2d"], 4, f"{where}.bbox2d") if o.get("bbox2d") is not None else None,  # type: ignore[arg-type]
                grasp=grasp,
            )
        )
    scene_id = d.get("scene_id", "")
    if not isinstance(scene_id, str):
        raise SceneValidationError(f"{source}: scene_id: expected a string")
    return SceneGraph(objects=tuple(objects), workspace=Workspace(**ws_vals), scene_id=scene_id)


def _umask() -> int:
    """The process umask, read without changing it where Linux shows it (os.umask sets it, briefly, for
    every thread)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except OSError:
        pass
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in the same folder and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, 0o666 & ~_umask())  # mkstemp makes 0600; a dataset is shared like any other file
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def save_scene(scene: SceneGraph, path: str | os.PathLike) -> None:
    atomic_write_text(path, json.dumps(scene_to_dict(scene), indent=1) + "\n")


def read_text(path: str | os.PathLike, error: type[InputError] = SceneValidationError) -> str:
    """A UTF-8 text file; missing, a folder, unreadable or not UTF-8 is one ``error`` naming the file."""
    path = Path(path)
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise error(f"{path}: no such file") from None
    except UnicodeDecodeError as e:
        raise error(f"{path}: not UTF-8 text (byte {e.start}); regenerate or fix the file") from None
    except OSError as e:
        raise error(f"{path}: cannot read ({e.strerror})") from None


def read_json(path: str | os.PathLike, error: type[InputError] = SceneValidationError) -> Any:
    """The JSON value in a file; every way it can be unreadable (missing, a folder, not UTF-8, malformed,
    nested too deeply, a number too long to convert) is one ``error`` naming the file."""
    return parse_json(read_text(path, error), str(path), error)


def parse_json(text: str, source: str, error: type[InputError] = SceneValidationError) -> Any:
    """``json.loads(text)``; a malformed text is one ``error`` naming ``source`` (and the line)."""
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise error(f"{source}: malformed JSON at line {e.lineno} column {e.colno}: {e.msg}") from None
    except RecursionError:
        raise error(f"{source}: malformed JSON: nested too deeply") from None
    except ValueError as e:  # e.g. an integer of more than 4,300 digits
        raise error(f"{source}: malformed JSON: {str(e).split(';')[0]}") from None


def load_scene(path: str | os.PathLike) -> SceneGraph:
    """Read and validate a scene.json; errors name the file (and the field)."""
    return scene_from_dict(read_json(path), source=str(path))
