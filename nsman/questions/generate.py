"""Generating a question file for a set of scenes: scene discovery, per-scene seeds, atomic output.

Scenes come from a directory (every ``**/scene.json`` below it, e.g. ``data/<name>/scenes/train``) or,
for a symbolic-only run without rendering, from the layout sampler: ``sampled:<N>`` gives N scenes
``sampled_<split>_<k>`` drawn by :func:`nsman.scene.sample.sample_layout` (6 to 10 objects,
scattered and crowded, 2 distractors), different per split.
"""

from __future__ import annotations

import hashlib
import json
import random
from collections import Counter
from collections.abc import Iterator
from pathlib import Path

from nsman.checkpoint import ConfigError, MissingInput
from nsman.questions.engine import SPLITS, QuestionEngine
from nsman.questions.paraphrase import paraphrase_records, stream
from nsman.scene.graph import SceneGraph
from nsman.scene.io import SceneValidationError, atomic_write_text, load_scene
from nsman.scene.sample import LayoutConfig, sample_layout

FIELD_ORDER = ("id", "scene_id", "split", "family", "template", "task", "question", "words", "tags", "abstract",
               "program", "program_tokens", "program_abstract", "answer", "args", "split_kind", "paraphrase")


def scene_seed(seed: int, scene_id: str) -> int:
    """A stable per-scene seed from the run seed and the scene id (independent of scene order)."""
    return int.from_bytes(hashlib.sha256(f"{seed}:{scene_id}".encode()).digest()[:8], "little")


def sampled_scenes(n: int, split: str = "train", seed: int = 0) -> Iterator[SceneGraph]:
    for k in range(n):
        sid = f"sampled_{split}_{k:06d}"
        s = scene_seed(seed, sid)
        cfg = LayoutConfig(n_objects=6 + s % 5, mode="crowded" if (s >> 8) % 3 == 0 else "scattered", distractors=2)
        yield sample_layout(s % (2**32), cfg, scene_id=sid)


def scene_paths(directory: Path | str) -> list[Path]:
    d = Path(directory)
    if not d.is_dir():
        raise MissingInput(f"scenes: {d} is not a directory")
    paths = sorted(d.glob("**/scene.json"))
    if not paths:
        raise MissingInput(f"scenes: no scene.json below {d}")
    return paths


def _unique_ids(paths: list[Path]) -> Iterator[SceneGraph]:
    """The scenes of ``paths``; two with one scene_id (their question ids would collide) are a
    SceneValidationError naming both files."""
    seen: dict[str, Path] = {}
    for p in paths:
        scene = load_scene(p)
        if scene.scene_id in seen:
            raise SceneValidationError(f"{p}: scene_id {scene.scene_id!r} is also the scene_id of {seen[scene.scene_id]}; "
                                       "question ids would repeat (give each scene its own id)")
        seen[scene.scene_id] = p
        yield scene


def infer_split(scenes: str, split: str | None) -> str:
    if split:
        if split not in SPLITS:
            raise ConfigError(f"split: {split!r} is not one of {', '.join(SPLITS)}")
        return split
    name = Path(scenes).name
    return name if name in SPLITS else "train"


def default_out(scenes: str, split: str) -> Path:
    """``<dataset>/questions/<split>.jsonl`` for ``<dataset>/scenes/<split>``, else ``data/questions/<split>.jsonl``."""
    p = Path(scenes)
    if not scenes.startswith("sampled:") and p.parent.name == "scenes":
        return p.parent.parent / "questions" / f"{split}.jsonl"
    return Path("data") / "questions" / f"{split}.jsonl"


def _order(rec: dict) -> dict:
    return {k: rec[k] for k in FIELD_ORDER if k in rec}


def write_jsonl_atomic(path: Path | str, records: list[dict]) -> None:
    atomic_write_text(path, "".join(json.dumps(_order(r), ensure_ascii=False) + "\n" for r in records))


def generate_questions(
    scenes_dir: str | Path,
    out_path: str | Path | None,
    per_scene: int = 66,
    seed: int = 0,
    split: str | None = None,
    progress: bool = True,
    engine: QuestionEngine | None = None,
    paraphrase: float = 0.0,
) -> dict:
    """Generate ``per_scene`` questions per scene and write them to ``out_path`` (JSON lines, atomically).

    ``scenes_dir`` is a directory of scenes or ``sampled:<N>``; ``split`` (train, val, gen_test) defaults
    to the directory's name when it is one of those, else train; ``out_path`` None = :func:`default_out`.
    ``paraphrase``: the share of a ``train`` split's questions rephrased into an everyday form with the
    same program (:mod:`nsman.questions.paraphrase`; its own random stream, so the other questions are
    unchanged); other splits are never rephrased. Returns a summary dict.
    """
    scenes_dir = str(scenes_dir)
    split = infer_split(scenes_dir, split)
    out_path = Path(out_path) if out_path else default_out(scenes_dir, split)
    if isinstance(per_scene, bool) or not isinstance(per_scene, int) or per_scene < 1:
        raise ConfigError(f"per_scene: expected a positive integer, got {per_scene!r}")
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise ConfigError(f"seed: expected an integer, got {seed!r}")
    if isinstance(paraphrase, bool) or not isinstance(paraphrase, (int, float)) or not 0 <= paraphrase <= 1:
        raise ConfigError(f"paraphrase: expected a share in [0, 1], got {paraphrase!r}")
    if out_path.is_dir():
        raise ConfigError(f"out: {out_path} is a directory; name the question file to write "
                          "(e.g. out=data/questions/train.jsonl)")
    if scenes_dir.startswith("sampled:"):
        n_text = scenes_dir.split(":", 1)[1]
        if not n_text.isdigit() or int(n_text) < 1:
            raise ConfigError(f"scenes: {scenes_dir!r}: expected sampled:<N> with N a positive integer")
        n = int(n_text)
        scenes: Iterator[SceneGraph] = sampled_scenes(n, split, seed)
        total = n
    else:
        paths = scene_paths(scenes_dir)
        scenes = _unique_ids(paths)
        total = len(paths)
    engine = engine or QuestionEngine()
    records: list[dict] = []
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=total, desc=f"questions [{split}]", unit="scene")
    n_scenes = 0
    short = 0
    for scene in scenes:
        recs = engine.generate_scene(scene, random.Random(scene_seed(seed, scene.scene_id)), per_scene, split)
        if split == "train" and paraphrase > 0:
            recs = paraphrase_records(recs, float(paraphrase), stream(seed, scene.scene_id))
        short += per_scene - len(recs)
        records.extend(recs)
        n_scenes += 1
        if bar is not None:
            bar.update(1)
            bar.set_postfix(questions=len(records))
    if bar is not None:
        bar.close()
    write_jsonl_atomic(out_path, records)
    return {
        "out": str(out_path), "split": split, "scenes": n_scenes, "questions": len(records),
        "short_of_target": short, "per_family": dict(Counter(r["family"] for r in records)),
        "disagreements": engine.stats.disagreements,
        "paraphrased": sum(1 for r in records if r.get("paraphrase")),
    }
