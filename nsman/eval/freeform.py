"""``python eval.py task=freeform data=mini [split=val]``: the hand-written free-form development set.

The set (:mod:`nsman.questions.freeform`, ``dev.jsonl``) holds instructions and questions written by
hand, outside the question engine's templates, each with a scene-independent reference program.
Scoring is by denotation: for each instruction, the first ``task.n_scenes`` scenes of the split (in
sorted scene-id order, no seed) on which the reference program executes without a Failure on the
ground-truth scene graph are its scenes, and the reference program's answer there is the gold answer.
The model (:class:`nsman.models.nsman.NSMAN`: tagger -> seq2seq -> binder, then execution) parses
each text once and is scored on every one of its scenes with the evaluations' own code
(:func:`nsman.eval.parser.run_parsed`, ``NSMAN.correct``), in two settings:

- **GT perception**: the most probable parsed program on the ground-truth scene graph through the
  SymbolicBackend (as ``eval.py task=vqa``'s "GT perception" row; ``task.gt_guided=true``: the first
  program of the beam that executes);
- **full pipeline**: the NeuralBackend over the split's cached detections, execution-guided over the
  beam (as ``task=vqa``'s main row); an object answer is the ground-truth id its detection was
  matched to, and actions (grasp, pick_and_place, sort) compare as (action, targets, relation)
  with a sort's targets as a set (:func:`nsman.dsl.answers.target_of`).

Printed (Markdown): per task the number of instructions scored and both accuracies (the mean over
instructions of their per-scene accuracy), Overall (that mean, and the accuracy over all
instruction x scene items), the typo'd instructions' row, a warning listing the instructions whose
reference program executes on no scene of the split (counted, not scored), and the 15 worst
phrasings (lowest GT-perception accuracy) with the program the model produced beside the reference.
Per-instruction results go to ``task.out_json`` (default ``outputs/freeform/<data>_<split>.json``).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from omegaconf import DictConfig

from nsman.dsl.backends.symbolic import SymbolicBackend
from nsman.dsl.executor import execute
from nsman.eval.parser import make_parser, parser_name, run_parsed
from nsman.questions.freeform import DEV_SET, TASKS, FreeformItem, load_dev_set
from nsman.scene.graph import SceneGraph

N_WORST = 15


def _pct(values: list[float]) -> float:
    return 100.0 * sum(values) / len(values) if values else float("nan")


def gold_scenes(items: list[FreeformItem], scenes: dict[str, SceneGraph], n_scenes: int) -> list[list[tuple[str, Any]]]:
    """Per item: up to ``n_scenes`` (scene id, gold answer) pairs, the first scenes in sorted id order on
    which its reference program executes without a Failure on the ground-truth scene graph."""
    backend = SymbolicBackend.default()
    order = sorted(scenes)
    out = []
    for it in items:
        got: list[tuple[str, Any]] = []
        for sid in order:
            r = execute(it.program, scenes[sid], backend, trace=False)
            if r.ok:
                got.append((sid, r.answer_json()))
                if len(got) >= n_scenes:
                    break
        out.append(got)
    return out


def score_items(items: list[FreeformItem], gold: list[list[tuple[str, Any]]], scenes: dict[str, SceneGraph],
                gt_model, full_model=None, gt_guided: bool = False) -> list[dict[str, Any]]:
    """Per-instruction results: each text parsed once by ``gt_model`` (an NSMAN over a symbolic backend),
    scored on its gold scenes with GT perception (the most probable program, as task=vqa's GT row; with
    ``gt_guided`` the first of the beam that executes) and, given ``full_model`` (the same parser over the
    NeuralBackend and the split's features), with the full pipeline (execution-guided, as task=vqa)."""
    parsed = gt_model.parse_batch([it.text for it in items])
    records, beams, owner = [], [], []
    for k, (it, g) in enumerate(zip(items, gold)):
        for sid, answer in g:
            records.append({"scene_id": sid, "answer": answer, "task": it.task})
            beams.append(parsed[k])
            owner.append(k)
    gt_ok, _ = run_parsed(gt_model, records, beams, scenes, guided=gt_guided) if records else ([], 0)
    full_ok = run_parsed(full_model, records, beams, None, guided=True)[0] if full_model is not None and records else None
    rows = []
    for k, (it, g, p) in enumerate(zip(items, gold, parsed)):
        mine = [j for j, o in enumerate(owner) if o == k]
        gt = [bool(gt_ok[j]) for j in mine]
        full = None if full_ok is None else [bool(full_ok[j]) for j in mine]
        rows.append({
            "id": it.id, "text": it.text, "task": it.task, "typo": it.typo, "reference": it.program,
            "predicted": str(p.program) if p.program is not None else None,
            "parse_error": p.error, "scenes": [sid for sid, _ in g], "gold": [a for _, a in g],
            "gt_correct": gt, "full_correct": full,
            "gt_accuracy": _pct(gt) if g else None,
            "full_accuracy": (_pct(full) if g else None) if full is not None else None,
        })
    return rows


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Per task and Overall: n (instructions scored), GT-perception and full-pipeline accuracy (%), the mean
    over instructions; Overall also over instruction x scene items; the typo'd instructions' row."""
    scored = [r for r in rows if r["scenes"]]
    has_full = any(r["full_correct"] is not None for r in scored)

    def row(sel: list[dict]) -> dict[str, Any]:
        out = {"n": len(sel), "items": sum(len(r["scenes"]) for r in sel),
               "gt_perception": _pct([r["gt_accuracy"] / 100.0 for r in sel])}
        out["full_pipeline"] = _pct([r["full_accuracy"] / 100.0 for r in sel]) if has_full else float("nan")
        return out

    table = {t: row([r for r in scored if r["task"] == t]) for t in TASKS}
    overall = row(scored)
    overall["gt_perception_items"] = _pct([float(c) for r in scored for c in r["gt_correct"]])
    overall["full_pipeline_items"] = (_pct([float(c) for r in scored for c in r["full_correct"]]) if has_full
                                      else float("nan"))
    return {"tasks": table, "overall": overall, "typo": row([r for r in scored if r["typo"]]),
            "no_scene": [r["id"] for r in rows if not r["scenes"]]}


def _f(v: float) -> str:
    return "–" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.1f}"


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def format_report(rows: list[dict[str, Any]], summary: dict[str, Any], title: str) -> str:
    lines = [title, "", "| task | n | GT perception % | full pipeline % |", "|---|---:|---:|---:|"]
    for t in TASKS:
        r = summary["tasks"][t]
        lines.append(f"| {t} | {r['n']} | {_f(r['gt_perception'])} | {_f(r['full_pipeline'])} |")
    o = summary["overall"]
    lines.append(f"| **Overall** (mean over instructions) | {o['n']} | {_f(o['gt_perception'])} | {_f(o['full_pipeline'])} |")
    lines.append(f"| Overall (instruction x scene items) | {o['items']} | {_f(o['gt_perception_items'])} | "
                 f"{_f(o['full_pipeline_items'])} |")
    ty = summary["typo"]
    lines.append(f"| with a typo | {ty['n']} | {_f(ty['gt_perception'])} | {_f(ty['full_pipeline'])} |")
    missing = [r for r in rows if not r["scenes"]]
    if missing:
        lines += ["", f"WARNING: {len(missing)} instruction(s) whose reference program executes on no scene of the "
                  "split (not scored):"] + [f"- {r['id']} ({r['task']}) {r['text']!r}: `{r['reference']}`" for r in missing]
    scored = [r for r in rows if r["scenes"]]
    worst = sorted(scored, key=lambda r: (r["gt_accuracy"], r["full_accuracy"] if r["full_accuracy"] is not None else 0.0,
                                          r["id"]))[:N_WORST]
    lines += ["", f"Worst phrasings (lowest GT-perception accuracy, {len(worst)} of {len(scored)}):", "",
              "| id | task | text | GT % | model's program | reference |", "|---|---|---|---:|---|---|"]
    for r in worst:
        pred = f"`{r['predicted']}`" if r["predicted"] else f"(none: {_cell(r['parse_error'] or 'no program')})"
        lines.append(f"| {r['id']} | {r['task']} | {_cell(r['text'])} | {_f(r['gt_accuracy'])} | {pred} | `{r['reference']}` |")
    return "\n".join(lines)


def evaluate(items: list[FreeformItem], scenes: dict[str, SceneGraph], gt_model, full_model=None,
             n_scenes: int = 5, gt_guided: bool = False) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """(per-instruction rows, summary) of the dev set on ``scenes`` (the split's ground-truth scene graphs)."""
    if n_scenes < 1:
        from nsman.checkpoint import ConfigError

        raise ConfigError(f"task.n_scenes must be >= 1, got {n_scenes}")
    gold = gold_scenes(items, scenes, n_scenes)
    rows = score_items(items, gold, scenes, gt_model, full_model, gt_guided)
    return rows, summarise(rows)


def _clean(v: Any) -> Any:
    """NaN as null, for strict JSON."""
    if isinstance(v, float) and math.isnan(v):
        return None
    if isinstance(v, dict):
        return {str(k): _clean(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_clean(x) for x in v]
    return v


def run(cfg: DictConfig) -> dict[str, Any]:
    import torch
    from omegaconf import open_dict

    from nsman.checkpoint import default_parser_checkpoint
    from nsman.eval.vqa import build_model, need
    from nsman.models.nsman import NSMAN
    from nsman.models.parser import Parser
    from nsman.scene.dataset import load_scenes
    from nsman.scene.io import atomic_write_text

    torch.set_num_threads(int(cfg.task.get("num_threads", 1)))
    if not cfg.task.get("parser_ckpt"):  # null: the system's parser, the first of parser_manip / reinforce / parser
        with open_dict(cfg):
            cfg.task.parser_ckpt = str(default_parser_checkpoint(cfg.paths.ckpt_dir))
    t, split, data = cfg.task, cfg.split, cfg.data.name
    path = t.get("dev_set") or DEV_SET
    items = load_dev_set(path)  # a bad line: one message naming file, line and field
    if t.get("full_pipeline", True):
        full, feats = build_model(cfg, split)  # a missing checkpoint / feature cache: one line
        gt_model = full.with_backend(SymbolicBackend.default())
        what = f"GT perception and full pipeline ({feats} detections)"
    else:
        parser = make_parser(cfg, lambda: Parser.from_checkpoints(need(t.tagger_ckpt, "tagger_ckpt", data),
                                                                  need(t.parser_ckpt, "parser_ckpt", data)))
        full, gt_model = None, NSMAN(parser, SymbolicBackend.default(), n_best=int(t.get("n_best", 1)))
        what = "GT perception only (task.full_pipeline=false)"
    scenes = load_scenes(cfg.paths.dataset_dir, split)
    n_scenes = int(t.get("n_scenes", 5))
    gt_guided = bool(t.get("gt_guided", False))
    rows, summary = evaluate(items, scenes, gt_model, full, n_scenes, gt_guided)
    title = (f"## Free-form dev set on {data}/{split} ({len(items)} instructions, up to {n_scenes} scenes each; "
             f"{what}; GT perception {'execution-guided' if gt_guided else 'most probable program'}; "
             f"parser {parser_name(cfg)})")
    print("\n" + format_report(rows, summary, title))
    out = {"split": split, "n": len(items), "n_scored": summary["overall"]["n"], "no_scene": summary["no_scene"],
           "tasks": summary["tasks"], "overall": summary["overall"], "typo": summary["typo"]}
    if t.get("out_json"):
        target = Path(str(t.out_json))
        atomic_write_text(target, json.dumps(_clean({**out, "data": data, "dev_set": str(path), "n_scenes": n_scenes,
                                                     "instructions": rows}), indent=1) + "\n")
        print(f"\nper-instruction results: {target}")
        out["out_json"] = str(target)
    return out
