"""Reproduce a paper table or figure: ``python scripts/reproduce.py table=<2..9> | figure=5 [data=mini] [key=value ...]``.

A table target prints the table above the paper's numbers (a reference block, never one of our rows) and
writes ``<out_dir>/table<N>_<data>.md`` and ``.json`` (``out_dir`` default ``outputs/tables``). ``data`` is a
``configs/data/`` preset (mini, small, scale2k, synhots): the dataset ``data/<data>/`` and the checkpoints
``checkpoints/<data>/``. A bad option is one line naming it, exit 2; so is a missing input when nothing of
the table can be computed (the lines above it say what is missing and which option supplies it).

``table=2`` / ``table=4`` (VQA on val / gen_test, every baseline):
  1. Trains every checkpoint the table needs that is missing from ``checkpoints/<data>/`` (or all of them
     with ``retrain=true``), one stage after another, each with ``python train.py stage=<name> data=<data>``:
     ``san``, ``rn``, ``film`` (Table 2), ``nsvqa_scene``, ``nsvqa_parser``, ``nsvqa_reinforce``; NS-MAN's
     ``grounders`` / ``tagger`` / ``parser`` / ``reinforce`` through ``python train.py experiment=table2_nsman``
     when one of its checkpoints is missing (the demo's checkpoints are used as they are otherwise).
     The logs go to ``<out_dir>/logs/``, the wall time of each run to ``<out_dir>/train_seconds_<data>.json``.
  2. Scores each model on the split (Table 2: ``val``; Table 4: ``gen_test``) with the evaluation code
     of ``python eval.py task=vqa [model=<name>]`` / ``task=majority``, each row naming its checkpoint and
     training time.
  Options: ``retrain`` (false; true: every stage; or a comma list of stages, e.g. ``retrain=nsvqa_reinforce``,
  ``nsman`` for NS-MAN's curriculum), ``n_questions`` (the first N questions only), ``models`` (comma list
  to restrict the rows: majority, san, rn, film, nsvqa, nsman).

``table=5`` (grasp) / ``table=6`` (pick_and_place and sort): the simulated robot trials of
  ``scripts/robot_trials.py`` (:func:`nsman.robot.trials.run_trials`) with the models of
  ``checkpoints/<data>/`` (tagger, grounders, the first of parser_manip / reinforce / parser; they are
  not trained here: ``make demo`` / ``python scripts/demo.py`` writes them). ``trials=N`` per task (default
  20, split evenly over {simple, complex} x {scattered, crowded}; the paper ran 200 / 100 per task).
  Resumable: the per-trial records live in ``<out_dir>/robot_<data>/`` and a rerun runs only the trials
  missing (a larger ``trials`` adds trials; other settings than the recorded ones are refused unless
  ``rerun=true``, which starts over). Options: ``trials``, ``seed`` (0), ``oracle`` (none | parse |
  grounding: the gold program / the gold action, no model), ``grasp`` (clearance | single), ``rerun``.
  The real-robot rows of Table 5 are not reproduced (no real robot here).

``table=7`` (parsing accuracy with GT perception) / ``table=8`` (grounding accuracy, final mask IoU > 0.5):
  the paper's SynHOTS-REF columns on ``data/<data>`` (``val`` and ``gen_test``, the REF column of Table 2:
  ref + grasp questions). Table 7: NS-VQA's and NS-MAN's parsed programs executed on the ground-truth scene
  graphs, correct when the answer is the gold object; Table 8: NS-MAN's full pipeline on the cached
  detections, correct when it names the detection matched to the gold object (Hungarian mask IoU >= 0.5,
  the feature cache's match). Missing checkpoints are trained as for Tables 2 / 4. Not computable here,
  and said so in the output: the OCID-VLG columns (``ocid_vlg_root=<OCID_VLG/OCID_Grasp>``; no OCID-VLG
  model trained on it in nsman yet), gpt-4o, CLIP + SAM and SoM-GPT + SAM (external models).
  Options: ``retrain``, ``n_questions``, ``models`` (Table 7: nsvqa, nsman), ``ocid_vlg_root``; Table 8 also
  ``clip_weights=<local open_clip weights>`` [``clip_model=ViT-B-32``, ``clip_config=<model JSON>``]: the rows
  "- / CLIP" (parser-free, :mod:`nsman.eval.parser_free`) and "NS-MAN / CLIP" (``eval.py task=parser
  grounder=clip``) on the ground-truth instance masks in place of SAM's; with ``ocid_vlg_root`` too, the
  "- / CLIP" row's OCID-VLG val / test cells (``ocid_version``, default novel-classes: every expression over its
  image's instance masks, :func:`nsman.eval.parser_free.ocid_accuracy`): the one OCID-VLG row that needs no
  model trained on OCID-VLG.

``table=3 data=hots_sim`` (few-shot transfer of the visual grounders, on the HOTS-like stand-in domain of
  ``python scripts/generate_data.py data=hots_sim``): :mod:`nsman.pipelines.table3` fine-tunes the SynHOTS
  grounders of ``ckpt_dir`` (default ``checkpoints/mini``) on the 22 fine-tune scenes with 0 / 1 / 5 / 20 / all
  labelled examples per instance, trains them from scratch on all of them, and scores every row and the GT row
  on the 86 test scenes (Cat / Col / Mat top-1, REF and VQA execution with the SynHOTS tagger + parser);
  runs keyed by their settings under ``checkpoints/hots_sim/table3/``. Options: ``ckpt_dir``, ``epochs`` (30),
  ``seed`` (0; a comma list, e.g. ``seed=0,1,2``: every seed's runs, the cells mean ± sample std), ``encoder``, ``segmentation`` (gt), ``n_questions``, ``retrain``. From a fresh clone it makes what
  is missing first: data/hots_sim and its features, and (``ckpt_dir=checkpoints/<preset>``) the SynHOTS
  grounders / tagger / reinforce as Table 2 trains them.

``table=3 hots_root=<HOTS_v1>`` (real HOTS, or ``data/hots_sim/HOTS_v1``, hots_sim's export in the released
  layout): :mod:`nsman.data.hots_import` reads the root with :mod:`nsman.data.hots` (every file validated first)
  into ``data/hots`` (the 22 / 86 split of ``nsman.data.hots.hots_splits``, the features of each instance mask),
  then the same fine-tune runs and rows; Cat / Col / Mat only (HOTS publishes no questions: REF / VQA read "-").

``table=9`` (J@1 of the referred object's top-1 grasp): :mod:`nsman.eval.grasp_j1` on ``data/<data>``'s REF
  questions of ``val`` and ``gen_test`` (the question set of Tables 7 / 8). Rows: NS-MAN (the full pipeline of
  Table 8), NS-VQA (its predictor on the same detections) and "GT object" (the detection matched to the gold
  object, whatever the model says: perception's grasp alone). The grasp is the feature cache's top-1 grasp of the
  named detection (the SceneEncoder's analytic grasps at extraction); it counts when the model named the gold
  object and the grasp matches the gold object's scene.json annotation (angle within 30 degrees mod 180, IoU > 0.25
  of the table-plane rectangles, jaw ``nsman.eval.grasp_j1.JAW_M``). Questions whose gold object has no feasible
  annotation are counted apart, not scored. Options: ``retrain`` (as Tables 7 / 8: only what is missing),
  ``n_questions``, ``models`` (nsman, nsvqa; the GT object row always). The OCID-VLG columns, CROG and OWG are
  n/c; with ``ocid_vlg_root=...`` nothing is computed: the output lists what the OCID-VLG run lacks, exit 2.

``table=9 ocid_vlg_root=...`` (J@1 on OCID-VLG) and ``table=3`` on a dataset that is not HOTS-like: nothing can be
  computed; the output lists what is missing (``ocid_vlg_root=...`` / ``hots_root=<HOTS_v1>``, their on-disk
  layout, and the pieces nsman lacks) and the run exits 2.

``figure=5``: ``nsman.pipelines.figure5.run(options)`` with every other ``key=value`` as ``options``
  (e.g. ``figure=5 data=mini budget=quick``; that module documents its own options).
"""

from __future__ import annotations

import importlib
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]  # the code: train.py, configs/
ROOT = REPO  # data/, checkpoints/, outputs/ (tests point it at a tmp tree)
CONFIGS = REPO / "configs"
sys.path.insert(0, str(REPO))
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_VERBOSITY", "error")  # no weight-loading reports between the tables, as in demo.py
os.environ.setdefault("HF_HUB_DISABLE_PROGRESS_BARS", "1")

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
PAPER_TABLE3 = {  # paper.tex, Table 3 (HOTS): #Data, HOTS-Perc. Cat / Col / Mat, HOTS-Reas. REF / VQA
    "GT": ["-", 100.0, 100.0, 100.0, 96.8, 96.1],
    "VG-no-pretrain": ["full", 92.9, 92.1, 90.4, 90.1, 88.2],
    "VG-pretrain (0)": ["0", 34.7, 40.4, 13.9, 26.6, 29.1],
    "VG-pretrain (1)": ["1", 43.2, 44.4, 60.8, 45.4, 47.7],
    "VG-pretrain (5)": ["5", 62.5, 67.6, 73.1, 66.1, 61.9],
    "VG-pretrain (20)": ["20", 90.5, 89.9, 94.4, 89.8, 86.6],
    "VG-pretrain (full)": ["full", 93.4, 91.8, 95.7, 90.9, 88.1],
}
PAPER_TABLE5 = {  # paper.tex, Table 5: (env, query, scene): #Trials, #Fail., #Perc., #Reas., #Gr. (as printed)
    ("Sim", "simple", "scattered"): [50, 4, 2, 0, 1], ("Sim", "simple", "crowded"): [50, 8, 4, 0, 4],
    ("Sim", "complex", "scattered"): [50, 8, 4, 2, 2], ("Sim", "complex", "crowded"): [50, 19, 10, 3, 6],
    ("Sim", "total", ""): [200, 39, 20, 5, 13],
    ("Real", "simple", "scattered"): [3, 0, 0, 0, 0], ("Real", "simple", "crowded"): [3, 1, 1, 0, 0],
    ("Real", "complex", "scattered"): [3, 0, 0, 0, 0], ("Real", "complex", "crowded"): [3, 2, 1, 1, 0],
    ("Real", "total", ""): [12, 3, 2, 1, 0],
}
PAPER_TABLE6 = {  # paper.tex, Table 6: #Trials, pick and place Pars.Acc / Succ.Rate, sort Pars.Acc / Succ.Rate
    ("simple", "scattered"): [25, 100.0, 92.0, 100.0, 96.0], ("simple", "crowded"): [25, 100.0, 80.0, 100.0, 76.0],
    ("complex", "scattered"): [25, 96.0, 88.0, 88.0, 92.0], ("complex", "crowded"): [25, 96.0, 80.0, 96.0, 64.0],
    ("total", ""): [100, 98.0, 85.0, 96.0, 82.0],
}
PAPER_TABLE7 = {  # paper.tex, Table 7: SynHOTS-REF val / test, OCID-VLG val / test
    "gpt-4o": [100.0, 100.0, 100.0, 91.8], "NS-VQA": [99.0, 36.2, 99.2, 9.6], "NS-MAN (ours)": [99.8, 87.1, 99.2, 52.8],
}
PAPER_TABLE8 = {  # paper.tex, Table 8: (parser / grounder) SynHOTS-REF val / test, OCID-VLG val / test
    "NS-MAN (ours)": [99.6, 79.4, 94.0, 44.3], "- / CLIP + SAM": [34.4, 37.7, 29.8, 22.3],
    "- / SoM-GPT + SAM": [77.9, 72.3, 82.2, 80.9], "NS-MAN / CLIP + SAM": [75.3, 79.9, 60.6, 53.8],
    "NS-MAN / SoM-GPT + SAM": [92.5, 90.9, 87.1, 85.8],
}
PAPER_TABLE9 = {"CROG": [77.2, 42.1], "OWG": [75.8, 72.6], "NS-MAN (ours)": [82.8, 42.3]}  # OCID-VLG val / test, J@1
HOLISTIC = ("san", "rn", "film")
NSVQA = ("nsvqa_scene", "nsvqa_parser", "nsvqa_reinforce")
NSMAN = ("grounders", "tagger", "reinforce")  # what eval task=vqa reads (parser: reinforce's init)
MODELS = ("majority", *HOLISTIC, "nsvqa", "nsman")  # the rows models= may name
TABLES = ("2", "3", "4", "5", "6", "7", "8", "9")
FIGURES = ("5",)
COMMON = {"data": "mini", "out_dir": "outputs/tables"}
VQA_OPTIONS = {"retrain": "false", "n_questions": "", "models": ""}
ROBOT_OPTIONS = {"trials": "20", "seed": "0", "oracle": "none", "grasp": "clearance", "rerun": "false"}
OPTIONS = {  # per table: its options and their defaults (besides COMMON)
    "2": VQA_OPTIONS, "4": VQA_OPTIONS, "3": {"hots_root": "", "ckpt_dir": "checkpoints/mini", "epochs": "30", "seed": "0",
                                                        "encoder": "efficientnet_lite0", "segmentation": "gt", "n_questions": "", "retrain": "false"}, "5": ROBOT_OPTIONS, "6": ROBOT_OPTIONS,
    "7": {**VQA_OPTIONS, "ocid_vlg_root": "", "ocid_version": "novel-classes"},
    "8": {"retrain": "false", "n_questions": "", "ocid_vlg_root": "", "ocid_version": "novel-classes",
          "clip_weights": "", "clip_model": "ViT-B-32", "clip_config": ""},
    "9": {"ocid_vlg_root": "", "ocid_version": "novel-classes", "retrain": "false", "n_questions": "", "models": ""},
}
TABLE_MODELS = {"2": MODELS, "4": MODELS, "7": ("nsvqa", "nsman"), "9": ("nsvqa", "nsman")}
ROBOT_TASKS = {"5": ("grasp",), "6": ("pick_and_place", "sort")}
USAGE = "usage: python scripts/reproduce.py table=2|3|4|5|6|7|8|9 | figure=5 [data=mini|small|scale2k|synhots] [key=value ...]"


def data_presets() -> tuple[str, ...]:
    return tuple(sorted(p.stem for p in (CONFIGS / "data").glob("*.yaml")))


def parse_args(argv: list[str]) -> dict:
    """The options of one target as a dict (``table`` or ``figure`` set, the other absent); figure=5: its
    options under ``options``, passed on unchecked."""
    pairs: dict[str, str] = {}
    for a in argv:
        k, sep, v = a.partition("=")
        if not sep or not k:
            raise ConfigError(f"{USAGE}; got {a!r}")
        pairs[k] = v
    if "figure" in pairs:
        if "table" in pairs:
            raise ConfigError(f"table={pairs['table']!r} and figure={pairs['figure']!r}: give one target")
        if pairs["figure"] not in FIGURES:
            raise ConfigError(f"figure={pairs['figure']!r}: expected {' or '.join(FIGURES)}")
        return {"figure": pairs.pop("figure"), "options": pairs}
    table = pairs.get("table", "2")
    if table not in TABLES:
        raise ConfigError(f"table={table!r}: expected one of {', '.join(TABLES)}")
    out = {"table": table, **COMMON, **OPTIONS[table]}
    for k, v in pairs.items():
        if k not in out:
            default = "" if "table" in pairs else " (the default)"
            raise ConfigError(f"{USAGE}; got {k}={v!r}: table={table}{default} takes "
                              f"{', '.join(o for o in out if o != 'table')}")
        out[k] = v
    if out["data"] not in data_presets():
        raise ConfigError(f"data={out['data']!r}: expected one of {', '.join(data_presets())} (configs/data/)")
    if out.get("n_questions") and (not out["n_questions"].isdigit() or int(out["n_questions"]) < 1):
        raise ConfigError(f"n_questions={out['n_questions']!r}: expected a positive integer")
    allowed = TABLE_MODELS.get(table, ())
    bad = sorted({m for m in out.get("models", "").split(",") if m} - set(allowed))
    if bad:
        raise ConfigError(f"models: unknown {', '.join(bad)} for table={table} (known: {', '.join(allowed)})")
    if table in ROBOT_TASKS:
        check_robot_args(out)
    return out


def check_robot_args(a: dict) -> None:
    from nsman.robot.skills import GRASP_SELECT

    for k in ("trials", "seed"):
        if not a[k].isdigit() or (k == "trials" and int(a[k]) < 1):
            raise ConfigError(f"{k}={a[k]!r}: expected a {'positive' if k == 'trials' else 'non-negative'} integer")
    for k, allowed in {"oracle": ("none", "parse", "grounding"), "grasp": GRASP_SELECT, "rerun": ("true", "false")}.items():
        if a[k] not in allowed:
            raise ConfigError(f"{k}={a[k]!r}: expected one of {', '.join(allowed)}")


def out_dir_of(args: dict) -> Path:
    p = Path(args["out_dir"])
    return p if p.is_absolute() else ROOT / p


def rel(p: Path) -> str:
    try:
        return str(Path(p).relative_to(ROOT))
    except ValueError:
        return str(p)


# ---------------------------------------------------------------------------------- training
def run_logged(cmd: list[str], log: Path) -> float:
    log.parent.mkdir(parents=True, exist_ok=True)
    print(f"$ {' '.join(cmd)}   (log: {rel(log)})", flush=True)
    t0 = time.perf_counter()
    with open(log, "w") as f:
        rc = subprocess.call(["nice", "-n", "10", sys.executable, str(REPO / cmd[0]), *cmd[1:]], cwd=ROOT, stdout=f, stderr=subprocess.STDOUT,
                             env={**os.environ, "PYTHONHASHSEED": "0"})
    seconds = time.perf_counter() - t0
    if rc != 0:
        tail = "".join(open(log).readlines()[-15:])
        raise SystemExit(f"{' '.join(cmd)} failed (exit {rc}) after {seconds:.0f} s; the log ends:\n{tail}")
    print(f"  done in {seconds:.0f} s", flush=True)
    return seconds


DETECTIONS = ("efficientnet_lite0", "depth")  # the detections NS-VQA's and NS-MAN's SynHOTS stages train on
SPLITS = ("train", "val", "gen_test")


def ensure_dataset(data: str, logs: Path, features: tuple[str, str] | None = None, splits: tuple[str, ...] = SPLITS) -> None:
    """Generate ``data/<data>`` when a question file of ``splits`` is missing, and extract the ``features`` =
    (encoder, segmentation) caches of ``splits`` that are missing, each with the command a user runs
    (``python scripts/generate_data.py`` / ``scripts/extract_features.py``), logged under ``logs/``. What
    exists is never made again (an incomplete dataset is reported by its loaders, naming the file)."""
    from nsman.data.features import feature_cache_path

    dataset = ROOT / "data" / data
    if not all((dataset / "questions" / f"{s}.jsonl").is_file() for s in splits):
        imported = preset(data).get("imported")
        if imported:
            raise MissingInput(f"{rel(dataset)}: no questions (data={data} is imported, not generated: {imported})")
        print(f"{rel(dataset)}: not generated yet; generating it (configs/data/{data}.yaml)", flush=True)
        run_logged(["scripts/generate_data.py", f"data={data}"], logs / f"generate_{data}.log")
    if features:
        encoder, segmentation = features
        missing = [s for s in splits if not feature_cache_path(dataset, encoder, segmentation, s).is_file()]
        if missing:
            run_logged(["scripts/extract_features.py", f"data={data}", f"encoder={encoder}", f"segmentation={segmentation}",
                        f"splits=[{','.join(missing)}]", "progress=false"], logs / f"features_{data}_{encoder}-{segmentation}.log")


def ensure_checkpoints(stages: list[str], data: str, retrain: bool | set[str], times: dict, logs: Path) -> None:
    """Train the missing checkpoints of ``stages`` (``retrain``: True for all, or a set of stage names),
    logging each run to ``logs/``; the detections they train on (:data:`DETECTIONS`) are extracted first
    when missing."""
    ckpt_dir = ROOT / "checkpoints" / data
    todo = [s for s in stages if s not in NSMAN
            and (not (ckpt_dir / f"{s}.ckpt").is_file() or retrain is True or s in retrain)]
    nsman = any(s in NSMAN for s in stages) and (retrain is True or "nsman" in retrain
                                                 or not all((ckpt_dir / f"{s}.ckpt").is_file() for s in NSMAN))
    if todo or nsman:
        ensure_dataset(data, logs, DETECTIONS)
    for stage in todo:
        ckpt = ckpt_dir / f"{stage}.ckpt"
        wall = run_logged(["train.py", f"stage={stage}", f"data={data}", "callbacks.progress=null"],
                          logs / f"{stage}_{data}.log")
        times[stage] = {"wall_seconds": round(wall, 1), "checkpoint": str(ckpt.relative_to(ROOT)),
                        "mtime": ckpt.stat().st_mtime, "command": f"python train.py stage={stage} data={data}"}
    if nsman:
        from nsman.data.manip import pairs_path

        if not pairs_path(ROOT / "data" / data, "train").is_file():  # the tagger learns from 100 of them
            run_logged(["scripts/manip_pairs.py", f"data={data}"], logs / f"manip_pairs_{data}.log")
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

    with initialize_config_dir(str(CONFIGS), version_base="1.3"):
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


# ---------------------------------------------------------------------------------- Tables 5 and 6: robot trials
def robot_settings(args: dict, ckpt_dir: Path) -> dict:
    """What the recorded trials depend on: seed, oracle, grasp selection and the checkpoints (path: mtime)."""
    from nsman.checkpoint import default_parser_checkpoint

    out = {"seed": int(args["seed"]), "oracle": args["oracle"], "grasp": args["grasp"], "checkpoints": {}}
    if args["oracle"] != "grounding":  # the grounding oracle runs no model
        for p in (ckpt_dir / "tagger.ckpt", ckpt_dir / "grounders.ckpt", default_parser_checkpoint(ckpt_dir)):
            if not p.is_file():
                raise MissingInput(f"{rel(p)}: missing; train the stages first: python scripts/demo.py "
                                   f"data={ckpt_dir.name} (make demo for mini), or run with oracle=grounding (no model)")
            out["checkpoints"][rel(p)] = p.stat().st_mtime
    return out


def run_robot_table(table: str, args: dict) -> None:
    from nsman.robot.trials import records_name, run_trials, split_counts

    data, n, tasks = args["data"], int(args["trials"]), ROBOT_TASKS[table]
    out_dir = out_dir_of(args)
    rec_dir = out_dir / f"robot_{data}"
    ckpt_dir = ROOT / "checkpoints" / data
    settings = robot_settings(args, ckpt_dir)
    resume = args["rerun"] == "false"
    for task in tasks:  # every task's records checked before any trial runs
        sp, recs = rec_dir / f"{records_name(task)}.settings.json", rec_dir / f"{records_name(task)}.jsonl"
        if resume and sp.is_file() and recs.is_file():
            old = json.loads(sp.read_text())
            diff = [f"{k}={old.get(k)!r} (now {settings[k]!r})" for k in settings if old.get(k) != settings[k]]
            if diff:
                raise ConfigError(f"{rel(recs)}: recorded with {'; '.join(diff)}; rerun=true starts over "
                                  f"(or pass the recorded settings)")
    from nsman.scene.io import atomic_write_text

    results = {}
    for task in tasks:
        rec_dir.mkdir(parents=True, exist_ok=True)
        atomic_write_text(rec_dir / f"{records_name(task)}.settings.json", json.dumps(settings, indent=2) + "\n")
        print(f"\ntable {table}: {n} {task} trials ({rel(ckpt_dir)}, oracle={args['oracle']}, seed={args['seed']}, "
              f"grasp={args['grasp']}; records in {rel(rec_dir)})", flush=True)
        results[task] = run_trials(task, n, ckpt_dir, rec_dir, oracle=None if args["oracle"] == "none" else args["oracle"],
                                   seed=int(args["seed"]), grasp_select=args["grasp"], resume=resume,
                                   log=lambda m: print(m, flush=True))
    md = robot_markdown(table, data, n, results, args)
    payload = {"table": int(table), "data": data, "trials_requested_per_task": n, "settings": settings,
               "tasks": {t: {"splits": split_counts(r["records"]), "records": rel(Path(r["paths"]["records"])),
                             "parser": r["parser"], "meta": r["meta"]} for t, r in results.items()},
               "paper": [[*k, *v] for k, v in (PAPER_TABLE5 if table == "5" else PAPER_TABLE6).items()]}
    write_table(out_dir, int(table), data, md, payload)


def robot_markdown(table: str, data: str, n: int, results: dict, args: dict) -> str:
    from nsman.robot.trials import failure_causes, pct, split_counts, table5

    first = next(iter(results.values()))
    model = ("no model (oracle=grounding: the gold action on the matched detections)" if args["oracle"] == "grounding"
             else f"checkpoints/{data} (parser {rel(Path(first['parser']))})"
             + (" with the gold program (oracle=parse)" if args["oracle"] == "parse" else ""))
    lines = [f"## Table {table} on {data}: simulated robot trials ({n} requested per task)", "",
             f"Model: {model}; seed {args['seed']}, grasp selection {args['grasp']}; MuJoCo Panda, scenes sampled "
             "per trial (nsman.robot.env.robot_layout). Real-robot rows: not reproduced (no robot here)."
             + (" With an oracle the program is the gold one, so Pars.Acc is 100 by construction." if args["oracle"] != "none"
                else ""), ""]
    for task, r in results.items():
        ran = [x for x in r["records"] if x.outcome != "skipped"]
        lines.append(f"- {task}: {len(ran)} trials run, {len(r['records']) - len(ran)} skipped (no valid instruction "
                     f"in 20 scenes); {r['meta']['wall time']} this run; records {rel(Path(r['paths']['records']))}")
    lines.append("")
    if table == "5":
        lines += [table5(results["grasp"]["records"]), "", "Paper (Table 5; reference only, not measured here):", "",
                  "| env | query | scene | #Trials | #Fail. | #Perc.Fail. | #Reas.Fail. | #Gr.Fail. |",
                  "|---|---|---|---:|---:|---:|---:|---:|"]
        lines += [f"| {e} | {q} | {s} | " + " | ".join(str(v) for v in vals) + " |" for (e, q, s), vals in PAPER_TABLE5.items()]
    else:
        counts = {t: split_counts(r["records"]) for t, r in results.items()}
        tasks = list(results)
        lines += ["| query | scene | " + " | ".join(f"{t} #Trials | {t} Pars.Acc | {t} Succ.Rate" for t in tasks) + " |",
                  "|---|---|" + "---:|---:|---:|" * len(tasks)]
        for i, c0 in enumerate(counts[tasks[0]]):
            q = "**total**" if c0["query"] == "total" else c0["query"]
            cells = [f"{c['trials']} | {pct(c['parsed'], c['trials'])} | {pct(c['success'], c['trials'])}"
                     for c in (counts[t][i] for t in tasks)]
            lines.append(f"| {q} | {c0['scene']} | " + " | ".join(cells) + " |")
        lines += ["", "Pars.Acc: the predicted program equals the gold one (up to argument wording); Succ.Rate: the "
                  "physical check passed.", "", "Paper (Table 6, sim; reference only, not measured here):", "",
                  "| query | scene | #Trials | pick and place Pars.Acc | Succ.Rate | sort Pars.Acc | Succ.Rate |",
                  "|---|---|---:|---:|---:|---:|---:|"]
        lines += [f"| {q} | {s} | " + " | ".join(str(v) for v in vals) + " |" for (q, s), vals in PAPER_TABLE6.items()]
    for task, r in results.items():
        causes = failure_causes(r["records"])
        if causes:
            lines += ["", f"Main {task} failure causes:", ""] + [f"- {k}: {v}" for k, v in causes]
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------------- Tables 7 and 8: SynHOTS-REF
OCID_LAYOUT = ("<root> = OCID_VLG/OCID_Grasp holding refer/<version>/{train,val,test}_expressions.json "
               "({\"data\": [{question, image_filename \"<seq>,<img>\", target, answer (pixel value in "
               "seg_mask_instances_combi), box, grasps}]}), <seq>/{rgb,depth,seg_mask_instances_combi}/<img>.png and "
               "OCID_sub_class_dict.py (docs: REALDATA.md section 2)")
NOT_COMPUTED = "n/c"
OCID_MODELS = ("NS-MAN / NS-VQA trained on OCID-VLG (the paper trains both from scratch on its expressions and programs): "
               "nsman has neither the program converter (the release's `program` field format is unverified, "
               "REALDATA.md section 2) nor OCID's concepts (31 classes, 67 instances) in its vocabulary")


def ocid_vlg_notes(root: str, version: str = "novel-classes") -> list[str]:
    """What the OCID-VLG cells need; a given ``ocid_vlg_root`` whose layout is wrong is a MissingInput, its records
    read (and checked field by field) with :mod:`nsman.data.ocid_vlg`."""
    if not root:
        return [f"OCID-VLG val / test (the {version} split): set ocid_vlg_root=/path/to/OCID_VLG/OCID_Grasp, "
                f"{OCID_LAYOUT}; nsman.data.ocid_vlg reads it; Table 8's '- / CLIP' row is then computed on it with "
                f"clip_weights=...; the NS-MAN / NS-VQA rows need {OCID_MODELS}"]
    from nsman.data.ocid_vlg import expressions_path, read_expressions

    counts = {}
    for split in ("train", "val", "test"):
        p = expressions_path(root, version, split)
        if not p.is_file():
            raise MissingInput(f"ocid_vlg_root={root}: no {p}; expected {OCID_LAYOUT}")
        counts[split] = len(read_expressions(root, version, split))  # a bad record: file, index and field
    return [f"OCID-VLG val / test: ocid_vlg_root={root} has refer/{version} ({counts['train']} train, "
            f"{counts['val']} val, {counts['test']} test expressions, read by nsman.data.ocid_vlg); the NS-MAN / "
            f"NS-VQA rows need {OCID_MODELS}: not computed"]


def ref_notes(table: int, clip_weights: str = "") -> list[str]:
    if table == 7:
        return ["gpt-4o (8-shot parser): needs an OpenAI-compatible endpoint (network access and a key; neither is "
                "here); the parser is there: python eval.py task=parser parser=llm parser.base_url=... "
                "parser.model=gpt-4o parser.k=8 (nsman/models/llm_parser.py)"]
    clip = ([f"CLIP rows: computed with clip_weights={clip_weights} on the ground-truth instance masks (mask.png) in "
             "place of SAM's (no SAM weights here): they measure the referring, not the segmentation; the + SAM rows "
             "need SAM's masks"] if clip_weights else
            ["CLIP + SAM (alone or as NS-MAN's grounder): needs CLIP weights and SAM's masks (neither downloadable "
             "here); give local open_clip weights with clip_weights=/path/ViT-B-32.pt [clip_model=ViT-B-32] and the two "
             "CLIP rows are computed on the ground-truth masks (nsman/eval/parser_free.py for the parser-free row, "
             "eval.py task=parser grounder=clip for NS-MAN / CLIP)"])
    return [*clip,
            "SoM-GPT + SAM (alone or as NS-MAN's grounder): needs the gpt-4o API (network and a key) and SAM's masks; "
            "the grounder is there: grounder=som grounder.base_url=... grounder.model=gpt-4o (nsman/models/set_of_marks.py)"]


def print_notes(title: str, notes: list[str]) -> None:
    print(f"\n{title}")
    for n in notes:
        print(f"- {n}")
    sys.stdout.flush()


def ref_rows(table: int, args: dict, times: dict) -> tuple[list[dict], dict[str, int]]:
    from nsman.eval.baselines import run_model
    from nsman.eval.vqa import run as run_nsman
    from nsman.scene.dataset import load_questions

    data, nq = args["data"], args["n_questions"]
    extra = [f"task.n_questions={nq}"] if nq else []
    models = {m for m in args.get("models", "").split(",") if m}
    ckpt_dir = ROOT / "checkpoints" / data
    rows: dict[str, dict] = {}
    n_ref: dict[str, int] = {}
    for split in ("val", "gen_test"):
        records = load_questions(ROOT / "data" / data, split)[: int(nq) if nq else None]
        n_ref[split] = column_counts(records).get("REF", 0)
        if table == 7 and (not models or "nsvqa" in models):
            out = run_model(eval_config(data, split, "task=vqa", "model=nsvqa_reinforce", *extra))["rows"]
            gt = next(r for r in out if r["name"].endswith("w/ GT perception"))
            row = rows.setdefault("nsvqa", {"name": "NS-VQA (parser, GT perception)", "checkpoint": gt["checkpoint"],
                                            "train_seconds": fit_time([ckpt_dir / f"{s}.ckpt" for s in NSVQA], times,
                                                                      list(NSVQA)), "values": {}})
            row["values"][split] = clean(gt["table2"]["REF"])
        if not models or "nsman" in models:
            cfg = eval_config(data, split, "task=vqa", *extra)
            out = run_nsman(cfg)
            name = "NS-MAN (parser, GT perception)" if table == 7 else "NS-MAN (full pipeline)"
            row = rows.setdefault("nsman", {"name": name, "checkpoint": f"{cfg.task.tagger_ckpt} + {cfg.task.parser_ckpt}"
                                            + ("" if table == 7 else f" + {cfg.task.grounders_ckpt}"),
                                            "train_seconds": times.get("nsman", {}).get("wall_seconds"), "values": {}})
            row["values"][split] = clean((out["gt_perception"] if table == 7 else out)["table2"]["REF"])
    if table == 8 and args.get("clip_weights"):
        clip_rows(args, rows)
    for r in rows.values():
        r["checkpoint"] = r["checkpoint"].replace(str(ROOT) + "/", "")
    return list(rows.values()), n_ref


def clip_rows(args: dict, rows: dict) -> None:
    """Table 8's CLIP rows on the ground-truth masks: the parser-free CLIP (the crop that best matches the
    whole question, :mod:`nsman.eval.parser_free`) and NS-MAN's parser with the CLIP grounder
    (``eval.py task=parser grounder=clip``)."""
    from nsman.eval.parser import run as run_parser
    from nsman.eval.parser_free import ref_accuracy
    from nsman.models.clip_grounder import CLIPBackend
    from nsman.scene.dataset import load_questions, load_scenes

    data, nq = args["data"], args["n_questions"]
    w, model, mcfg = args["clip_weights"], args["clip_model"], args["clip_config"] or None
    backend = CLIPBackend(w, model, model_config=mcfg, dataset_dir=ROOT / "data" / data)
    alone = rows.setdefault("clip", {"name": "- / CLIP (GT masks)", "checkpoint": w, "train_seconds": None, "values": {}})
    with_parser = rows.setdefault("nsman_clip", {"name": "NS-MAN / CLIP (GT masks)", "checkpoint": w,
                                                 "train_seconds": None, "values": {}})
    for split in ("val", "gen_test"):
        records = load_questions(ROOT / "data" / data, split)[: int(nq) if nq else None]
        scenes = load_scenes(ROOT / "data" / data, split, {r["scene_id"] for r in records})
        alone["values"][split] = clean(ref_accuracy(backend, records, scenes, progress=True)["accuracy"])
        extra = [f"task.n_questions={nq}"] if nq else []
        over = [f"grounder.weights={w}", f"grounder.model_name={model}"] + ([f"grounder.model_config={mcfg}"] if mcfg else [])
        out = run_parser(eval_config(data, split, "task=parser", "grounder=clip", *over, *extra))
        with_parser["values"][split] = clean(out["table2"]["REF"])
    if args["ocid_vlg_root"]:  # parser-free: no model trained on OCID-VLG needed, only its images and masks
        from nsman.data.ocid_vlg import OCIDVLGDataset
        from nsman.eval.parser_free import ocid_accuracy

        for split in ("val", "test"):
            ds = OCIDVLGDataset(args["ocid_vlg_root"], split, args["ocid_version"], with_depth=False)
            alone["values"][f"ocid_{split}"] = clean(ocid_accuracy(backend, ds, int(nq) if nq else None, progress=True)["accuracy"])


def clean(v):
    return None if v is None or (isinstance(v, float) and math.isnan(v)) else v


def ref_markdown(table: int, data: str, rows: list[dict], n_ref: dict[str, int], notes: list[str]) -> str:
    what = ("parsing accuracy (%) with ground-truth perception: the parsed program executed on the ground-truth "
            "scene graph gives the gold object" if table == 7 else
            "grounding accuracy (%): the full pipeline on the cached detections names the detection matched to the "
            "gold object (Hungarian mask IoU >= 0.5)")
    lines = [f"## Table {table} on {data}: {what}", "",
             f"SynHOTS-REF here is data/{data}'s REF questions (Table 2's REF column: ref + grasp questions), "
             "val (seen vocabulary) and gen_test (held-out words), the paper's val / test; "
             + ("OCID-VLG: the rows that need no model trained on it, on its val / test expressions over the "
                "ground-truth instance masks." if any("ocid_val" in r["values"] for r in rows) else "OCID-VLG is not used."), "",
             f"| Method | SynHOTS-REF val ({data}, {n_ref['val']} q.) | SynHOTS-REF test ({data} gen_test, "
             f"{n_ref['gen_test']} q.) | OCID-VLG val | OCID-VLG test | train time | checkpoint |",
             "|---|---:|---:|---:|---:|---:|---|"]
    for r in rows:
        ocid = [fmt(r["values"][k]) if k in r["values"] else NOT_COMPUTED for k in ("ocid_val", "ocid_test")]
        lines.append(f"| {r['name']} | {fmt(r['values'].get('val'))} | {fmt(r['values'].get('gen_test'))} | "
                     f"{ocid[0]} | {ocid[1]} | {fmt_time(r['train_seconds'])} | {r['checkpoint']} |")
    others = (("gpt-4o (8-shot)",) if table == 7 else
              ("- / CLIP + SAM", "- / SoM-GPT + SAM", "NS-MAN / CLIP + SAM", "NS-MAN / SoM-GPT + SAM"))
    computed = {r["name"].replace(" (GT masks)", " + SAM") for r in rows}
    for name in others:
        if name not in computed:
            lines.append(f"| {name} | " + " | ".join([NOT_COMPUTED] * 4) + " | - | - |")
    lines += ["", f"{NOT_COMPUTED}: not computed here, for want of:", ""] + [f"- {n}" for n in notes]
    paper = PAPER_TABLE7 if table == 7 else PAPER_TABLE8
    lines += ["", f"Paper (Table {table}; reference only, not measured here):", "",
              "| Method | SynHOTS-REF val | SynHOTS-REF test | OCID-VLG val | OCID-VLG test |", "|---|---:|---:|---:|---:|"]
    lines += [f"| {k} | " + " | ".join(str(v) for v in vals) + " |" for k, vals in paper.items()]
    return "\n".join(lines) + "\n"


def run_ref_table(table: int, args: dict) -> None:
    data, out_dir = args["data"], out_dir_of(args)
    notes = ocid_vlg_notes(args["ocid_vlg_root"], args["ocid_version"]) + ref_notes(table, args.get("clip_weights", ""))
    print_notes(f"Table {table}: not computable here (their cells read {NOT_COMPUTED}):", notes)
    models = {m for m in args.get("models", "").split(",") if m}
    stages = (list(NSVQA) if table == 7 and (not models or "nsvqa" in models) else [])
    stages += list(NSMAN) if not models or "nsman" in models else []
    times = train_missing(stages, args)
    rows, n_ref = ref_rows(table, args, times)
    md = ref_markdown(table, data, rows, n_ref, notes)
    write_table(out_dir, table, data, md, {"table": table, "data": data, "splits": ["val", "gen_test"],
                                           "ref_questions": n_ref, "rows": rows, "not_computed": notes,
                                           "paper": PAPER_TABLE7 if table == 7 else PAPER_TABLE8})


# ---------------------------------------------------------------------------------- Tables 3 and 9: nothing here
HOTS_LAYOUT = ("HOTS_v1/scene/RGB/<s>.png, scene/InstanceSegmentation/SegmentationObject/<s>.npy, "
               "scene/SemanticSegmentation/SegmentationClass/<s>.npy, scene/ObjectDetection/{Annotations/<s>.xml, "
               "class_names.txt} and object/<cls>/<n>.png crops (docs: REALDATA.md section 1)")


HOTS_REASONING = ("HOTS-Reas. (REF / VQA, and the GT row's): HOTS scene graphs and questions (the paper's 5,676 "
                  "scene-question pairs over 108 scenes, 22 fine-tune / 86 test) are published in no repository "
                  "(REALDATA.md section 1); our question engine would need 3D boxes for its relations, and the HOTS "
                  "layout has no camera model (data=hots_sim has both: its REF / VQA columns are computed)")


def hots_notes() -> list[str]:
    return [f"HOTS scenes: hots_root=/path/to/HOTS_v1 (real HOTS, or data/hots_sim/HOTS_v1, hots_sim's export), laid out "
            f"as {HOTS_LAYOUT}, imported into data/hots by nsman.data.hots_import: the HOTS-Perc. columns (Cat / Col / "
            "Mat) of every #Data row; or data=hots_sim, the HOTS-like stand-in (generated when missing): every column",
            HOTS_REASONING]


def grasp_notes(root: str, version: str = "novel-classes") -> list[str]:
    return [*ocid_vlg_notes(root, version),
            "J@1 on OCID-VLG: nsman.eval.grasp_j1 scores top-down grasps as rectangles in the table plane; OCID's "
            "grasps are 4-DoF image rectangles, so our grasps would have to be projected into its image (or its "
            "rectangles onto its depth's table plane), and OCID's per-object rectangle lists read as the GT set",
            "CROG (its trained weights) and OWG (gpt-4o + SAM + GR-ConvNet): external models, not available offline",
            "the SynHOTS analogue is computed without ocid_vlg_root (python scripts/reproduce.py table=9 data=mini); "
            "its grasp labels come from the same analytic planner that proposes NS-MAN's grasps (on the full simulated "
            "surface vs the visible depth points), so it does not measure what the paper's OCID-VLG J@1 does"]


def run_missing_table(table: int, args: dict) -> None:
    if table == 3:
        notes, paper = hots_notes(), PAPER_TABLE3
        cols = "#Data | Cat | Col | Mat | REF | VQA"
        need = f"a HOTS root (hots_root=/path/to/HOTS_v1) or a HOTS-like dataset (data=hots_sim), not data={args['data']}"
    else:
        notes, paper = grasp_notes(args["ocid_vlg_root"], args["ocid_version"]), PAPER_TABLE9
        cols = "OCID-VLG val | OCID-VLG test"
        need = "OCID-VLG (ocid_vlg_root=/path/to/OCID_VLG/OCID_Grasp), a model trained on it and the J@1 metric"
    print_notes(f"Table {table}: no row can be computed here; missing:", notes)
    print(f"\nPaper (Table {table}; reference only, not measured here):\n\n| Method | {cols} |\n|---|"
          + "---:|" * (cols.count("|") + 1))
    for k, vals in paper.items():
        print(f"| {k} | " + " | ".join(str(v) for v in vals) + " |")
    sys.stdout.flush()
    raise MissingInput(f"table {table}: nothing can be computed here: it needs {need} (the lines above say what each is)")


def run_grasp_table(args: dict) -> None:
    """Table 9 on SynHOTS (data=<data>): J@1 of the referred object's top-1 grasp, :mod:`nsman.eval.grasp_j1`."""
    from nsman.eval import grasp_j1

    data, out_dir = args["data"], out_dir_of(args)
    notes = grasp_notes("")[:3]
    print_notes(f"Table 9: not computable here (their cells read {NOT_COMPUTED}):", notes)
    models = [m for m in ("nsman", "nsvqa") if not args["models"] or m in args["models"].split(",")]
    stages = (list(NSMAN) if "nsman" in models else []) + (list(NSVQA) if "nsvqa" in models else [])
    train_missing(stages, args)
    t0 = time.perf_counter()
    res = grasp_j1.run(lambda split, *o: eval_config(data, split, *o), ROOT / "data" / data,
                       n_questions=int(args["n_questions"]) if args["n_questions"] else None, models=models,
                       log=lambda m: print(m, flush=True))
    res["wall_seconds"] = round(time.perf_counter() - t0, 1)
    for sp in res["splits"].values():
        for info in sp["models"].values():
            info["checkpoint"] = info["checkpoint"].replace(str(ROOT) + "/", "")
    given = [f"{k}={v}" for k, v in args.items() if k not in ("table", "data") and v != {**COMMON, **OPTIONS["9"]}[k]]
    cmd = " ".join(["python scripts/reproduce.py table=9", f"data={data}", *given])
    md = grasp_markdown(data, res, notes, cmd)
    write_table(out_dir, 9, data, md, {"table": 9, "data": data, "command": cmd, **res, "not_computed": notes,
                                       "paper": PAPER_TABLE9})


def grasp_markdown(data: str, res: dict, notes: list[str], cmd: str) -> str:
    from nsman.eval.grasp_j1 import JAW_M

    v, t = res["splits"]["val"], res["splits"]["gen_test"]
    lines = [f"## Table 9 on {data}: J@1 (%) of the referred object's top-1 grasp", "", f"`{cmd}` ({fmt_time(res['wall_seconds'])})", "",
             f"SynHOTS-REF = data/{data}'s REF questions (ref + grasp; Tables 7 / 8's set) whose gold object has a feasible "
             "scene.json grasp annotation (n). A question counts when the model names the detection matched to the gold "
             "object and that detection's top-1 grasp (the feature cache's, analytic on its visible depth points) is "
             f"within {res['angle_threshold_deg']:.0f} degrees (mod 180) of the gold object's annotated grasp with "
             f"rectangle IoU > {res['iou_threshold']} (table-plane rectangles: opening width x {100 * JAW_M:.0f} cm jaw). "
             "GT object: the gold object's detection whatever the model says (perception's grasp alone: the upper bound "
             "of the rows above it). Caveat: the annotation is the same analytic planner on the object's full simulated "
             "surface, one grasp per object, so this measures how far partial depth moves the planner's choice (a symmetric "
             "object's equally good other grasps count as misses), not an independent grasp detector as on OCID-VLG.", "",
             f"| Method | SynHOTS-REF val J@1 ({data}, n={v['n']}) | SynHOTS-REF test J@1 ({data} gen_test, n={t['n']}) | "
             "OCID-VLG val | OCID-VLG test | grounding acc. val / test (all REF) | detections | checkpoint |",
             "|---|---:|---:|---:|---:|---:|---|---|"]
    label = {"NS-MAN": "NS-MAN (full pipeline)", "NS-VQA": "NS-VQA (full pipeline)", "GT object": "GT object (upper bound)"}
    for name in v["rows"]:
        mv, mt = v["models"][name], t["models"][name]
        acc = "-" if name == "GT object" else f"{fmt(mv['grounding_acc'])} / {fmt(mt['grounding_acc'])}"
        lines.append(f"| {label[name]} | {fmt(v['rows'][name]['j1'])} | {fmt(t['rows'][name]['j1'])} | {NOT_COMPUTED} | "
                     f"{NOT_COMPUTED} | {acc} | {mv['features']} | {mv['checkpoint']} |")
    for name in ("CROG", "OWG"):
        lines.append(f"| {name} | " + " | ".join([NOT_COMPUTED] * 4) + " | - | - | - |")
    lines += ["", "| split | REF questions | scored (n) | no feasible GT grasp (not scored) | gold object undetected "
              "(of n) | gold detection's grasp infeasible (of n) | GT object J@1, jaw " + " / ".join(
                  f"{100 * float(j):.0f} cm" for j in v["gt_object_jaw_sensitivity"]) + " |", "|---|---:|---:|---:|---:|---:|---:|"]
    for split, r in res["splits"].items():
        lines.append(f"| {split} | {r['n_ref']} | {r['n']} | {r['no_gt_grasp']} | {r['gold_undetected']} | "
                     f"{r['perceived_infeasible']} | " + " / ".join(fmt(x) for x in r["gt_object_jaw_sensitivity"].values()) + " |")
    for split, r in res["splits"].items():
        for name, info in r["models"].items():
            if info.get("note"):
                lines.append(f"- {split} {name}: {info['note']}")
    lines += ["", f"{NOT_COMPUTED}: not computed here, for want of:", ""] + [f"- {n}" for n in notes]
    lines += ["", "Paper (Table 9, OCID-VLG; reference only, not measured here):", "",
              "| Method | OCID-VLG val J@1 | OCID-VLG test J@1 |", "|---|---:|---:|"]
    lines += [f"| {k} | " + " | ".join(str(x) for x in vals) + " |" for k, vals in PAPER_TABLE9.items()]
    return "\n".join(lines) + "\n"


def preset(data: str) -> dict:
    """``configs/data/<data>.yaml`` as a dict."""
    from omegaconf import OmegaConf

    return OmegaConf.to_container(OmegaConf.load(CONFIGS / "data" / f"{data}.yaml"))


def is_hots_like(data: str) -> bool:
    """A ``configs/data/`` preset that generates a HOTS-like dataset (``export: hots``, e.g. hots_sim)."""
    return preset(data).get("export") == "hots"


HOTS_DATA = "hots"  # configs/data/hots.yaml: where table=3 hots_root=... imports real HOTS


def run_table3(args: dict) -> None:
    """Table 3: on a HOTS-like dataset (data=hots_sim), or on a HOTS-layout root (hots_root=<HOTS_v1>: real HOTS, or
    hots_sim's export) imported into data/hots by :mod:`nsman.data.hots_import`. :mod:`nsman.pipelines.table3`
    trains the missing fine-tune rows and scores the seven rows on the test split (on an import: Cat / Col / Mat,
    HOTS has no questions)."""
    from nsman.pipelines import table3

    out_dir = out_dir_of(args)
    if not args["epochs"].isdigit() or int(args["epochs"]) < 1:
        raise ConfigError(f"epochs={args['epochs']!r}: expected a positive integer")
    seeds = args["seed"].split(",")
    if not all(x.isdigit() for x in seeds) or len(set(seeds)) < len(seeds):
        raise ConfigError(f"seed={args['seed']!r}: expected a non-negative integer or a comma list of distinct ones (0,1,2)")
    if args["segmentation"] not in ("gt", "depth", "maskrcnn"):
        raise ConfigError(f"segmentation={args['segmentation']!r}: expected gt, depth or maskrcnn")
    if args["hots_root"]:
        from nsman.data.hots_import import import_hots

        if args["segmentation"] != "gt":
            raise ConfigError(f"segmentation={args['segmentation']!r} with hots_root: only gt (HOTS's instance masks; "
                              "the other segmenters need depth and a camera model, which the HOTS layout lacks)")
        data = args["data"] = HOTS_DATA
        print(f"importing {args['hots_root']} into {rel(ROOT / 'data' / data)} (nsman.data.hots_import)", flush=True)
        import_hots(args["hots_root"], ROOT / "data" / data, encoder=args["encoder"], log=lambda m: print(m, flush=True))
        print_notes("Table 3 on a HOTS root: not computable (their cells read -):", [HOTS_REASONING])
    else:
        data = args["data"]
        ensure_dataset(data, out_dir / "logs", (args["encoder"], args["segmentation"]), ("train", "val"))
    ckpt_dir = Path(args["ckpt_dir"])
    ckpt_dir = ckpt_dir if ckpt_dir.is_absolute() else ROOT / ckpt_dir
    source = ckpt_dir.name if ckpt_dir.parent == ROOT / "checkpoints" and ckpt_dir.name in data_presets() else None
    if source and not all((ckpt_dir / f"{s}.ckpt").is_file() for s in NSMAN):  # the SynHOTS models, as Table 2 trains them
        print(f"{rel(ckpt_dir)}: no SynHOTS {' / '.join(NSMAN)} checkpoints yet; training them on data={source}", flush=True)
        train_missing(list(NSMAN), {**args, "data": source, "retrain": "false"})
    t0 = time.perf_counter()
    results = []
    for seed in seeds:  # each seed's fine-tune runs are keyed by their settings: a seed already run is reused
        if len(seeds) > 1:
            print(f"\nseed {seed}", flush=True)
        results.append(table3.run(ROOT, data, ckpt_dir, out_dir, run_logged, epochs=int(args["epochs"]), seed=int(seed),
                                  encoder=args["encoder"], segmentation=args["segmentation"],
                                  n_questions=int(args["n_questions"]) if args["n_questions"] else None,
                                  retrain=args["retrain"].lower() in ("1", "true", "yes"), log=lambda m: print(m, flush=True)))
        for r in results[-1]["rows"]:
            r["checkpoint"] = rel(Path(r["checkpoint"])) if r["checkpoint"].startswith("/") else r["checkpoint"]
    res = results[0] if len(results) == 1 else table3.over_seeds(results)
    res["wall_seconds"] = round(time.perf_counter() - t0, 1)
    write_table(out_dir, 3, data, table3_markdown(data, res), {"table": 3, "data": data, **res, "paper": PAPER_TABLE3})


def table3_markdown(data: str, res: dict) -> str:
    st = res["settings"]
    lines = [f"## Table 3 on {data}: few-shot transfer of the visual grounders (test split: {res['n_scenes']} scenes, "
             f"{res['n_objects']} objects, {res['n_questions']} questions of which {res['n_ref']} REF)", "",
             f"Fine-tuned on {data}'s train split ({st['epochs']} epochs, "
             + (f"seeds {', '.join(map(str, st['seed']))}: mean ± sample std" if isinstance(st["seed"], list)
                else f"seed {st['seed']}") + f", {st['encoder']}-"
             f"{st['segmentation']} features) from the SynHOTS grounders of {rel(Path(st['pretrained']))}"
             + ("; tagger + parser (tagger.ckpt, reinforce.ckpt) unchanged. Cat / Col / Mat: top-1 query accuracy of the "
                "matched objects; REF: execution accuracy of the REF questions; VQA: of every other question."
                if res["n_questions"] else
                ". Cat / Col / Mat: top-1 query accuracy of every instance mask's object. No questions (HOTS publishes "
                "none): REF / VQA not computed."), "",
             "| Method | #Data | Cat | Col | Mat | REF | VQA | train time | checkpoint |",
             "|---|---|---:|---:|---:|---:|---:|---:|---|"]
    def cell(r, c):
        sd = r.get(f"{c}_std")
        return fmt(r[c]) + (f" ± {sd:.1f}" if sd is not None else "")

    for r in res["rows"]:
        lines.append(f"| {r['name']} | {r['data']} | " + " | ".join(cell(r, c) for c in ("Cat", "Col", "Mat", "REF", "VQA"))
                     + f" | {fmt_time(r['train_seconds'])} | {r['checkpoint']} |")
    lines += ["", "Paper (Table 3, real HOTS; reference only, not measured here):", "",
              "| Method | #Data | Cat | Col | Mat | REF | VQA |", "|---|---|---:|---:|---:|---:|---:|"]
    lines += [f"| {k} | " + " | ".join(str(v) for v in vals) + " |" for k, vals in PAPER_TABLE3.items()]
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------------- figures
def run_figure(figure: str, options: dict[str, str]) -> None:
    """``nsman.pipelines.figure<N>.run(options)`` (imported here: its dependencies load only for it)."""
    name = f"nsman.pipelines.figure{figure}"
    try:
        module = importlib.import_module(name)
    except ModuleNotFoundError as e:
        if e.name != name:
            raise
        raise MissingInput(f"figure={figure}: {name.replace('.', '/')}.py is not there yet; nothing to run") from None
    module.run(options)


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


def write_table(out_dir: Path, table: int, data: str, md: str, payload: dict) -> None:
    from nsman.scene.io import atomic_write_text

    print("\n" + md)
    out_dir.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out_dir / f"table{table}_{data}.md", md)
    atomic_write_text(out_dir / f"table{table}_{data}.json", json.dumps(payload, indent=2, default=str) + "\n")
    print(f"wrote {rel(out_dir / f'table{table}_{data}.md')} and .json")


def train_missing(stages: list[str], args: dict) -> dict:
    """Generate / extract what ``data/<data>`` lacks (:func:`ensure_dataset`), train what ``stages`` lack
    (``retrain``), record the wall times in ``<out_dir>/train_seconds_<data>.json``."""
    data, out_dir = args["data"], out_dir_of(args)
    ensure_dataset(data, out_dir / "logs")
    flag = args["retrain"].lower()
    retrain: bool | set[str] = True if flag in ("1", "true", "yes") else {s for s in flag.split(",") if s not in ("", "0", "false", "no")}
    out_dir.mkdir(parents=True, exist_ok=True)
    times_path = out_dir / f"train_seconds_{data}.json"
    times = json.loads(times_path.read_text()) if times_path.is_file() else {}
    new: dict = {}
    ensure_checkpoints(stages, data, retrain, new, out_dir / "logs")
    times.update(new)
    times_path.write_text(json.dumps(times, indent=2) + "\n")
    return times


def run_vqa_table(table: int, args: dict) -> None:
    data = args["data"]
    models = {m for m in args["models"].split(",") if m}
    stages = list(NSVQA) if not models or "nsvqa" in models else []
    stages += [s for s in (HOLISTIC if table == 2 else ()) if not models or s in models]
    if not models or "nsman" in models:
        stages += list(NSMAN)
    times = train_missing(stages, args)
    rows = collect_rows(table, data, args["n_questions"], models, times)
    write_table(out_dir_of(args), table, data, markdown(table, data, rows),
                {"table": table, "data": data, "split": "val" if table == 2 else "gen_test", "rows": rows,
                 "paper": PAPER_TABLE2 if table == 2 else PAPER_TABLE4, "train_seconds": times})


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] in ("-h", "--help"):
        print(__doc__)
        return
    with exit_on_input_error():  # a bad argument, a missing dataset, checkpoint or external input: one line, exit 2
        run(argv)


def run(argv: list[str]) -> None:
    args = parse_args(argv)
    if "figure" in args:
        return run_figure(args["figure"], args["options"])
    import torch

    torch.set_num_threads(1)
    table = args["table"]
    if table in ("2", "4"):
        run_vqa_table(int(table), args)
    elif table in ROBOT_TASKS:
        run_robot_table(table, args)
    elif table in ("7", "8"):
        run_ref_table(int(table), args)
    elif table == "3" and (args["hots_root"] or is_hots_like(args["data"])):
        run_table3(args)
    elif table == "9" and not args["ocid_vlg_root"]:
        run_grasp_table(args)
    else:
        run_missing_table(int(table), args)


if __name__ == "__main__":
    main()
