"""``python eval.py task=grounders data=mini [split=val]``: how well the concept grounders perceive.

Prints (Markdown):

1. Top-1 attribute accuracy (Table 3 style): ``query`` over the concept memory's values for every
   detection matched to a ground-truth object, per attribute (category, colour, material).
2. F1 per binary relation and hyper-relation (sigma >= 0.5 over all valid pairs / triples).
3. REF / VQA accuracy of the ground-truth programs run on the NeuralBackend (objects = cached
   detections, ids = matched ground-truth ids) next to the SymbolicBackend (ground-truth scene
   graph): their difference is the perception error. Further rows run the margin filter rule with
   the calibrated floor and the pure Table-1 margin rule (no floor), next to the default rivals
   rule (``task.filter_rule``; docs/grounders.md). Columns follow ``nsman.eval.question_types``.
"""

from __future__ import annotations

import time
from pathlib import Path

import torch
from omegaconf import DictConfig
from torchmetrics.classification import BinaryF1Score

from nsman.checkpoint import load_module, require_file
from nsman.data.features import detection_scene, feature_cache_path, load_feature_cache
from nsman.data.grounding import build_split
from nsman.domain.spatial import HYPER_RELATIONS, RELATIONS
from nsman.dsl.answers import answers_match
from nsman.dsl.backends.symbolic import SymbolicBackend
from nsman.dsl.executor import execute
from nsman.dsl.primitives import ATTRIBUTES
from nsman.eval.question_types import TABLE2_COLUMNS, column_of
from nsman.models.lit_grounders import LitGrounders
from nsman.models.neural_backend import NeuralBackend
from nsman.scene.dataset import load_scenes, questions_path, read_jsonl


@torch.no_grad()
def perception_metrics(module, split) -> dict[str, float]:
    out: dict[str, float] = {}
    for a in ATTRIBUTES:
        lab, ok = split.labels[a], split.matched & (split.labels[a] >= 0)
        out[f"acc_{a}"] = float((module.query_predictions(split, a)[ok] == lab[ok]).float().mean()) if ok.any() else float("nan")
    m = module.model
    rel_e, hyp_e = m.relation_matrix(), m.hyper_matrix()
    f1r = [BinaryF1Score() for _ in RELATIONS]
    f1h = [BinaryF1Score() for _ in HYPER_RELATIONS]
    for s in split.scenes:
        if s.rel_valid.any():
            p = torch.sigmoid(m.relation(s.rel, rel_e))
            for i, f in enumerate(f1r):
                f.update(p[i][s.rel_valid], s.rel_labels[i][s.rel_valid].long())
        if s.hyp_valid.any():
            p = torch.sigmoid(m.hyper(m.hyper_inputs(s.rel), hyp_e))
            for i, f in enumerate(f1h):
                f.update(p[i][s.hyp_valid], s.hyp_labels[i][s.hyp_valid].long())
    out.update({f"f1_{r}": float(f.compute()) for r, f in zip(RELATIONS, f1r)})
    out.update({f"f1_hyper_{h}": float(f.compute()) for h, f in zip(HYPER_RELATIONS, f1h)})
    return out


def program_accuracy(questions, scenes, cache, backends: dict) -> dict[str, dict[str, float]]:
    """Per backend: accuracy per Table-2 column, REF, VQA (every non-REF question) and overall."""
    res: dict[str, dict[str, list[int]]] = {name: {} for name in backends}
    for q in questions:
        col = column_of(q["task"])
        for name, backend in backends.items():
            if name == "symbolic":
                scene = scenes[q["scene_id"]]
            elif q["scene_id"] in cache.scenes:
                scene = detection_scene(cache[q["scene_id"]])
            else:
                scene = None
            ok = scene is not None and answers_match(execute(q["program"], scene, backend, trace=False).answer_json(), q["answer"])
            d = res[name]
            for key in (col, "REF" if col == "REF" else "VQA", "all"):
                d.setdefault(key, []).append(int(ok))
    return {name: {k: 100.0 * sum(v) / len(v) for k, v in d.items()} for name, d in res.items()}


def run(cfg: DictConfig) -> dict:
    torch.set_num_threads(1)
    t = cfg.task
    module = load_module(require_file(t.grounders_ckpt, "task.grounders_ckpt", "train it first: python train.py stage=grounders"),
                         expect=LitGrounders, make="task.grounders_ckpt names the grounders stage's checkpoint")
    encoder, segmentation = module.feature_source(t.encoder, t.segmentation)
    dataset_dir = Path(cfg.paths.dataset_dir)
    split_name = cfg.split
    cache = load_feature_cache(feature_cache_path(dataset_dir, encoder, segmentation, split_name))
    split = build_split(dataset_dir, split_name, cache, with_positives=False)
    perc = perception_metrics(module, split)

    questions = read_jsonl(questions_path(dataset_dir, split_name))
    if t.get("max_questions"):
        questions = questions[: int(t.max_questions)]
    scenes = load_scenes(dataset_dir, split_name, {q["scene_id"] for q in questions})
    rule = str(t.get("filter_rule", "rivals"))
    backends = {"symbolic": SymbolicBackend(),
                "neural": NeuralBackend(module.model, cache.scenes, use_floor=bool(t.use_floor), filter_rule=rule)}
    if rule != "margin":
        backends["neural (margin filter + floor)"] = NeuralBackend(module.model, cache.scenes, filter_rule="margin")
    if t.use_floor:
        backends["neural (Table-1 filter, no floor)"] = NeuralBackend(module.model, cache.scenes, use_floor=False,
                                                                      filter_rule="margin")
    t0 = time.perf_counter()
    acc = program_accuracy(questions, scenes, cache, backends)
    dt = time.perf_counter() - t0

    n_obj = int(split.matched.sum())
    print(f"\n## Grounders on {dataset_dir.name}/{split_name} ({encoder}-{segmentation} features, {len(cache)} scenes, "
          f"{n_obj} matched detections of {len(split.matched)})\n")
    print("| Attribute | Cat | Col | Mat |\n|---|---|---|---|")
    print(f"| top-1 accuracy (%) | {100 * perc['acc_category']:.1f} | {100 * perc['acc_color']:.1f} | {100 * perc['acc_material']:.1f} |\n")
    names = list(RELATIONS) + [f"hyper {h}" for h in HYPER_RELATIONS]
    vals = [perc[f"f1_{r}"] for r in RELATIONS] + [perc[f"f1_hyper_{h}"] for h in HYPER_RELATIONS]
    print("| Relation | " + " | ".join(names) + " |\n|---|" + "---|" * len(names))
    print("| F1 (%) | " + " | ".join(f"{100 * v:.1f}" for v in vals) + " |\n")
    cols = [c for c in TABLE2_COLUMNS if any(c in d for d in acc.values())]
    print(f"Ground-truth programs ({len(questions)} questions, accuracy %):\n")
    print("| Backend | REF | VQA | " + " | ".join(c for c in cols if c != "REF") + " | All |")
    print("|---|---|---|" + "---|" * (len(cols) - ("REF" in cols)) + "---|")
    for name, d in acc.items():
        cells = [d.get("REF", float("nan")), d.get("VQA", float("nan"))] + [d[c] for c in cols if c != "REF"] + [d["all"]]
        print(f"| {name} | " + " | ".join(f"{v:.1f}" for v in cells) + " |")
    sym, neu = acc["symbolic"], acc["neural"]
    print(f"\nPerception error (symbolic - neural): REF {sym.get('REF', 0) - neu.get('REF', 0):.1f}, "
          f"VQA {sym.get('VQA', 0) - neu.get('VQA', 0):.1f} points ({dt:.1f} s for all backends)")
    return {"perception": perc, "programs": acc, "encoder": encoder, "segmentation": segmentation, "split": split_name}
