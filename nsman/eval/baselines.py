"""Table 2 / Table 4 rows of the baselines, scored by the same code and columns as NS-MAN's.

- ``python eval.py task=vqa model=san|rn|film|nsvqa data=mini split=val|gen_test``: the model's
  predictor (``<LightningModule>.vqa_predictor(cfg)``, named by ``model._target_``) answers every
  question record of the split; an answer counts when :func:`nsman.dsl.answers.answers_match` says it
  is the gold one, tallied per Table-2 column (and, on gen_test, per Table-4 held-out kind) by
  :func:`nsman.eval.question_types.tally`. A holistic model answers closed VQA only: its REF is "-" and its
  Overall (and Table-4 columns) count the closed questions only.
- ``python eval.py task=majority data=mini split=...``: the majority-answer baseline, per Table-2
  column the most frequent training answer of that column's questions (:class:`MajorityAnswer`).

Each returns ``{"rows": [{"name", "checkpoint", "table2", "table4", "n"}, ...]}`` and prints Markdown.
"""

from __future__ import annotations

import json
import math
import time
from collections import Counter
from typing import Any

from omegaconf import DictConfig

from nsman.dsl.answers import answers_match
from nsman.eval.question_types import TABLE2_COLUMNS, TABLE4_COLUMNS, column_of, tally
from nsman.scene.dataset import load_questions

CLOSED_COLUMNS = ("Count", "Exist", "Compare Number", "Compare Attribute", "Query")


def fmt(v: float | None) -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.1f}"


def table(title: str, rows: list[tuple[str, dict[str, float | None]]], cols) -> str:
    """The Markdown table of :func:`nsman.eval.parser._table`, with "-" where a row has no number."""
    head = f"| {title} | " + " | ".join(cols) + " |\n|---|" + "---:|" * len(cols)
    return head + "\n" + "\n".join(f"| {n} | " + " | ".join(fmt(v.get(c)) for c in cols) + " |" for n, v in rows)


def score_predictions(records: list[dict], predicted: list[Any], answers_ref: bool = True) -> dict[str, Any]:
    """Table-2 / Table-4 accuracy (%) of predicted answers (None: no answer, wrong). Without
    ``answers_ref`` the REF questions are left out (REF "-"; Overall over the closed questions)."""
    keep = [i for i, r in enumerate(records) if answers_ref or column_of(r["task"]) != "REF"]
    recs = [records[i] for i in keep]
    ok = [predicted[i] is not None and answers_match(predicted[i], records[i]["answer"]) for i in keep]
    t = tally(recs, ok)
    if not answers_ref:
        t["table2"]["REF"] = None
    return {**t, "n": len(recs)}


def row(name: str, checkpoint: str, scored: dict[str, Any], **extra) -> dict[str, Any]:
    return {"name": name, "checkpoint": checkpoint, "table2": scored["table2"], "table4": scored["table4"],
            "n": scored["n"], **extra}


def print_rows(title: str, rows: list[dict], split: str) -> None:
    print(f"\n## {title}\n")
    print(table("Table 2 (accuracy %)", [(r["name"], r["table2"]) for r in rows], (*TABLE2_COLUMNS, "Overall")))
    if split == "gen_test":
        print()
        print(table("Table 4 (accuracy %)", [(r["name"], r["table4"]) for r in rows], (*TABLE4_COLUMNS, "Overall")))
    for r in rows:
        print(f"- {r['name']}: {r['n']} questions, checkpoint {r['checkpoint']}")


def records_of(cfg: DictConfig) -> list[dict]:
    records = load_questions(cfg.paths.dataset_dir, cfg.split)
    if cfg.task.get("n_questions"):
        records = records[: int(cfg.task.n_questions)]
    return records


def run_model(cfg: DictConfig) -> dict[str, Any]:
    """``eval.py task=vqa model=<name>``: the rows of one baseline model (its predictor may give several,
    e.g. NS-VQA and NS-VQA w/ GT perception)."""
    import torch
    from hydra.utils import get_class

    torch.set_num_threads(int(cfg.task.get("num_threads", 1)))
    predictor = get_class(cfg.model._target_).vqa_predictor(cfg)
    records = records_of(cfg)
    t0 = time.perf_counter()
    rows = []
    for name, checkpoint, predicted, answers_ref in predictor_rows(predictor, records, cfg.split):
        rows.append(row(name, checkpoint, score_predictions(records, predicted, answers_ref)))
    seconds = time.perf_counter() - t0
    print_rows(f"{rows[0]['name']} on {cfg.data.name}/{cfg.split}", rows, cfg.split)
    print(f"predict + score: {seconds:.1f} s")
    return {"split": cfg.split, "rows": rows, "seconds": seconds}


def predictor_rows(predictor, records: list[dict], split: str):
    """(name, checkpoint, predicted answers, answers REF) per row the predictor gives."""
    if hasattr(predictor, "rows"):
        yield from predictor.rows(records, split)
    else:
        yield predictor.name, predictor.checkpoint, predictor.predict(records, split), predictor.answers_ref


class MajorityAnswer:
    """Per Table-2 column, the most frequent training answer of that column's questions."""

    name = "Majority answer (per column)"
    answers_ref = True

    def __init__(self, train_records: list[dict]):
        by_col: dict[str, Counter] = {}
        for r in train_records:
            by_col.setdefault(column_of(r["task"]), Counter())[json.dumps(r["answer"], sort_keys=True)] += 1
        self.answer = {c: json.loads(cnt.most_common(1)[0][0]) for c, cnt in by_col.items()}

    def predict(self, records: list[dict], split: str | None = None) -> list[Any]:
        return [self.answer.get(column_of(r["task"])) for r in records]


def run_majority(cfg: DictConfig) -> dict[str, Any]:
    """``eval.py task=majority``: the majority-answer row."""
    train = load_questions(cfg.paths.dataset_dir, cfg.task.get("train_split", "train"))
    model = MajorityAnswer(train)
    records = records_of(cfg)
    r = row(model.name, f"(answers of {cfg.data.name}/{cfg.task.get('train_split', 'train')})",
            score_predictions(records, model.predict(records)), answers={c: model.answer[c] for c in sorted(model.answer)})
    print_rows(f"Majority answer on {cfg.data.name}/{cfg.split}", [r], cfg.split)
    print("answers: " + ", ".join(f"{c}: {json.dumps(a)}" for c, a in sorted(model.answer.items())))
    return {"split": cfg.split, "rows": [r]}


__all__ = ["MajorityAnswer", "run_majority", "run_model", "score_predictions", "table"]
