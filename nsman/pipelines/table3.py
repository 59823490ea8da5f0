"""Table 3 (few-shot transfer of the visual grounders to HOTS) on a HOTS-like dataset (``data=hots_sim``).

``python scripts/reproduce.py table=3 data=hots_sim [ckpt_dir=checkpoints/mini] [epochs=30] ...`` calls :func:`run`:

1. Trains the fine-tune rows on the dataset's ``train`` split (the 22 HOTS "finetune" scenes), each one
   ``python train.py stage=grounders`` run keyed by its settings (:func:`nsman.pipelines.figure5.run_key`) under
   ``checkpoints/<data>/table3/<key>/grounders.ckpt`` (an existing one is reused unless ``retrain``):

   - ``VG-pretrain (k)``, k = 1 / 5 / 20 / full: ``init_from=<ckpt_dir>/grounders.ckpt`` (the SynHOTS grounders:
     weights, concept memory and feature standardisation), ``datamodule.positives=labels`` (every attribute label of
     the supervised objects, as labelled crops) and ``datamodule.per_instance=k`` (k occurrences per catalogue
     instance, drawn with the seed; full: every occurrence), ``model.spatial_weight=0`` (only the visual grounders
     learn; F^R / F^H stay SynHOTS's);
   - ``VG-pretrain (0)``: the SynHOTS grounders unchanged (no run);
   - ``VG-no-pretrain``: from scratch on every occurrence (spatial grounders too: there are no others).

   No validation while training (``trainer.limit_val_batches=0``): the test scenes are never looked at; the final
   weights are the checkpoint. ``epochs`` (``trainer.max_epochs``) is small for CPU.
2. Scores each row on the ``val`` split (the 86 HOTS "test" scenes): Cat / Col / Mat = top-1 ``query`` accuracy of
   every matched detection (:func:`nsman.eval.grounders.perception_metrics`, ``eval.py task=grounders``); REF / VQA =
   execution accuracy of NS-MAN with the SynHOTS tagger + parser (``<ckpt_dir>/tagger.ckpt``, ``reinforce.ckpt``)
   unchanged (``eval.py task=vqa``'s model: beam 4, execution-guided, the row's grounders as NeuralBackend). REF is
   Table 2's REF column (ref + grasp questions), VQA the accuracy over every other question (the paper evaluates "REF
   and VQA tasks separately"). The questions are parsed once; only the backend differs between rows. GT: the same
   parsed programs on the ground-truth scene graphs (SymbolicBackend), Cat / Col / Mat 100 by construction.

   A dataset without questions (``data/hots``, real HOTS imported by :mod:`nsman.data.hots_import`: HOTS publishes
   none) gets Cat / Col / Mat only; REF / VQA are None and no tagger / parser is read.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch

from nsman.pipelines.figure5 import run_key

ARCH = ("text_model", "text_mode", "joint_dim", "spatial_dim", "gamma", "hyper_input", "hyper_hidden", "relation_hidden")
SHOTS = ("0", "1", "5", "20", "full")  # examples per object instance, as the paper's #Data column
ROW_NAMES = ["GT", "VG-no-pretrain", *(f"VG-pretrain ({k})" for k in SHOTS)]


def row_overrides(data: str, shots: str, pretrain: str | None, epochs: int, seed: int, encoder: str,
                  segmentation: str, arch: dict) -> list[str]:
    """The ``train.py stage=grounders`` overrides of one row (paths aside)."""
    out = [f"data={data}", f"seed={seed}", f"trainer.max_epochs={epochs}", "+trainer.limit_val_batches=0",
           f"datamodule.encoder={encoder}", f"datamodule.segmentation={segmentation}", "datamodule.positives=labels",
           f"datamodule.per_instance={'null' if shots == 'full' else int(shots)}",
           *(f"model.{k}={v}" for k, v in sorted(arch.items()))]
    if pretrain:
        out += [f"init_from={pretrain}", "model.spatial_weight=0"]
    return out


def _pct(correct: list[bool]) -> float | None:
    return 100.0 * sum(map(bool, correct)) / len(correct) if correct else None


def reasoning(records: list[dict], correct: list[bool]) -> dict[str, float | None]:
    from nsman.eval.question_types import column_of

    ref = [c for r, c in zip(records, correct) if column_of(r["task"]) == "REF"]
    vqa = [c for r, c in zip(records, correct) if column_of(r["task"]) != "REF"]
    return {"REF": _pct(ref), "VQA": _pct(vqa), "Overall": _pct(correct)}


def _shots(name: str) -> str:
    """A row's #Data cell: the k of ``VG-pretrain (k)``, ``full`` for VG-no-pretrain."""
    return name[name.index("(") + 1:-1] if "(" in name else "full"


def run(root: Path, data: str, ckpt_dir: Path, out_dir: Path, run_logged: Callable[[list[str], Path], float],
        epochs: int = 30, seed: int = 0, encoder: str = "efficientnet_lite0", segmentation: str = "gt",
        n_questions: int | None = None, retrain: bool = False, log=print) -> dict[str, Any]:
    from nsman.checkpoint import CONFIG_KEY, load_module, read_checkpoint, require_file
    from nsman.data.features import feature_cache_path, load_feature_cache
    from nsman.data.grounding import build_split
    from nsman.dsl.backends.symbolic import SymbolicBackend
    from nsman.eval.grounders import perception_metrics
    from nsman.eval.parser import run_parsed
    from nsman.eval.question_types import column_of
    from nsman.models.lit_grounders import LitGrounders
    from nsman.models.neural_backend import NeuralBackend
    from nsman.models.nsman import NSMAN
    from nsman.models.parser import Parser
    from nsman.scene.dataset import load_questions, load_scenes, questions_path

    dataset = root / "data" / data
    questions = questions_path(dataset, "val").is_file()  # real HOTS has none: Cat / Col / Mat only
    pre = {s: ckpt_dir / f"{s}.ckpt" for s in ("grounders", "tagger", "reinforce")[: 3 if questions else 1]}
    for s, p in pre.items():
        require_file(p, f"ckpt_dir ({s})", "the SynHOTS checkpoints: python scripts/demo.py data=mini, or "
                     "ckpt_dir=<a folder with grounders.ckpt, tagger.ckpt and reinforce.ckpt>")
    for split in ("train", "val"):
        require_file(feature_cache_path(dataset, encoder, segmentation, split), None,
                     f"extract it first: python scripts/extract_features.py data={data} splits=[train,val] "
                     f"encoder={encoder} segmentation={segmentation}")
    arch = {k: v for k, v in (read_checkpoint(pre["grounders"]).get(CONFIG_KEY) or {}).get("module", {}).items() if k in ARCH}

    # ---- 1. training
    ckpts: dict[str, dict] = {"VG-pretrain (0)": {"checkpoint": pre["grounders"], "train_seconds": 0.0, "trained": False}}
    plan = [("VG-no-pretrain", "full", None)] + [(f"VG-pretrain ({k})", k, str(pre["grounders"])) for k in SHOTS[1:]]
    for name, shots, init in plan:
        ov = row_overrides(data, shots, init, epochs, seed, encoder, segmentation, arch)
        key = run_key("grounders", ov)
        rdir = root / "checkpoints" / data / "table3" / key
        ck = rdir / "grounders.ckpt"
        info = rdir / "run.json"
        if ck.is_file() and info.is_file() and not retrain:
            log(f"{name}: reusing {ck}")
            ckpts[name] = {"checkpoint": ck, "train_seconds": json.loads(info.read_text()).get("wall_seconds"),
                           "trained": False, "key": key}
            continue
        cmd = ["train.py", "stage=grounders", *ov, f"paths.ckpt_dir={rdir}", f"paths.output_dir={rdir}/run",
               "logger=none", "callbacks.model_checkpoint=null", "callbacks.progress=null"]
        wall = run_logged(cmd, out_dir / "logs" / f"table3_{data}_{key}.log")
        rdir.mkdir(parents=True, exist_ok=True)
        info.write_text(json.dumps({"row": name, "overrides": ov, "wall_seconds": round(wall, 1)}, indent=2) + "\n")
        ckpts[name] = {"checkpoint": ck, "train_seconds": round(wall, 1), "trained": True, "key": key}

    # ---- 2. evaluation on the test split
    torch.set_num_threads(1)
    cache = load_feature_cache(feature_cache_path(dataset, encoder, segmentation, "val"))
    split = build_split(dataset, "val", cache, with_positives=False)
    records = load_questions(dataset, "val")[: n_questions or None] if questions else []
    no_reasoning = {"REF": None, "VQA": None, "Overall": None}
    rows: list[dict] = []
    if records:
        gt_scenes = load_scenes(dataset, "val", {r["scene_id"] for r in records})
        parser = Parser.from_checkpoints(str(pre["tagger"]), str(pre["reinforce"]))
        t0 = time.perf_counter()
        base = NSMAN(parser, SymbolicBackend.default(), n_best=4)
        parsed = base.parse_batch([r["words"] for r in records])
        log(f"parsed {len(records)} test questions in {time.perf_counter() - t0:.0f} s")
        t0 = time.perf_counter()
        correct, _ = run_parsed(base, records, parsed, gt_scenes)
        gt = {**reasoning(records, correct), "checkpoint": "- (ground-truth scene graphs, SymbolicBackend)"}
    else:
        log(f"no questions in {dataset}/questions/val.jsonl: Cat / Col / Mat only, REF / VQA not computed")
        t0, gt = time.perf_counter(), {**no_reasoning, "checkpoint": "- (ground-truth labels)"}
    rows.append({"name": "GT", "data": "-", "Cat": 100.0, "Col": 100.0, "Mat": 100.0, **gt, "train_seconds": None,
                 "eval_seconds": round(time.perf_counter() - t0, 1)})
    for name in ROW_NAMES[1:]:
        c = ckpts[name]
        t0 = time.perf_counter()
        module = load_module(c["checkpoint"], expect=LitGrounders)
        perc = perception_metrics(module, split)
        row = {"name": name, "data": _shots(name), "Cat": 100 * perc["acc_category"], "Col": 100 * perc["acc_color"],
               "Mat": 100 * perc["acc_material"], **no_reasoning}
        if records:
            model = NSMAN(parser, NeuralBackend(module.model, cache.scenes, use_floor=True, relax_unique=True),
                          cache.scenes, n_best=4)
            correct, row["failed"] = run_parsed(model, records, parsed)
            row.update(reasoning(records, correct))
        rows.append({**row, "checkpoint": str(c["checkpoint"]), "train_seconds": c["train_seconds"],
                     "eval_seconds": round(time.perf_counter() - t0, 1)})
        log(f"{name}: Cat {row['Cat']:.1f} Col {row['Col']:.1f} Mat {row['Mat']:.1f} "
            + (f"REF {row['REF'] or 0:.1f} VQA {row['VQA'] or 0:.1f} " if records else "")
            + f"({rows[-1]['eval_seconds']:.0f} s)")
    n_ref = sum(1 for r in records if column_of(r["task"]) == "REF")
    return {"rows": rows, "n_questions": len(records), "n_ref": n_ref, "n_objects": int(split.matched.sum()),
            "n_scenes": len(cache), "settings": {"epochs": epochs, "seed": seed, "encoder": encoder,
                                                  "segmentation": segmentation, "pretrained": str(ckpt_dir)}}


COLUMNS = ("Cat", "Col", "Mat", "REF", "VQA", "Overall")


def over_seeds(results: list[dict[str, Any]]) -> dict[str, Any]:
    """:func:`run`'s results for several seeds as one: each row's cells the mean over the seeds, ``<col>_std`` the
    sample standard deviation (None for one seed or a column a seed lacks), ``per_seed`` every seed's value, the
    fine-tune time the sum; ``settings.seed`` the list of seeds."""
    import statistics

    first = results[0]
    rows = []
    for i, row in enumerate(first["rows"]):
        runs = [r["rows"][i] for r in results]
        assert all(x["name"] == row["name"] for x in runs), "rows differ between seeds"
        out = {"name": row["name"], "data": row["data"], "per_seed": {}}
        for c in COLUMNS:
            vals = [x.get(c) for x in runs]
            ok = all(v is not None for v in vals)
            out[c] = statistics.fmean(vals) if ok else None
            out[f"{c}_std"] = statistics.stdev(vals) if ok and len(vals) > 1 else None
            out["per_seed"][c] = vals
        times = [x["train_seconds"] for x in runs]
        out["train_seconds"] = sum(times) if all(t is not None for t in times) else None
        checkpoints = list(dict.fromkeys(x["checkpoint"] for x in runs))
        out["checkpoint"] = checkpoints[0] if len(checkpoints) == 1 else f"{len(checkpoints)} runs ({checkpoints[0]}, ...)"
        out["checkpoints"] = [x["checkpoint"] for x in runs]
        rows.append(out)
    seeds = [r["settings"]["seed"] for r in results]
    return {**{k: v for k, v in first.items() if k not in ("rows", "settings")}, "rows": rows,
            "settings": {**first["settings"], "seed": seeds}}

