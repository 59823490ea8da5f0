"""SynHOTS-style dataset generation: scenes on disk (DESIGN.md section 3), resumable and deterministic.

``run(cfg)`` (called by ``scripts/generate_data.py``) writes ``data/<name>/``:

- ``meta.json``: catalogue, camera intrinsics and pose, workspace, generator version, seed, config;
- ``scenes/<split>/<scene_id>/{rgb.png, depth.png (uint16 mm), mask.png (instance ids), scene.json}``;
- ``questions/<split>.jsonl`` through the question engine when it exposes ``generate_questions``;
- ``README.md`` (dataset card with statistics) and ``contact_sheet.png`` / ``categories.png``.

The objects come from ``data.catalogue`` (``synhots``, default; ``hots``: the 46 HOTS instances as
procedural models, :func:`nsman.domain.catalogue.hots_sim`) and the appearance from ``data.look``
(``synhots``, default; ``hots``: :data:`nsman.world.looks.HOTS`); both defaults leave a dataset's files
byte for byte what they were before these options existed (its meta.json included).

Every scene depends only on ``(seed, split, index)``, so any number of workers and any resume give
identical files. A scene is written into a hidden temporary folder and renamed into place, so a
killed run never leaves a half-written scene; a rerun removes stale temporaries, re-checks the
finished scenes (an invalid one is regenerated) and renders only the missing ones.

Sharded (``shard=i/n``): the run renders only the scenes whose index (within its split) is ``i`` mod ``n``,
so ``n`` processes or machines sharing ``out_dir`` split the work; each shard resumes like a whole run and
touches only its own scenes and temporaries. Since a scene depends only on ``(seed, split, index)``, the
union of the shards is byte for byte the unsharded run. Questions, the manifest and the card need every
scene: a shard writes them only if it finds every scene of every split present when its own are done
(under a lock on ``<out_dir>/.finish.lock``, so two shards never write them at once); the last shard to
finish does it, and rerunning any shard (or the unsharded command) afterwards does it too.
"""

from __future__ import annotations

import hashlib
import json
import logging
import multiprocessing as mp
import os
import shutil
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from nsman.checkpoint import ConfigError, InputError, exit_on_input_error
from nsman.domain.catalogue import CATALOGUES, Catalogue
from nsman.scene.dataset import (
    camera_from_meta,
    load_meta,
    load_questions,
    questions_path,
    scene_dirs,
    scene_id,
    split_dir,
    validate_scene_dir,
)
from nsman.scene.graph import SceneGraph, Workspace
from nsman.scene.io import SceneValidationError, atomic_write_text, read_json, save_scene

log = logging.getLogger(__name__)

GENERATOR_VERSION = "nsman.world/1"
SPLITS = ("train", "val", "gen_test")
SPLIT_CODE = {"train": 1, "val": 2, "gen_test": 3}
LOOK_STREAM = 7  # the fifth SeedSequence entry of a scene's look stream (the layout's has four)
DEFAULT_CATALOGUE = DEFAULT_LOOK = "synhots"


@dataclass(frozen=True)
class GenConfig:
    name: str = "mini"
    out_dir: str = "data/mini"
    seed: int = 0
    splits: tuple[tuple[str, int], ...] = (("train", 200), ("val", 50), ("gen_test", 50))
    width: int = 320
    height: int = 240
    n_objects: tuple[int, int] = (4, 10)
    crowded_fraction: float = 0.3
    distractors: tuple[int, int] = (1, 3)
    per_scene: int = 66
    settle_time: float = 0.6
    shadows: bool = True
    antialias: bool = False
    workers: int = 2
    progress: bool = True
    questions: bool = True
    shard: tuple[int, int] = (0, 1)  # (i, n): only the scenes whose index is i mod n
    catalogue: str = DEFAULT_CATALOGUE  # a key of nsman.domain.catalogue.CATALOGUES
    look: str = DEFAULT_LOOK  # a key of nsman.world.looks.LOOKS
    paraphrase: float = 0.0  # share of the train split's questions rephrased (nsman.questions.paraphrase)

    @staticmethod
    def from_cfg(cfg: Any) -> GenConfig:
        """From the composed Hydra config (``configs/generate.yaml`` + ``configs/data/*.yaml``)."""
        d = cfg["data"]

        def need(mapping, key, where, typ=None, default=...):
            """``mapping[key]`` (as ``typ``: int, float or bool); missing or mistyped: a ConfigError naming it."""
            if key not in mapping and default is ...:
                raise ConfigError(f"{where + '.' if where else ''}{key}: missing from the config")
            v = mapping.get(key, default)
            if typ is None:
                return v
            ok = (isinstance(v, bool) if typ is bool else
                  not isinstance(v, bool) and isinstance(v, int if typ is int else (int, float)))
            if not ok:
                name = {int: "an integer", float: "a number", bool: "true or false"}[typ]
                raise ConfigError(f"{where + '.' if where else ''}{key}: expected {name}, got {v!r}")
            return typ(v)

        splits = need(d, "splits", "data")
        if not isinstance(splits, dict):
            raise ConfigError(f"data.splits: expected a mapping split -> number of scenes, got {splits!r}")
        for s, n in splits.items():
            if s not in SPLITS:
                raise ConfigError(f"data.splits.{s}: unknown split (choose from {', '.join(SPLITS)})")
            if isinstance(n, bool) or not isinstance(n, int) or n < 0:
                raise ConfigError(f"data.splits.{s}: expected a non-negative integer, got {n!r}")
        n_obj = need(d, "n_objects", "data")
        if not (isinstance(n_obj, (list, tuple)) and len(n_obj) == 2
                and all(isinstance(v, int) and not isinstance(v, bool) for v in n_obj)):
            raise ConfigError(f"data.n_objects: expected [min, max] integers, got {n_obj!r}")
        lo, hi = n_obj
        if not 1 <= lo <= hi:
            raise ConfigError(f"data.n_objects: expected [min, max] with 1 <= min <= max, got {[lo, hi]}")
        image = need(d, "image", "data")
        r = cfg.get("render", {}) or {}
        catalogue = str(d.get("catalogue", DEFAULT_CATALOGUE))
        if catalogue not in CATALOGUES:
            raise ConfigError(f"data.catalogue: {catalogue!r} is not one of {', '.join(CATALOGUES)}")
        look = str(d.get("look", DEFAULT_LOOK))
        from nsman.world.looks import get_look

        get_look(look)  # a ConfigError naming data.look
        return GenConfig(
            name=str(need(d, "name", "data")),
            out_dir=str(need(cfg, "out_dir", "")),
            seed=need(d, "seed", "data", int),
            splits=tuple((str(s), int(n)) for s, n in splits.items()),
            width=need(image, "width", "data.image", int),
            height=need(image, "height", "data.image", int),
            n_objects=(int(lo), int(hi)),
            crowded_fraction=need(d, "crowded_fraction", "data", float, 0.3),
            distractors=tuple(int(v) for v in d.get("distractors", (1, 3))),  # type: ignore[arg-type]
            per_scene=need(d, "per_scene", "data", int, 66),
            settle_time=need(r, "settle_time", "render", float, 0.6),
            shadows=need(r, "shadows", "render", bool, True),
            antialias=need(r, "antialias", "render", bool, False),
            workers=need(cfg, "workers", "", int, 2),
            progress=need(cfg, "progress", "", bool, True),
            questions=need(cfg, "questions", "", bool, True),
            shard=parse_shard(cfg.get("shard")),
            catalogue=catalogue,
            look=look,
            paraphrase=need(d, "paraphrase", "data", float, 0.0),
        )

    def identity(self) -> dict[str, Any]:
        """What fixes the content of the files (a resume must match it)."""
        d = asdict(self)
        for k in ("out_dir", "workers", "progress", "questions", "splits", "shard", "paraphrase"):  # questions are rewritten every run
            d.pop(k)
        for k, default in (("catalogue", DEFAULT_CATALOGUE), ("look", DEFAULT_LOOK)):
            if d[k] == default:  # absent, as before the option existed: old datasets resume unchanged
                d.pop(k)
        return d

    def catalogue_obj(self) -> Catalogue:
        return CATALOGUES[self.catalogue]()

    def look_obj(self):
        from nsman.world.looks import get_look

        return get_look(self.look)


def parse_shard(value: Any) -> tuple[int, int]:
    """``shard=i/n`` (text ``"i/n"``, 0 <= i < n) as ``(i, n)``; None: the whole dataset, ``(0, 1)``."""
    if value is None:
        return (0, 1)
    parts = value.split("/") if isinstance(value, str) else []
    if len(parts) == 2 and all(p.strip().isdigit() for p in parts):
        i, n = int(parts[0]), int(parts[1])
        if 0 <= i < n:
            return (i, n)
    raise ConfigError(f"shard: expected i/n with 0 <= i < n (e.g. shard=0/4 ... shard=3/4), got {value!r}")


def in_shard(index: int, shard: tuple[int, int]) -> bool:
    return index % shard[1] == shard[0]


def scene_rng(seed: int, split: str, index: int, attempt: int = 0) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([seed, SPLIT_CODE[split], index, attempt]))


# ----------------------------------------------------------------------------------------------
# one scene


_RENDERER = None


def _renderer(cfg: GenConfig):
    global _RENDERER
    if _RENDERER is None:
        from nsman.world.render import RenderConfig, SceneRenderer

        _RENDERER = SceneRenderer(RenderConfig(width=cfg.width, height=cfg.height, shadows=cfg.shadows,
                                               antialias=cfg.antialias, settle_time=cfg.settle_time,
                                               look=cfg.look_obj()),
                                  catalogue=cfg.catalogue_obj())
    return _RENDERER


def _close_renderer() -> None:
    global _RENDERER
    if _RENDERER is not None:
        _RENDERER.close()
        _RENDERER = None


def on_table(scene: SceneGraph, ws: Workspace) -> bool:
    """Every settled object rests on the table top, inside the workspace, upright-ish."""
    for o in scene.objects:
        (x, y, z), (lx, ly, lz) = ws.metric_box(o.box)
        if z - lz / 2 < -0.005 or abs(x) + lx / 2 > ws.width / 2 + 0.05 or y - ly / 2 < -0.05 or y + ly / 2 > ws.depth + 0.05:
            return False
    return True


def make_scene(cfg: GenConfig, split: str, index: int):
    """Sample, settle, render and annotate scene (split, index); retries (new sub-seed) if an
    object left the table."""
    from nsman.scene.sample import LayoutConfig, sample_layout

    r = _renderer(cfg)
    for attempt in range(10):
        rng = scene_rng(cfg.seed, split, index, attempt)
        n = int(rng.integers(cfg.n_objects[0], cfg.n_objects[1] + 1))
        mode = "crowded" if rng.random() < cfg.crowded_fraction else "scattered"
        dis = int(rng.integers(cfg.distractors[0], cfg.distractors[1] + 1))
        layout = sample_layout(rng, LayoutConfig(n_objects=n, mode=mode, distractors=min(dis, n - 1)),
                               r.catalogue, r.workspace, scene_id(split, index))
        look = r.cfg.look
        if look.varies or look.noisy:  # its own stream: the layout is the same whatever the look
            lrng = np.random.default_rng(np.random.SeedSequence([cfg.seed, SPLIT_CODE[split], index, attempt,
                                                                 LOOK_STREAM]))
            out = r.render(layout, variant=index, rng=lrng)
        else:
            out = r.render(layout)
        if on_table(out.scene, r.workspace):
            return out, mode
    raise RuntimeError(f"scene {scene_id(split, index)}: objects left the table in 10 attempts")


def _write_png(path: Path, img: np.ndarray) -> None:
    import cv2

    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
    ok = cv2.imwrite(str(path), img)
    if not ok:
        raise OSError(f"{path}: could not write PNG")


def write_scene(out, split_dir: Path) -> Path:
    """Write one rendered scene atomically: temp folder, then rename into place."""
    sid = out.scene.scene_id
    final = split_dir / sid
    tmp = split_dir / f".{sid}.tmp-{os.getpid()}"
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    _write_png(tmp / "rgb.png", out.rgb)
    _write_png(tmp / "depth.png", out.depth_mm)
    _write_png(tmp / "mask.png", out.mask)
    save_scene(out.scene, tmp / "scene.json")
    if final.exists():  # an invalid leftover that the caller chose to replace
        shutil.rmtree(final)
    os.rename(tmp, final)
    return final


def _work(args) -> tuple[str, int, str, float]:
    cfg, split, index, split_dir = args
    out, mode = make_scene(cfg, split, index)
    write_scene(out, Path(split_dir))
    return split, index, mode, out.max_speed


PR_SET_PDEATHSIG = 1  # linux/prctl.h


def _die_with_parent(parent: int | None = None) -> bool:
    """Ask the kernel to SIGKILL this process when its parent dies (Linux ``prctl(PR_SET_PDEATHSIG)``): a
    SIGKILLed generator leaves no pool worker rendering on (and racing a resumed run). If the parent
    ``parent`` is already gone, exit now. False where the platform has no prctl."""
    import ctypes
    import ctypes.util
    import signal

    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        ok = libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False
    if ok and parent is not None and os.getppid() != parent:  # it died before the call
        os._exit(1)
    return ok


def _init_worker(parent: int | None = None) -> None:
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _die_with_parent(parent)


# ----------------------------------------------------------------------------------------------
# validation


def _complete(path: Path, cfg: GenConfig) -> bool:
    try:
        validate_scene_dir(path, cfg.width, cfg.height)
        return True
    except SceneValidationError as e:
        log.warning("regenerating %s (%s)", path.name, e)
        return False


# ----------------------------------------------------------------------------------------------
# the whole dataset


def camera_for(cfg: GenConfig):
    return cfg.look_obj().camera(cfg.width, cfg.height)


def write_meta(cfg: GenConfig, root: Path) -> None:
    import mujoco

    from nsman.world.assets import COLOR_RGB, EXTRA_COLOR_RGB, MATERIAL_PARAMS

    ws = Workspace()
    meta = {
        "name": cfg.name,
        "generator_version": GENERATOR_VERSION,
        "engine": f"mujoco {mujoco.__version__}",
        "gl_backend": os.environ.get("MUJOCO_GL", ""),
        "seed": cfg.seed,
        "config": json.loads(json.dumps(cfg.identity())),
        "splits": dict(cfg.splits),
        "camera": camera_for(cfg).to_meta(),
        "workspace": {"width": ws.width, "depth": ws.depth, "height": ws.height,
                      "frame": "robot base at the middle of the table's near edge; x right, y away, z up from the table top; "
                               "boxes normalised by (width, depth, height)"},
        "depth": {"unit": "mm", "dtype": "uint16", "invalid": 0},
        "mask": {"dtype": "uint8", "background": 0, "ids": "scene.json objects[].id"},
        "looks": {"colors_rgb": COLOR_RGB, "material_params": MATERIAL_PARAMS},
        "catalogue": [
            {"instance": i.name, "supercategory": i.supercategory, "category": i.category, "color": i.color,
             "material": i.material, "shape": i.shape, "dims_m": list(i.dims)}
            for i in cfg.catalogue_obj()
        ],
    }
    if cfg.catalogue != DEFAULT_CATALOGUE or cfg.look != DEFAULT_LOOK:  # keys SynHOTS's meta.json never had
        meta["catalogue_name"] = cfg.catalogue_obj().name
        meta["looks"]["colors_rgb"] = {**COLOR_RGB, **EXTRA_COLOR_RGB}
        meta["scene_look"] = cfg.look_obj().to_meta()
    path = root / "meta.json"
    if path.exists():
        try:
            old = json.loads(path.read_text())
        except json.JSONDecodeError as e:
            raise ConfigError(f"{path}: malformed JSON ({e.msg}); delete it or choose another out_dir") from None
        if old.get("scene_look") != json.loads(json.dumps(meta.get("scene_look"))):
            raise ConfigError(f"{path}: an existing dataset rendered with other {cfg.look!r} look settings "
                              "(nsman/world/looks.py changed); set overwrite=true or choose another out_dir")
        if old.get("config") != meta["config"] or old.get("generator_version") != GENERATOR_VERSION:
            raise ConfigError(
                f"{path}: an existing dataset with a different config or generator version "
                f"(config {old.get('config')} vs {meta['config']}); set overwrite=true or choose another out_dir"
            )
    atomic_write_text(path, json.dumps(meta, indent=1) + "\n")


def _index(name: str) -> int | None:
    """The scene index in a scene folder's name (``train_000012``) or its temporary's (``.train_000012.tmp-<pid>``)."""
    stem = name.lstrip(".").split(".tmp-", 1)[0]
    tail = stem.rsplit("_", 1)[-1]
    return int(tail) if tail.isdigit() else None


def pending(cfg: GenConfig, root: Path) -> list[tuple[str, int]]:
    """This run's scenes (its shard's) that are missing or invalid; removes its stale temporaries and
    its scenes beyond a split's size."""
    todo = []
    for split, n in cfg.splits:
        d = split_dir(root, split)
        d.mkdir(parents=True, exist_ok=True)
        for stale in d.glob(".*.tmp-*"):
            if (i := _index(stale.name)) is None or in_shard(i, cfg.shard):  # another shard's may be in use
                shutil.rmtree(stale, ignore_errors=True)
        for i in range(n):
            p = d / scene_id(split, i)
            if in_shard(i, cfg.shard) and not (p.exists() and _complete(p, cfg)):
                todo.append((split, i))
        for extra in d.glob(f"{split}_" + "[0-9]" * 6):  # a scene of an earlier, larger run of this split
            if extra.is_dir() and int(extra.name.rsplit("_", 1)[1]) >= n and in_shard(_index(extra.name), cfg.shard):
                log.warning("removing %s (the split now has %d scenes)", extra, n)
                shutil.rmtree(extra)
    return todo


def generate_scenes(cfg: GenConfig) -> dict[str, Any]:
    """Render every missing scene of every split; returns timing info."""
    root = Path(cfg.out_dir)
    root.mkdir(parents=True, exist_ok=True)
    write_meta(cfg, root)
    todo = pending(cfg, root)
    total = sum(1 for _, n in cfg.splits for i in range(n) if in_shard(i, cfg.shard))
    log.info("%s: %d of %d scenes to render (%d workers%s)", root, len(todo), total, cfg.workers,
             "" if cfg.shard == (0, 1) else f", shard {cfg.shard[0]}/{cfg.shard[1]}")
    jobs = [(cfg, s, i, str(split_dir(root, s))) for s, i in todo]
    t0 = time.time()
    bar = None
    if cfg.progress:
        from tqdm import tqdm

        bar = tqdm(total=total, initial=total - len(todo), desc=f"scenes {cfg.name}", unit="scene", dynamic_ncols=True)
    try:
        if cfg.workers <= 1 or len(jobs) <= 1:
            for j in jobs:
                _work(j)
                if bar:
                    bar.update(1)
            _close_renderer()
        else:
            ctx = mp.get_context("spawn")  # no GL context may cross a fork
            with ctx.Pool(cfg.workers, initializer=_init_worker, initargs=(os.getpid(),), maxtasksperchild=None) as pool:
                for _ in pool.imap_unordered(_work, jobs, chunksize=1):
                    if bar:
                        bar.update(1)
    finally:
        if bar:
            bar.close()
    dt = time.time() - t0
    return {"rendered": len(todo), "seconds": dt}


def generate_question_files(cfg: GenConfig, root: Path) -> list[str]:
    """Questions through the question engine, if it is there yet (``nsman.questions.generate``)."""
    try:
        from nsman.questions.generate import generate_questions  # type: ignore[import-not-found]
    except ImportError as e:
        log.warning("questions skipped: nsman.questions.generate.generate_questions is not available (%s)", e)
        return []
    done = []
    for split, n in cfg.splits:
        if n == 0:
            continue
        out = questions_path(root, split)
        generate_questions(scenes_dir=split_dir(root, split), out_path=out, per_scene=cfg.per_scene, seed=cfg.seed, split=split,
                           paraphrase=cfg.paraphrase)
        done.append(str(out))
    return done


def run(cfg: Any) -> dict[str, Any]:
    """Entry point of ``scripts/generate_data.py``: scenes, questions, card. A bad setting or input file
    (ConfigError, an InputError) ends it with one line naming it, exit 2."""
    with exit_on_input_error():
        return _run(cfg)


def _run(cfg: Any) -> dict[str, Any]:
    data = cfg.get("data") or {}
    if data.get("imported"):  # configs/data/hots.yaml: a real dataset read from its release, not rendered
        raise ConfigError(f"data={data.get('name')}: imported, not generated: {data['imported']}")
    gcfg = GenConfig.from_cfg(cfg)
    root = Path(gcfg.out_dir)
    if cfg.get("overwrite", False) and gcfg.shard != (0, 1):
        raise ConfigError(f"overwrite=true with shard={gcfg.shard[0]}/{gcfg.shard[1]}: one shard would delete the others' "
                          f"scenes; delete {root} once before starting the shards")
    if cfg.get("overwrite", False) and root.exists():
        shutil.rmtree(root)
    t0 = time.time()
    info = generate_scenes(gcfg)
    with _finish_lock(root):  # shards: the one that finds every scene present writes questions, card, manifest
        missing = missing_scenes(gcfg, root) if gcfg.shard != (0, 1) else 0
        if missing:
            log.info("shard %d/%d done; %d scenes of other shards missing: questions, card and manifest are written "
                     "by the run that finds every scene present", *gcfg.shard, missing)
            info.update(total_seconds=time.time() - t0, questions=[], missing=missing)
            return info
        qfiles = generate_question_files(gcfg, root) if gcfg.questions else []
        from nsman.world.card import write_card

        stats = write_card(gcfg, root, info)
        write_manifest(root)  # last: the checksums of what this run leaves
    info.update(total_seconds=time.time() - t0, questions=qfiles, stats=stats, missing=0)
    log.info("done: %d scenes rendered in %.1f s (%.1f s total); card %s", info["rendered"], info["seconds"],
             info["total_seconds"], root / "README.md")
    return info


def missing_scenes(cfg: GenConfig, root: Path) -> int:
    """How many scenes of the whole dataset (every shard's) are not present and valid; touches nothing."""
    n_missing = 0
    for split, n in cfg.splits:
        for i in range(n):
            try:
                validate_scene_dir(split_dir(root, split) / scene_id(split, i), cfg.width, cfg.height)
            except InputError:  # missing, or unreadable: the shard that owns it renders it
                n_missing += 1
    return n_missing


class _finish_lock:
    """An exclusive ``flock`` on ``<root>/.finish.lock`` (shards sharing a folder write its last files one at a time)."""

    def __init__(self, root: Path):
        self.path = root / ".finish.lock"

    def __enter__(self):
        import fcntl

        self.f = open(self.path, "w")
        fcntl.flock(self.f, fcntl.LOCK_EX)
        return self

    def __exit__(self, *exc):
        self.f.close()  # releases the lock


MANIFEST = "manifest.json"


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def dataset_files(root: Path) -> list[Path]:
    """The files a dataset's content is: every scene file and question file (hidden temporaries aside)."""
    files = [p for sub in ("scenes", "questions") for p in (root / sub).rglob("*") if p.is_file()]
    return sorted(p for p in files if not any(part.startswith(".") for part in p.relative_to(root).parts))


def dataset_id(root: str | Path) -> str | None:
    """A dataset's identity: the sha256 of its ``manifest.json`` (which holds the sha256 of every scene and
    question file), None when it has none. A regeneration with other questions changes it; a byte-identical
    one does not. Stored with what was trained on the dataset, so a stale run is redone (train.py's
    experiments, Fig. 5's sweeps)."""
    try:
        return hashlib.sha256((Path(root) / MANIFEST).read_bytes()).hexdigest()
    except (FileNotFoundError, NotADirectoryError):
        return None


def write_manifest(root: Path) -> Path:
    """``<root>/manifest.json``: the sha256 of every :func:`dataset_files` file, what validate checks."""
    path = root / MANIFEST
    sums = {p.relative_to(root).as_posix(): _sha256(p) for p in dataset_files(root)}
    atomic_write_text(path, json.dumps({"sha256": sums}, indent=1) + "\n")
    return path


def check_manifest(root: Path) -> int:
    """Every file manifest.json lists exists with its recorded sha256 (a deleted, truncated or hand-edited
    scene or question file is a SceneValidationError naming it), and no scene / question file is unlisted.
    Returns the number of files checked."""
    path = root / MANIFEST
    manifest = read_json(path)
    sums = manifest.get("sha256") if isinstance(manifest, dict) else None
    if not isinstance(sums, dict):
        raise SceneValidationError(f"{path}: sha256: expected an object (file -> sha256)")
    fix = f"regenerate it: python scripts/generate_data.py out_dir={root} (the generator resumes)"
    for rel, want in sorted(sums.items()):
        f = root / rel
        if not f.is_file():
            raise SceneValidationError(f"{f}: listed in {MANIFEST} but missing; {fix}")
        if _sha256(f) != want:
            raise SceneValidationError(f"{f}: content differs from {MANIFEST} (edited or truncated); {fix}")
    unlisted = [p.relative_to(root).as_posix() for p in dataset_files(root) if p.relative_to(root).as_posix() not in sums]
    if unlisted:
        raise SceneValidationError(f"{path}: does not list {', '.join(unlisted[:3])}{' ...' if len(unlisted) > 3 else ''}; "
                                   "a file added after generation")
    return len(sums)


def validate_dataset(root: str | os.PathLike) -> dict[str, int]:
    """Validate every scene of a dataset folder against its meta.json; raises on the first bad one."""
    root = Path(root)
    meta_path = root / "meta.json"
    if not meta_path.is_file():
        raise SceneValidationError(f"{meta_path}: no such file")
    meta = load_meta(root)
    for key in ("camera", "workspace", "catalogue", "seed", "generator_version", "splits"):
        if key not in meta:
            raise SceneValidationError(f"{meta_path}: {key}: missing")
    camera = camera_from_meta(meta)
    if not isinstance(meta["splits"], dict):
        raise SceneValidationError(f"{meta_path}: splits: expected an object (split -> number of scenes)")
    counts = {}
    for split, n in meta["splits"].items():
        dirs = scene_dirs(root, split, must_exist=False, meta=meta)
        for d in dirs:
            validate_scene_dir(d, camera.width, camera.height)
        if n and questions_path(root, split).exists():
            load_questions(root, split)  # every record readable, with its fields
        counts[split] = len(dirs)
    if (root / MANIFEST).is_file():
        check_manifest(root)
    else:
        log.warning("%s: no %s (a dataset generated before content checksums): file contents not checked", root, MANIFEST)
    return counts


def main(argv: list[str] | None = None) -> int:
    """``python -m nsman.world.dataset validate data/mini``: check a generated dataset (exit 0; 2 with one line
    naming the first bad file)."""
    import argparse
    import sys

    ap = argparse.ArgumentParser(prog="python -m nsman.world.dataset")
    ap.add_argument("command", choices=["validate"])
    ap.add_argument("root")
    args = ap.parse_args(argv)
    try:
        counts = validate_dataset(args.root)
    except InputError as e:  # a scene file, an image, meta.json: a user error like every entry point's, exit 2
        print(f"invalid: {e}", file=sys.stderr)
        return 2
    print(f"{args.root}: all scenes valid ({', '.join(f'{s} {n}' for s, n in counts.items())})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
