"""Reproduce Table 2 or Table 4 with every baseline: ``python scripts/reproduce.py table=2|4 data=mini``.

1. Trains every checkpoint the table needs that is missing from ``checkpoints/<data>/`` (or all of them
   with ``retrain=true``), one stage after another, each with ``python train.py stage=<name> data=<data>``:
   ``san``, ``rn``, ``film`` (Table 2), ``nsvqa_scene``, ``nsvqa_parser``, ``nsvqa_reinforce``; NS-MAN's
   ``grounders`` / ``tagger`` / ``parser`` / ``reinforce`` through ``python train.py experiment=table2_nsman``
   when one of its checkpoints is missing (the demo's checkpoints are used as they are otherwise).
   The logs go to ``outputs/tables/logs/``, the wall time of each run to
   ``outputs/tables/train_seconds_<data>.json``.
2. Scores each model on the split (Table 2: ``val``; Table 4: ``gen_test``) with the evaluation code
   of ``python eval.py task=vqa [model=<name>]`` / ``task=majority`` and prints the table, each row
   naming its checkpoint and training time, above the paper's numbers (a reference block, not ours).
3. Writes ``outputs/tables/table<N>_<data>.md`` and ``.json``.

Options (``key=value``): ``table`` (2 or 4), ``data`` (mini), ``retrain`` (false; true: every stage; or a comma
list of stages, e.g. ``retrain=nsvqa_reinforce``, ``nsman`` for NS-MAN's curriculum), ``n_questions``
(evaluate the first N questions only), ``models`` (comma list to restrict the rows, e.g. ``san,rn``).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from nsman.checkpoint import ConfigError, MissingInput, exit_on_input_error  # noqa: E402
from nsman.eval.question_types import TABLE2_COLUMNS, TABLE4_COLUMNS  # noqa: E402

CLOSED = ("Count", "Exist", "Compare Number", "Compare Attribute", "Query")
PAPER_TABLE2 = {  # paper.tex, Table 2 (SynHOTS-VQA val): the reference block, not measured here
    "CNN-LSTM-SAN": [58.9, 77.1, 73.9, 70.2, 79.8, None, 72.0],
    "CNN-LSTM-RN": [86.3, 93.7, 87.05, 91.6, 92.8, None, 90.3],
    "CNN-GRU-FiLM": [88.3, 93.4, 89.35, 92.9, 93.2, None, 91.4],
    "NS-VQA": [98.6, 99.4, 98.1, 99.6, 95.6, 99.0, 98.2],
    "NS-MAN (ours)": [95.5, 97.9, 97.0, 99.7, 94.0, 99.6, 96.9],
}
PAPER_TABLE4 = {  # paper.tex, Table 4 (gen-test: unseen category / colour / material / open, overall)
    "NS-VQA": [30.4, 13.1, 22.7, 29.9, 28.8],
    "NS-VQA w/ GT perception": [38.6, 19.0, 29.6, 36.3, 35.2],
    "NS-MAN": [68.4, 58.2, 78.4, 86.6, 77.1],
    "NS-MAN w/ GT perception": [73.2, 64.0, 83.0, 93.0, 87.6],
    "NS-MAN w/ GT perception + GT tags": [94.1, 82.9, 95.1, 95.1, 94.8],
}
HOLISTIC = ("san", "rn", "film")
NSVQA = ("nsvqa_scene", "nsvqa_parser", "nsvqa_reinforce")
NSMAN = ("grounders", "tagger", "reinforce")  # what eval task=vqa reads (parser: reinforce's init)
MODELS = ("majority", *HOLISTIC, "nsvqa", "nsman")  # the rows models= may name


def parse_args(argv: list[str]) -> dict[str, str]:
    out = {"table": "2", "data": "mini", "retrain": "false", "n_questions": "", "models": ""}
    for a in argv:
        k, sep, v = a.partition("=")
        if not sep or k not in out:
            raise ConfigError(f"usage: python scripts/reproduce.py table=2|4 data=mini [retrain=false] [n_questions=N] "
                              f"[models=san,rn,...]; got {a!r}")
        out[k] = v
    if out["table"] not in ("2", "4"):
        raise ConfigError(f"table={out['table']!r}: expected 2 or 4")
    if out["n_questions"] and (not out["n_questions"].isdigit() or int(out["n_questions"]) < 1):
        raise ConfigError(f"n_questions={out['n_questions']!r}: expected a positive integer")
    bad = sorted({m for m in out["models"].split(",") if m} - set(MODELS))
    if bad:
        raise ConfigError(f"models: unknown {', '.join(bad)} (known: {', '.join(MODELS)})")
    return out


# ---------------------------------------------------------------------------------- training
def run_logged(cmd: list[str], log: Path) -> float:
    log.parent.mkdir(parents=True, exist_ok=True)
    print(f"$ {' '.join(cmd)}   (log: {log.relative_to(ROOT)})", flush=True)
    t0 = time.perf_counter()
    with open(log, "w") as f:
        rc = subprocess.call(["nice", "-n", "10", sys.executable, *cmd], cwd=ROOT, stdout=f, stderr=subprocess.STDOUT,
                             env={**os.environ, "PYTHONHASHSEED": "0"})
    seconds = time.perf_counter() - t0
    if rc != 0:
        tail = "".join(open(log).readlines()[-15:])
        raise SystemExit(f"{' '.join(cmd)} failed (exit {rc}) after {seconds:.0f} s; the log ends:\n{tail}")
    print(f"  done in {seconds:.0f} s", flush=True)
    return seconds


def ensure_checkpoints(stages: list[str], data: str, retrain: bool | set[str], times: dict) -> None:
    """Train the missing checkpoints of ``stages`` (``retrain``: True for all, or a set of stage names)."""
    ckpt_dir = ROOT / "checkpoints" / data
    logs = ROOT / "outputs" / "tables" / "logs"
    for stage in [s for s in stages if s not in NSMAN]:
        ckpt = ckpt_dir / f"{stage}.ckpt"
        if ckpt.is_file() and not (retrain is True or stage in retrain):
            continue
        wall = run_logged(["train.py", f"stage={stage}", f"data={data}", "callbacks.progress=null"],
                          logs / f"{stage}_{data}.log")
        times[stage] = {"wall_seconds": round(wall, 1), "checkpoint": str(ckpt.relative_to(ROOT)),
                        "mtime": ckpt.stat().st_mtime, "command": f"python train.py stage={stage} data={data}"}
    if any(s in NSMAN for s in stages):
        missing = [s for s in NSMAN if not (ckpt_dir / f"{s}.ckpt").is_file()]
        if missing or retrain is True or "nsman" in retrain:
            wall = run_logged(["train.py", "experiment=table2_nsman", f"data={data}", "callbacks.progress=null",
                               *(["rerun=true"] if retrain is True or "nsman" in retrain else [])],
                              logs / f"nsman_{data}.log")
            times["nsman"] = {"wall_seconds": round(wall, 1), "checkpoint": str(ckpt_dir.relative_to(ROOT)),
                              "command": f"python train.py experiment=table2_nsman data={data}"}


# ---------------------------------------------------------------------------------- evaluation
def eval_config(data: str, split: str, *overrides: str):
    from hydra import compose, initialize_config_dir
    from hydra.core.hydra_config import HydraConfig
    from omegaconf import open_dict

    with initialize_config_dir(str(ROOT / "configs"), version_base="1.3"):
        cfg = compose("eval", overrides=[f"data={data}", f"split={split}", *overrides], return_hydra_config=True)
    HydraConfig.instance().set_config(cfg)
    with open_dict(cfg):
        cfg.paths.root_dir = str(ROOT)
        cfg.paths.output_dir = str(ROOT / "outputs" / "tables")
        del cfg["hydra"]
    return cfg


def closed_overall(table2: dict, counts: dict[str, int]) -> float | None:
    n = sum(counts.get(c, 0) for c in CLOSED)
    vals = [(table2.get(c), counts.get(c, 0)) for c in CLOSED]
    if not n or any(v is None or (isinstance(v, float) and math.isnan(v)) for v, k in vals if k):
        return None
    return sum(v * k for v, k in vals if k) / n


def column_counts(records: list[dict]) -> dict[str, int]:
    from nsman.eval.question_types import column_of

    out: dict[str, int] = {}
    for r in records:
        out[column_of(r["task"])] = out.get(column_of(r["task"]), 0) + 1
    return out


def fit_time(stage_ckpts: list[Path], times: dict, stages: list[str]) -> float | None:
    """Training seconds of a model: the wall time of this script's runs, else what its checkpoints recorded."""
    from nsman.models.fit_timer import fit_seconds

    total = 0.0
    for stage, ckpt in zip(stages, stage_ckpts):
        if stage in times and ckpt.is_file() and times[stage].get("mtime") == ckpt.stat().st_mtime:
            total += times[stage]["wall_seconds"]  # this script trained this very checkpoint
            continue
        s = fit_seconds(ckpt) if ckpt.is_file() else None
        if s is None:
            return None
        total += s
    return total


def collect_rows(table: int, data: str, n_questions: str, models: set[str], times: dict) -> list[dict]:
    from nsman.eval.baselines import run_majority, run_model
    from nsman.eval.vqa import run as run_nsman
    from nsman.scene.dataset import load_questions

    split = "val" if table == 2 else "gen_test"
    extra = [f"task.n_questions={n_questions}"] if n_questions else []
    ckpt_dir = ROOT / "checkpoints" / data
    records = load_questions(ROOT / "data" / data, split)[: int(n_questions) if n_questions else None]
    counts = column_counts(records)
    rows: list[dict] = []

    def add(r: dict, train_s: float | None, time_note: str = ""):
        r = dict(r)
        r["overall_closed"] = closed_overall(r["table2"], counts)
        r["train_seconds"] = None if train_s is None else round(train_s, 1)
        r["train_note"] = time_note
        rows.append(r)

    def want(name):
        return not models or name in models

    if want("majority"):
        for r in run_majority(eval_config(data, split, "task=majority", *extra))["rows"]:
            add(r, 0.0, "counted from the training answers")
    if table == 2:
        for m in HOLISTIC:
            if want(m):
                for r in run_model(eval_config(data, split, "task=vqa", f"model={m}", *extra))["rows"]:
                    add(r, fit_time([ckpt_dir / f"{m}.ckpt"], times, [m]))
    if want("nsvqa"):
        t = fit_time([ckpt_dir / f"{s}.ckpt" for s in NSVQA], times, list(NSVQA))
        out = run_model(eval_config(data, split, "task=vqa", "model=nsvqa_reinforce", *extra))["rows"]
        for r in out if table == 4 else out[:1]:
            add(r, t, "nsvqa_scene + nsvqa_parser + nsvqa_reinforce")
    if want("nsman"):
        cfg = eval_config(data, split, "task=vqa", *extra)
        out = run_nsman(cfg)
        ck = f"{cfg.task.tagger_ckpt} + {cfg.task.parser_ckpt} + {cfg.task.grounders_ckpt}"
        t = times.get("nsman", {}).get("wall_seconds")
        note = "" if t is not None else "trained by make demo (docs/RESULTS.md gives its time)"
        nm = {"name": "NS-MAN", "checkpoint": ck, "table2": out["table2"], "table4": out.get("table4", {}), "n": out["n"]}
        add(nm, t, note)
        if table == 4:
            gt = out["gt_perception"]
            add({"name": "NS-MAN w/ GT perception", "checkpoint": ck, "table2": gt["table2"], "table4": gt["table4"],
                 "n": out["n"]}, t, note)
            gtt = out["gt_perception_gt_tags"]
            add({"name": "NS-MAN w/ GT perception + GT tags", "checkpoint": ck, "table2": gtt["table2"],
                 "table4": gtt["table4"], "n": out["n"]}, t, note)
    return rows


# ---------------------------------------------------------------------------------- output
def fmt(v) -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.1f}"


def fmt_time(s) -> str:
    if s is None:
        return "-"
    return f"{s:.0f} s" if s < 120 else f"{s / 60:.1f} min"


def markdown(table: int, data: str, rows: list[dict]) -> str:
    split = "val" if table == 2 else "gen_test"
    if table == 2:
        cols, key, paper = (*TABLE2_COLUMNS, "Overall"), "table2", PAPER_TABLE2
        head_cols = [*cols, "Overall (closed)"]
    else:
        cols, key, paper = (*TABLE4_COLUMNS, "Overall"), "table4", PAPER_TABLE4
        head_cols = list(cols)
    lines = [f"## Table {table} on {data}/{split} (accuracy %)", "",
             "| Method | " + " | ".join(head_cols) + " | train time | checkpoint |",
             "|---|" + "---:|" * len(head_cols) + "---:|---|"]
    for r in rows:
        vals = [fmt(r[key].get(c)) for c in cols] + ([fmt(r.get("overall_closed"))] if table == 2 else [])
        lines.append(f"| {r['name']} | " + " | ".join(vals) + f" | {fmt_time(r['train_seconds'])} | {r['checkpoint']} |")
    lines += ["", f"Paper (SynHOTS, {'val' if table == 2 else 'gen-test'}; reference only, not measured here):", "",
              "| Method | " + " | ".join(cols) + " |", "|---|" + "---:|" * len(cols)]
    for name, vals in paper.items():
        lines.append(f"| {name} | " + " | ".join("-" if v is None else str(v) for v in vals) + " |")  # as printed
    lines += ["", "Holistic models answer closed VQA only: their REF is \"-\" and their Overall counts the closed "
              "questions; \"Overall (closed)\" is every row's accuracy on the closed questions alone."
              if table == 2 else "Table 4 columns: questions with a held-out word of that kind (a question may "
              "hold several)."]
    for r in rows:
        if r.get("train_note"):
            lines.append(f"- {r['name']}: train time {r['train_note']}")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    with exit_on_input_error():  # a bad argument, a missing dataset or feature cache: one line, exit 2
        run(sys.argv[1:] if argv is None else argv)


def run(argv: list[str]) -> None:
    import torch

    torch.set_num_threads(1)
    args = parse_args(argv)
    table, data = int(args["table"]), args["data"]
    models = {m for m in args["models"].split(",") if m}
    flag = args["retrain"].lower()
    retrain: bool | set[str] = True if flag in ("1", "true", "yes") else {s for s in flag.split(",") if s not in ("", "0", "false", "no")}
    out_dir = ROOT / "outputs" / "tables"
    out_dir.mkdir(parents=True, exist_ok=True)
    times_path = out_dir / f"train_seconds_{data}.json"
    times = json.loads(times_path.read_text()) if times_path.is_file() else {}
    stages = list(NSVQA) if not models or "nsvqa" in models else []
    stages += [s for s in (HOLISTIC if table == 2 else ()) if not models or s in models]
    if not models or "nsman" in models:
        stages += list(NSMAN)
    dataset = ROOT / "data" / data
    if not (dataset / "meta.json").is_file():
        raise MissingInput(f"no dataset {dataset}; generate it first: python scripts/generate_data.py data={data}")
    detections = dataset / "features" / "efficientnet_lite0-depth" / "train.pt"
    if not detections.is_file():
        raise MissingInput(f"no {detections} (NS-VQA's and NS-MAN's detections); extract it first: python "
                           f"scripts/extract_features.py data={data} encoder=efficientnet_lite0 segmentation=depth")
    new: dict = {}
    ensure_checkpoints(stages, data, retrain, new)
    times.update(new)
    times_path.write_text(json.dumps(times, indent=2) + "\n")
    rows = collect_rows(table, data, args["n_questions"], models, times)
    md = markdown(table, data, rows)
    print("\n" + md)
    (out_dir / f"table{table}_{data}.md").write_text(md)
    (out_dir / f"table{table}_{data}.json").write_text(json.dumps(
        {"table": table, "data": data, "split": "val" if table == 2 else "gen_test", "rows": rows,
         "paper": PAPER_TABLE2 if table == 2 else PAPER_TABLE4, "train_seconds": times}, indent=2, default=str) + "\n")
    print(f"wrote {out_dir / f'table{table}_{data}.md'} and .json")


if __name__ == "__main__":
    main()
