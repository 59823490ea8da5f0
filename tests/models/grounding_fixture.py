"""A tiny dataset built by code for the grounder tests: sampled layouts, random well-typed programs
answered by the symbolic executor, and a synthetic feature cache in the real format whose visual
features are noisy one-hot codes of the objects' attributes (no visual encoder involved)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch

from nsman.data.features import FeatureCache, SceneFeatures, feature_cache_path, save_feature_cache
from nsman.domain.vocabulary import vocabulary
from nsman.dsl.executor import execute
from nsman.dsl.primitives import Type
from nsman.dsl.sampling import random_program
from nsman.scene.io import save_scene
from nsman.scene.sample import LayoutConfig, sample_layout
from tests.compose import compose_config

torch.set_num_threads(1)  # the CPU is shared: one thread per test process is faster and fairer
ENCODER = "synthetic"
TASK_OF_TYPE = {Type.OBJ: "ref", Type.INT: "count", Type.BOOL: "exist", Type.ACTION: "grasp"}


def synthetic_visual(scene, rng, noise: float = 0.1, extra: int = 8) -> torch.Tensor:
    v = vocabulary()
    cols = [("color", v.values("color")), ("material", v.values("material")), ("category", v.values("category"))]
    dim = sum(len(vals) for _, vals in cols) + extra
    out = np.zeros((len(scene), dim), dtype=np.float32)
    for i, o in enumerate(scene.objects):
        off = 0
        for attr, vals in cols:
            out[i, off + vals.index(o.attribute(attr))] = 1.0
            off += len(vals)
    out += noise * rng.standard_normal(out.shape).astype(np.float32)
    return torch.from_numpy(out)


def write_synthetic_split(root: Path, split: str, scenes, rng, per_scene: int = 66) -> None:
    """The synthetic feature cache (GT boxes, :func:`synthetic_visual` features) and generated questions of
    one split of scenes whose scene.json files are already under ``root``."""
    from nsman.questions.generate import generate_questions

    cache = FeatureCache(meta={"encoder": ENCODER, "segmentation": "gt", "split": split, "dim": 0})
    for scene in scenes:
        vis = synthetic_visual(scene, rng)
        cache.scenes[scene.scene_id] = SceneFeatures(scene.scene_id, torch.tensor(scene.ids), vis,
                                                     torch.tensor(scene.boxes, dtype=torch.float32))
        cache.meta["dim"] = int(vis.shape[1])
    save_feature_cache(cache, feature_cache_path(root, ENCODER, "gt", split))
    generate_questions(root / "scenes" / split, root / "questions" / f"{split}.jsonl", per_scene=per_scene, seed=0,
                       split=split)


def build_tiny_dataset(root: Path, n_train: int = 40, n_val: int = 12, programs_per_scene: int = 30, seed: int = 0) -> Path:
    rng = np.random.default_rng(seed)
    for split, n in (("train", n_train), ("val", n_val)):
        cache = FeatureCache(meta={"encoder": ENCODER, "segmentation": "gt", "split": split, "dim": 0})
        records = []
        for i in range(n):
            sid = f"{split}_{i:06d}"
            scene = sample_layout(rng, LayoutConfig(n_objects=int(rng.integers(4, 9))), scene_id=sid)
            save_scene(scene, root / "scenes" / split / sid / "scene.json")
            vis = synthetic_visual(scene, rng)
            boxes = torch.tensor(scene.boxes, dtype=torch.float32) + 0.003 * torch.randn(len(scene), 6)
            cache.scenes[sid] = SceneFeatures(sid, torch.tensor(scene.ids), vis, boxes)
            cache.meta["dim"] = int(vis.shape[1])
            for j in range(programs_per_scene):
                p = random_program(rng, scene)
                res = execute(p, scene)
                if not res.ok:
                    continue
                task = TASK_OF_TYPE.get(res.answer_type, "query")
                records.append({"id": f"{sid}-{j:03d}", "scene_id": sid, "split": split, "task": task,
                                "program": str(p), "answer": res.answer_json()})
        save_feature_cache(cache, feature_cache_path(root, ENCODER, "gt", split))
        qdir = root / "questions"
        qdir.mkdir(parents=True, exist_ok=True)
        (qdir / f"{split}.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
    return root


_TRAINED: dict[str, tuple[Path, Path]] = {}


def trained_tiny(epochs: int = 20, text_model: str = "hashing") -> tuple[Path, Path, dict]:
    """Train the grounders stage once per test session on the tiny dataset; (checkpoint, dataset dir, metrics)."""
    key = f"e{epochs}-{text_model}"
    if key not in _TRAINED:
        import tempfile

        from nsman.pipelines.train import run

        tmp = Path(tempfile.mkdtemp(prefix="nsman-grounders-"))
        data = build_tiny_dataset(tmp / "data" / "tiny")
        cfg = compose_config("train", tmp, "stage=grounders", f"datamodule.encoder={ENCODER}", "datamodule.segmentation=gt",
                             f"model.text_model={text_model}", f"trainer.max_epochs={epochs}", dataset=data)
        out = run(cfg)
        _TRAINED[key] = (Path(out["checkpoint"]), data, out["metrics"])
    return _TRAINED[key]
