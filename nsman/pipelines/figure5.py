"""Fig. 5 of the paper, the three sample-efficiency panels, as a re-runnable experiment.

``python scripts/reproduce.py figure=5 data=mini [budget=quick|standard|full] [seeds=0,1,2] [panels=left,middle,right]
[retrain=false]`` (or ``python -m nsman.pipelines.figure5 <the same key=value>``) calls :func:`run`:

- **left**: the concept tagger's entity F1 on val and gen_test vs the number of tagged training questions, per
  tagger (MiniLM, distilBERT where its weights are in the local Hugging Face cache, the GloVe GRU baseline);
- **middle**: VQA accuracy (val Overall, full pipeline, the code of ``eval.py task=vqa``) vs the number of
  supervised programs of the parser stage, one curve per amount of REINFORCE question-answer pairs; the
  grounders and the tagger are ``checkpoints/<data>/``'s (the demo's), only the parser and REINFORCE vary;
- **right**: VQA accuracy (val, closed questions) vs the number of training question-answer pairs for NS-MAN,
  NS-VQA and the holistic SAN / RN / FiLM; the plot reads whatever runs exist and names the missing ones.

The points, curves, seeds and per-budget settings of each panel are data: the ``figure5`` block of
``configs/experiment/figure5_<panel>.yaml`` (whose ``stages`` and ``hydra.sweeper.params`` make the same
training a Hydra multirun: ``python train.py -m experiment=figure5_<panel> hydra/launcher=joblib``).

Every training run is ``python train.py stage=<stage> <overrides>`` with
``paths.ckpt_dir=checkpoints/<data>/sweeps/<stage>-<hash of the sorted overrides>/``: the folder is keyed by
the run's settings, so a run shared by two panels (the middle panel's parser at 300 programs, the right
panel's) trains once, and a run whose folder holds its checkpoint, trained with the same settings (the
composed config's model / datamodule / trainer / seed, as ``train.py experiment=...`` compares them) from the
same input checkpoints, is never redone; a changed one is (``retrain=true``: every run). Each point's metrics
are cached as JSON beside its checkpoint (``run.json``: the training's final metrics; ``eval-<hash>.json``: the
VQA evaluation), so a re-invocation only plots. One line is printed per run (what, how long); each run's log
is ``outputs/tables/logs/figure5_<data>/<run>.log``.

Outputs: ``outputs/figures/figure5_<panel>_<data>.png`` per panel, ``outputs/figures/figure5_<data>.png`` (the
panels side by side), ``outputs/tables/figure5_<data>.md`` / ``.json`` with every point (n, seeds, values,
mean, std over seeds).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from nsman.checkpoint import ConfigError, MissingInput

ROOT = Path(__file__).resolve().parents[2]
CONFIG_DIR = ROOT / "configs"
PANELS = ("left", "middle", "right")
BUDGETS = ("quick", "standard", "full")
DEFAULTS = {"data": "mini", "budget": "quick", "seeds": "", "panels": ",".join(PANELS), "retrain": "false",
            "jobs": "2", "train": "true", "points": "", "curves": ""}
ALLOWED = {
    "data": "a dataset config of configs/data/ (mini, small, scale2k, synhots)",
    "budget": "quick | standard | full",
    "seeds": "a comma list of non-negative integers (default: the budget's, quick 0, standard and full 0,1,2)",
    "panels": "a comma list of left, middle, right",
    "retrain": "true | false",
    "jobs": "a positive integer: runs side by side (default 2)",
    "train": "true | false (false: train and evaluate nothing, plot the runs that exist)",
    "points": "a comma list of positive integers replacing every selected panel's x values",
    "curves": "a comma list of curve labels to keep (e.g. MiniLM,GloVe GRU; NS-MAN,CNN-LSTM-SAN)",
}
ROOT_CKPT = "${paths.root_dir}/checkpoints/${data.name}"  # an override's view of checkpoints/<data>/
HOLISTIC = ("san", "rn", "film")
TRUE, FALSE = ("1", "true", "yes"), ("0", "false", "no")


# ---------------------------------------------------------------------------------- options
@dataclass
class Options:
    data: str
    budget: str
    seeds: list[int] | None
    panels: list[str]
    retrain: bool
    jobs: int
    train: bool
    points: list[int] | None
    curves: list[str] | None


def _flag(key: str, value: str) -> bool:
    if value.lower() in TRUE:
        return True
    if value.lower() in FALSE:
        return False
    raise ConfigError(f"figure=5: {key}={value!r}: expected {ALLOWED[key]}")


def _ints(key: str, value: str, minimum: int) -> list[int]:
    try:
        out = [int(s) for s in value.split(",") if s.strip()]
    except ValueError:
        out = []
    if not out or any(v < minimum for v in out) or len(set(out)) != len(out):
        raise ConfigError(f"figure=5: {key}={value!r}: expected {ALLOWED[key]}, no repeats")
    return out


def parse_options(options: dict[str, str]) -> Options:
    """The options of ``figure=5`` (every key=value after it); a bad key or value is one ConfigError naming the key
    and what it allows."""
    options = dict(options)
    if str(options.pop("figure", "5")) != "5":  # scripts/reproduce.py may pass its own figure=5 along
        raise ConfigError("figure=5: this is the Fig. 5 experiment; figure must be 5")
    unknown = sorted(set(options) - set(DEFAULTS))
    if unknown:
        raise ConfigError(f"figure=5: unknown option {', '.join(unknown)}; allowed: "
                          + "; ".join(f"{k} ({v})" for k, v in ALLOWED.items()))
    o = {**DEFAULTS, **{k: str(v) for k, v in options.items()}}
    data_options = sorted(p.stem for p in (CONFIG_DIR / "data").glob("*.yaml"))
    if o["data"] not in data_options:
        raise ConfigError(f"figure=5: data={o['data']!r}: expected one of {', '.join(data_options)}")
    if o["budget"] not in BUDGETS:
        raise ConfigError(f"figure=5: budget={o['budget']!r}: expected {ALLOWED['budget']}")
    panels = [p.strip() for p in o["panels"].split(",") if p.strip()]
    bad = [p for p in panels if p not in PANELS]
    if not panels or bad or len(set(panels)) != len(panels):
        raise ConfigError(f"figure=5: panels={o['panels']!r}: expected {ALLOWED['panels']}")
    seeds = _ints("seeds", o["seeds"], 0) if o["seeds"].strip() else None
    if seeds is not None and o["budget"] == "quick" and len(seeds) > 1:
        raise ConfigError(f"figure=5: seeds={o['seeds']!r}: budget=quick runs one seed; "
                          "budget=standard (quick's points) and budget=full run several (default 0,1,2)")
    jobs = _ints("jobs", o["jobs"], 1)
    if len(jobs) != 1:
        raise ConfigError(f"figure=5: jobs={o['jobs']!r}: expected {ALLOWED['jobs']}")
    points = _ints("points", o["points"], 1) if o["points"].strip() else None
    curves = [c.strip() for c in o["curves"].split(",") if c.strip()] or None
    opts = Options(o["data"], o["budget"], seeds, [p for p in PANELS if p in panels], _flag("retrain", o["retrain"]),
                   jobs[0], _flag("train", o["train"]), points, curves)
    if curves:
        known = {label for p in opts.panels for label in curve_labels(p, panel_spec(p))}
        bad = [c for c in curves if c not in known]
        if bad:
            raise ConfigError(f"figure=5: curves: unknown {', '.join(bad)} for panels {','.join(opts.panels)} "
                              f"(known: {', '.join(sorted(known))})")
    return opts


def panel_spec(panel: str) -> dict[str, Any]:
    """The ``figure5`` block of ``configs/experiment/figure5_<panel>.yaml``."""
    from omegaconf import OmegaConf

    path = CONFIG_DIR / "experiment" / f"figure5_{panel}.yaml"
    spec = OmegaConf.to_container(OmegaConf.load(path), resolve=False).get("figure5")
    if not isinstance(spec, dict) or set(spec.get("budgets") or {}) != set(BUDGETS):
        raise ConfigError(f"{path}: needs a figure5 block with budgets {', '.join(BUDGETS)}")
    return spec


def curve_labels(panel: str, spec: dict) -> list[str]:
    if panel == "left":
        return list(spec["curves"])
    if panel == "right":
        return list(spec["models"])
    return [middle_label(m) for b in BUDGETS for m in spec["budgets"][b]["curves"]]


def middle_label(m: int | None) -> str:
    return "REINFORCE: all QA pairs" if m is None else f"REINFORCE: {m:,} QA pairs"


# ---------------------------------------------------------------------------------- runs
def run_key(stage: str, overrides: list[str] | tuple[str, ...]) -> str:
    """``<stage>-<10 hex digits>``: the same stage and overrides (in any order) give the same key."""
    text = "\n".join([f"stage={stage}", *sorted(overrides)])
    return f"{stage}-{hashlib.sha1(text.encode()).hexdigest()[:10]}"


@dataclass(frozen=True)
class Run:
    """One ``python train.py stage=<stage> <overrides>``; ``deps``: runs whose checkpoints its overrides name."""

    stage: str
    overrides: tuple[str, ...]
    deps: tuple[Run, ...] = ()
    what: str = ""

    @property
    def key(self) -> str:
        return run_key(self.stage, self.overrides)

    def dir(self, ctx: Context) -> Path:
        return ctx.sweeps / self.key

    def ckpt_ref(self) -> str:
        """This run's checkpoint as an override value (location independent)."""
        return f"{ROOT_CKPT}/sweeps/{self.key}/{self.stage}.ckpt"


@dataclass(frozen=True)
class Eval:
    """The VQA evaluation of a run's checkpoint (``kind``: nsman, nsvqa, or a holistic model's stage)."""

    run: Run
    kind: str
    split: str = "val"
    n_questions: int | None = None
    scene_ckpt: str | None = None  # NS-VQA's scene parser (an override value)
    needs: tuple[Run, ...] = ()  # other runs whose checkpoints it reads (NS-VQA's scene parser, when trained here)

    def settings(self) -> dict[str, Any]:
        return {"kind": self.kind, "split": self.split, "n_questions": self.n_questions, "scene_ckpt": self.scene_ckpt}

    def path(self, ctx: Context) -> Path:
        h = hashlib.sha1(json.dumps(self.settings(), sort_keys=True).encode()).hexdigest()[:8]
        return self.run.dir(ctx) / f"eval-{h}.json"


@dataclass
class Point:
    panel: str
    curve: str
    x: int | None  # None: every training question
    seed: int
    source: Run | Eval
    metric: str  # the key of the run's metrics (Run) or of the evaluation's JSON (Eval)
    scale: float = 1.0


@dataclass
class Context:
    root: Path
    data: str
    budget: str

    @property
    def ckpt_dir(self) -> Path:
        return self.root / "checkpoints" / self.data

    @property
    def sweeps(self) -> Path:
        return self.ckpt_dir / "sweeps"

    @property
    def dataset(self) -> Path:
        return self.root / "data" / self.data

    @property
    def logs(self) -> Path:
        return self.root / "outputs" / "tables" / "logs" / f"figure5_{self.data}"

    def resolve(self, ref: str) -> Path:
        return Path(ref.replace(ROOT_CKPT, str(self.ckpt_dir)))


def _train_counts(ctx: Context) -> tuple[int, int]:
    """(training questions, closed ones) of the dataset."""
    from nsman.data.holistic import CLOSED_TASKS
    from nsman.scene.dataset import load_questions

    recs = load_questions(ctx.dataset, "train")
    return len(recs), sum(r["task"] in CLOSED_TASKS for r in recs)


def left_points(ctx: Context, spec: dict, opts: Options, notes: list[str]) -> list[Point]:
    b = spec["budgets"][ctx.budget]
    out = []
    for label, curve in spec["curves"].items():
        if opts.curves and label not in opts.curves:
            continue
        missing = missing_text_model(curve)
        if missing:
            notes.append(f"{label}: not run, {missing}")
            continue
        for n in opts.points or b["points"]:
            for s in opts.seeds or b["seeds"]:
                r = Run(spec["stage"], tuple(sorted([f"data={ctx.data}", f"seed={s}", f"{spec['x']}={n}", *curve,
                                                     *b.get("overrides", [])])),
                        what=f"{label} tagger, {n} tagged questions, seed {s}")
                for split in ("val", "gen_test"):
                    out.append(Point("left", f"{label} ({split})", n, s, r, f"{split}/f1", 100.0))
    return out


def missing_text_model(curve: list[str]) -> str | None:
    """Why a transformer tagger curve cannot run offline (its weights are not here), or None."""
    values = dict(o.split("=", 1) for o in curve)
    if values.get("model.arch", "transformer") != "transformer":
        return None
    name = values.get("model.text_model", "minilm")
    from nsman.models.components.text_models import MINILM, TextModelError, model_path

    try:
        path = model_path(name)
    except TextModelError as e:
        return str(e)
    if name == MINILM:
        return None
    if Path(path).is_dir():
        have = {p.name for p in Path(path).iterdir()}
        need = [f for f in ("config.json",) if f not in have]
        weights = have & {"model.safetensors", "pytorch_model.bin"}
        if need or not weights:
            return f"model.text_model={name}: the directory {path} lacks {', '.join(need + ([] if weights else ['model.safetensors or pytorch_model.bin']))}"
        return None
    try:
        from huggingface_hub import try_to_load_from_cache
    except ImportError:
        return f"model.text_model={name}: huggingface_hub is not installed"
    found = {f: try_to_load_from_cache(name, f) for f in ("config.json", "model.safetensors", "pytorch_model.bin")}
    ok = isinstance(found["config.json"], str) and any(isinstance(found[f], str) for f in ("model.safetensors", "pytorch_model.bin"))
    if ok:
        return None
    return (f"model.text_model={name}: its weights are not in the local Hugging Face cache "
            f"($HF_HUB_CACHE, default ~/.cache/huggingface/hub: models--{name.replace('/', '--')} with config.json, "
            "model.safetensors or pytorch_model.bin and the tokenizer files); nothing is downloaded here")


def _parser_run(ctx: Context, spec: dict, b: dict, n: int, s: int) -> Run:
    return Run("parser", tuple(sorted([f"data={ctx.data}", f"seed={s}", f"datamodule.n_samples={n}",
                                       *spec.get("parser", []), *b.get("parser", [])])),
               what=f"parser, {n} programs, seed {s}")


def _nsman_chain(ctx: Context, parser: Run, m: int | None, s: int, extra: list[str], what: str) -> Run:
    return Run("reinforce", tuple(sorted([f"data={ctx.data}", f"seed={s}", f"datamodule.n_samples={_null(m)}",
                                          f"model.parser_ckpt={parser.ckpt_ref()}",
                                          f"model.tagger_ckpt={ROOT_CKPT}/tagger.ckpt",
                                          f"model.grounders_ckpt={ROOT_CKPT}/grounders.ckpt", *extra])),
               deps=(parser,), what=what)


def _null(v: int | None) -> str:
    return "null" if v is None else str(v)


def _require_nsman_inputs(ctx: Context, panel: str) -> str | None:
    missing = [n for n in ("tagger", "grounders") if not (ctx.ckpt_dir / f"{n}.ckpt").is_file()]
    if not missing:
        return None
    return (f"no {', '.join(str(ctx.ckpt_dir / f'{n}.ckpt') for n in missing)} (the {panel} panel's NS-MAN reuses them): "
            f"train them first, e.g. python scripts/demo.py --data {ctx.data} (or python train.py experiment=table2_nsman data={ctx.data})")


def middle_points(ctx: Context, spec: dict, opts: Options, notes: list[str]) -> list[Point]:
    b = spec["budgets"][ctx.budget]
    why = _require_nsman_inputs(ctx, "middle")
    if why:
        raise MissingInput(why)
    out = []
    for m in b["curves"]:
        label = middle_label(m)
        if opts.curves and label not in opts.curves:
            continue
        for n in opts.points or b["points"]:
            for s in opts.seeds or b["seeds"]:
                parser = _parser_run(ctx, spec, b, n, s)
                rl = _nsman_chain(ctx, parser, m, s, [*spec.get("reinforce", []), *b.get("reinforce", [])],
                                  f"REINFORCE, {n} programs + {'all' if m is None else m} QA pairs, seed {s}")
                out.append(Point("middle", label, n, s, Eval(rl, "nsman", n_questions=b.get("eval_questions")), "overall"))
    return out


def right_points(ctx: Context, spec: dict, opts: Options, notes: list[str]) -> list[Point]:
    b = spec["budgets"][ctx.budget]
    n_all, n_closed = _train_counts(ctx)
    programs, extra = int(b["programs"]), b.get("overrides") or {}
    eq = b.get("eval_questions")
    scene: str | Run | None = None
    out = []
    for label, model in spec["models"].items():
        if opts.curves and label not in opts.curves:
            continue
        if model == "nsman":
            why = _require_nsman_inputs(ctx, "right")
            if why:
                notes.append(f"{label}: not run, {why}")
                continue
        avail = n_closed if model in HOLISTIC else n_all
        seen: set[int] = set()
        for m in opts.points or b["points"]:
            m = None if m is not None and int(m) >= avail else m  # every pair there is: the "all" run
            x = avail if m is None else int(m)
            if x in seen:
                continue
            seen.add(x)
            for s in opts.seeds or b["seeds"]:
                what = f"{label}, {'all' if m is None else m} QA pairs, seed {s}"
                if model == "nsman":
                    parser = _parser_run(ctx, spec, {"parser": []}, programs, s)
                    rl = _nsman_chain(ctx, parser, m, s, list(extra.get("reinforce", [])), what)
                    ev = Eval(rl, "nsman", n_questions=eq)
                elif model == "nsvqa":
                    if scene is None:
                        scene = _nsvqa_scene(ctx)
                    p = Run("nsvqa_parser", tuple(sorted([f"data={ctx.data}", f"seed={s}", f"datamodule.n_samples={programs}",
                                                          *extra.get("nsvqa_parser", [])])),
                            what=f"NS-VQA parser, {programs} programs, seed {s}")
                    rl = Run("nsvqa_reinforce", tuple(sorted([f"data={ctx.data}", f"seed={s}", f"datamodule.n_samples={_null(m)}",
                                                              f"model.parser_ckpt={p.ckpt_ref()}",
                                                              *extra.get("nsvqa_reinforce", [])])), deps=(p,), what=what)
                    ref = scene.ckpt_ref() if isinstance(scene, Run) else scene
                    ev = Eval(rl, "nsvqa", n_questions=eq, scene_ckpt=ref, needs=(scene,) if isinstance(scene, Run) else ())
                elif model in HOLISTIC:
                    r = Run(model, tuple(sorted([f"data={ctx.data}", f"seed={s}", f"datamodule.n_questions={_null(m)}",
                                                 *extra.get(model, [])])), what=what)
                    ev = Eval(r, model, n_questions=eq)
                else:
                    raise ConfigError(f"configs/experiment/figure5_right.yaml: figure5.models.{label}: unknown model "
                                      f"{model!r} (nsman, nsvqa, {', '.join(HOLISTIC)})")
                out.append(Point("right", label, x, s, ev, "overall_closed"))
    return out


def _nsvqa_scene(ctx: Context) -> str | Run:
    """NS-VQA's scene parser: ``checkpoints/<data>/nsvqa_scene.ckpt`` when it exists, else a sweep run."""
    if (ctx.ckpt_dir / "nsvqa_scene.ckpt").is_file():
        return f"{ROOT_CKPT}/nsvqa_scene.ckpt"
    return Run("nsvqa_scene", (f"data={ctx.data}", "seed=0"), what="NS-VQA scene parser, seed 0")


BUILDERS: dict[str, Callable[[Context, dict, Options, list[str]], list[Point]]] = {
    "left": left_points, "middle": middle_points, "right": right_points}


# ---------------------------------------------------------------------------------- run state
def fingerprint(path: Path) -> list[int] | None:
    try:
        st = path.stat()
    except FileNotFoundError:
        return None
    return [st.st_size, st.st_mtime_ns]


def dataset_id(ctx: Context) -> str | None:
    """The dataset's identity (:func:`nsman.world.dataset.dataset_id`): a run or evaluation of a dataset
    regenerated with other questions is redone, one of a byte-identical regeneration reused."""
    from nsman.world.dataset import dataset_id as identity

    return identity(ctx.dataset)


def _input_refs(run: Run) -> list[str]:
    return sorted(v for o in run.overrides for v in [o.split("=", 1)[1]] if v.startswith(ROOT_CKPT))


def inputs_of(run: Run, ctx: Context) -> dict[str, list[int] | None]:
    return {ref: fingerprint(ctx.resolve(ref)) for ref in _input_refs(run)}


def _env_overrides(run: Run, ctx: Context) -> list[str]:
    d = run.dir(ctx)
    return [f"paths.root_dir={ctx.root}", f"paths.ckpt_dir={d}", f"hydra.run.dir={d / 'run'}",
            "callbacks.progress=null", "callbacks.model_checkpoint=null"]


def compose_run(run: Run, ctx: Context):
    """The train config ``python train.py stage=<stage> <overrides>`` composes (for the settings check)."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.core.hydra_config import HydraConfig
    from omegaconf import open_dict

    overrides = [f"stage={run.stage}", *run.overrides, *_env_overrides(run, ctx)[:2]]
    GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(str(CONFIG_DIR), version_base="1.3"):
            cfg = compose("train", overrides=overrides, return_hydra_config=True)
    except Exception as e:
        raise ConfigError(f"figure=5: python train.py {' '.join(overrides)} does not compose: {e}") from None
    HydraConfig.instance().set_config(cfg)
    with open_dict(cfg):
        cfg.paths.output_dir = str(run.dir(ctx) / "run")
        del cfg["hydra"]
    return cfg


def current_settings(run: Run, ctx: Context) -> dict[str, Any]:
    """The settings a checkpoint must share to be reused (``train.py``'s COMPARED sections of the run's composed
    config, before the module adds anything at setup)."""
    from nsman.pipelines.train import COMPARED, saved_config

    resolved = saved_config(compose_run(run, ctx))
    return {k: resolved.get(k) for k in COMPARED}


def why_train(run: Run, ctx: Context, settings: dict[str, Any]) -> str | None:
    """Why the run must train (None: its checkpoint is there, from these settings and inputs)."""
    from nsman.pipelines.train import settings_changed

    d = run.dir(ctx)
    if not (d / f"{run.stage}.ckpt").is_file():
        return "not trained yet"
    try:
        info = json.loads((d / "run.json").read_text())
    except (OSError, ValueError):
        return "no run.json (an interrupted run)"
    if info.get("overrides") != list(run.overrides):
        return "run.json names other overrides"
    if info.get("checkpoint") != fingerprint(d / f"{run.stage}.ckpt"):
        return "the checkpoint changed after run.json was written"
    if info.get("dataset") != dataset_id(ctx):
        return f"the dataset changed ({ctx.dataset / 'manifest.json'})"
    if info.get("inputs") != inputs_of(run, ctx):
        return "an input checkpoint changed"
    changed = settings_changed(settings, info.get("settings") or {})
    if changed:
        return f"settings changed: {'; '.join(c[:80] for c in changed[:3])}{'; ...' if len(changed) > 3 else ''}"
    return None


def final_metrics(log: Path) -> dict[str, float]:
    """The ``final metrics: k=v, ...`` line train.py prints (the last one of the log)."""
    lines = [ln for ln in log.read_text(errors="replace").splitlines() if ln.startswith("final metrics:")]
    out: dict[str, float] = {}
    for item in (lines[-1][len("final metrics:"):].split(",") if lines else []):
        k, _, v = item.strip().partition("=")
        try:
            out[k] = float(v)
        except ValueError:
            continue
    return out


def record_run(run: Run, ctx: Context, log: Path, seconds: float, settings: dict[str, Any]) -> dict[str, Any]:
    """Write ``run.json`` beside the run's fresh checkpoint: overrides, the settings it was composed with, its
    input checkpoints, its final metrics, its time."""
    from nsman.scene.io import atomic_write_text

    d = run.dir(ctx)
    ckpt = d / f"{run.stage}.ckpt"
    if not ckpt.is_file():
        raise MissingInput(f"the run wrote no {ckpt}")
    info = {"stage": run.stage, "overrides": list(run.overrides), "what": run.what,
            "command": f"python train.py stage={run.stage} {' '.join(run.overrides)} paths.ckpt_dir={d}",
            "settings": settings, "checkpoint": fingerprint(ckpt), "dataset": dataset_id(ctx),
            "inputs": inputs_of(run, ctx), "metrics": final_metrics(log), "train_seconds": round(seconds, 1)}
    atomic_write_text(d / "run.json", json.dumps(info, indent=2, default=str) + "\n")
    return info


def eval_valid(ev: Eval, ctx: Context) -> dict | None:
    """The cached evaluation when it is of this very checkpoint with these settings, else None."""
    try:
        cached = json.loads(ev.path(ctx).read_text())
    except (OSError, ValueError):
        return None
    ok = (cached.get("settings") == ev.settings() and cached.get("dataset") == dataset_id(ctx)
          and cached.get("checkpoint") == fingerprint(ev.run.dir(ctx) / f"{ev.run.stage}.ckpt")
          and cached.get("inputs") == {k: fingerprint(ctx.resolve(k)) for k in _eval_refs(ev)})
    return cached if ok else None


def _eval_refs(ev: Eval) -> list[str]:
    refs = [f"{ROOT_CKPT}/tagger.ckpt", f"{ROOT_CKPT}/grounders.ckpt"] if ev.kind == "nsman" else []
    return refs + ([ev.scene_ckpt] if ev.scene_ckpt else [])


# ---------------------------------------------------------------------------------- evaluation (a subprocess)
def eval_overrides(ev: Eval, ctx: Context) -> list[str]:
    ck = ev.run.ckpt_ref()
    out = [f"data={ctx.data}", f"split={ev.split}", "task=vqa", f"paths.root_dir={ctx.root}",
           f"paths.output_dir={ev.run.dir(ctx) / 'eval'}"]
    if ev.n_questions:
        out.append(f"task.n_questions={ev.n_questions}")
    if ev.kind == "nsman":
        out += [f"task.parser_ckpt={ck}", f"task.tagger_ckpt={ROOT_CKPT}/tagger.ckpt",
                f"task.grounders_ckpt={ROOT_CKPT}/grounders.ckpt"]
    elif ev.kind == "nsvqa":
        out += ["model=nsvqa_reinforce", f"task.model_ckpt={ck}", f"task.scene_ckpt={ev.scene_ckpt}"]
    else:
        out += [f"model={ev.kind}", f"task.model_ckpt={ck}"]
    return out


def evaluate(spec: dict[str, Any]) -> dict[str, Any]:
    """Score one run's checkpoint with ``eval.py task=vqa``'s code (:func:`nsman.eval.vqa.run`, which dispatches
    a baseline's ``model=``) and write the numbers to ``spec["out"]``: Overall, Overall over the closed
    questions, Table 2, the number of questions."""
    import torch
    from hydra import compose, initialize_config_dir
    from hydra.core.hydra_config import HydraConfig
    from omegaconf import open_dict

    from nsman.eval.question_types import column_of
    from nsman.eval.vqa import run as run_vqa
    from nsman.scene.dataset import load_questions
    from nsman.scene.io import atomic_write_text

    torch.set_num_threads(1)
    with initialize_config_dir(str(CONFIG_DIR), version_base="1.3"):
        cfg = compose("eval", overrides=spec["overrides"], return_hydra_config=True)
    HydraConfig.instance().set_config(cfg)
    with open_dict(cfg):
        del cfg["hydra"]
    t0 = time.perf_counter()
    out = run_vqa(cfg)
    seconds = time.perf_counter() - t0
    table2 = out["table2"] if "table2" in out else out["rows"][0]["table2"]
    records = load_questions(cfg.paths.dataset_dir, cfg.split)[: cfg.task.n_questions or None]
    counts: dict[str, int] = {}
    for r in records:
        counts[column_of(r["task"])] = counts.get(column_of(r["task"]), 0) + 1
    closed = [(c, k) for c, k in counts.items() if c != "REF" and k]
    num = [(table2.get(c), k) for c, k in closed]
    overall_closed = (sum(v * k for v, k in num) / sum(k for _, k in num)
                      if num and all(v is not None and not math.isnan(v) for v, _ in num) else None)
    res = {"settings": spec["settings"], "checkpoint": spec["checkpoint"], "dataset": spec.get("dataset"), "inputs": spec["inputs"],
           "overrides": spec["overrides"], "overall": _clean(table2.get("Overall")), "overall_closed": overall_closed,
           "table2": {k: _clean(v) for k, v in table2.items()}, "n": len(records), "eval_seconds": round(seconds, 1)}
    atomic_write_text(spec["out"], json.dumps(res, indent=2) + "\n")
    return res


def _clean(v):
    return None if v is None or (isinstance(v, float) and math.isnan(v)) else v


# ---------------------------------------------------------------------------------- scheduling
@dataclass
class Job:
    key: str
    what: str
    argv: list[str]
    log: Path
    deps: list[str] = field(default_factory=list)
    finish: Callable[[float], str] | None = None  # after success: the summary of the line printed


def _jobs(points: list[Point], ctx: Context, opts: Options) -> tuple[list[Job], list[str]]:
    """The jobs to run (trainings and evaluations, in dependency order) and one line per cached run."""
    runs: dict[str, Run] = {}
    evals: dict[str, Eval] = {}

    def add(r: Run):
        for d in r.deps:
            add(d)
        runs.setdefault(r.key, r)

    for p in points:
        if isinstance(p.source, Eval):
            for r in (p.source.run, *p.source.needs):
                add(r)
            evals.setdefault(str(p.source.path(ctx)), p.source)
        else:
            add(p.source)
    todo: dict[str, str] = {}
    settings: dict[str, dict] = {}
    cached: list[str] = []
    for key, r in runs.items():  # deps first (add() inserts them first)
        settings[key] = current_settings(r, ctx)
        why = "retrain=true" if opts.retrain else ("it reads a run trained now" if any(d.key in todo for d in r.deps)
                                                   else why_train(r, ctx, settings[key]))
        if why:
            todo[key] = why
        else:
            cached.append(f"cached: {r.what} ({r.key})")
    py = [sys.executable]
    jobs: list[Job] = []
    for key, why in todo.items():
        r = runs[key]
        log = ctx.logs / f"{key}.log"

        def finish(seconds: float, r=r, log=log) -> str:
            m = record_run(r, ctx, log, seconds, settings[r.key])["metrics"]
            shown = {k: v for k, v in m.items() if k.endswith(("/f1", "/acc"))}
            return ", ".join(f"{k}={v:.3f}" for k, v in sorted(shown.items()))

        jobs.append(Job(key, f"train {r.what} [{why}]", py + ["train.py", f"stage={r.stage}", *r.overrides,
                                                              *_env_overrides(r, ctx)],
                        log, [d.key for d in r.deps if d.key in todo], finish))
    for path, ev in evals.items():
        if not any(r.key in todo for r in (ev.run, *ev.needs)) and eval_valid(ev, ctx) is not None:
            cached.append(f"cached: evaluation of {ev.run.what} ({Path(path).relative_to(ctx.root)})")
            continue
        deps = [d.key for d in (ev.run, *ev.needs) if d.key in todo]
        key = f"{ev.run.key}-{Path(path).stem}"

        def finish_eval(seconds: float, path=path) -> str:
            got = json.loads(Path(path).read_text())
            return f"Overall {_fmt(got['overall'])}, closed {_fmt(got['overall_closed'])} on {got['n']} questions"

        jobs.append(Job(key, f"evaluate {ev.run.what} on {ev.split}", py + ["-m", "nsman.pipelines.figure5", "--evaluate",
                                                                            json.dumps({"out": path})],
                        ctx.logs / f"{key}.log", deps, finish_eval))
    return jobs, cached


def _eval_spec(job: Job, evals: dict[str, Eval], ctx: Context) -> None:
    """Fill an evaluation job's spec just before it starts (the checkpoint it reads exists only then)."""
    spec = json.loads(job.argv[-1])
    ev = evals[spec["out"]]
    spec.update({"settings": ev.settings(), "checkpoint": fingerprint(ev.run.dir(ctx) / f"{ev.run.stage}.ckpt"),
                 "dataset": dataset_id(ctx),
                 "inputs": {k: fingerprint(ctx.resolve(k)) for k in _eval_refs(ev)},
                 "overrides": eval_overrides(ev, ctx)})
    job.argv[-1] = json.dumps(spec)


def run_jobs(jobs: list[Job], n_jobs: int, before: Callable[[Job], None] | None = None,
             t_start: float | None = None) -> dict[str, str]:
    """Run the jobs, up to ``n_jobs`` side by side, each after its deps; a failed job's dependents are skipped.
    Returns {key: why} of the jobs that failed or were skipped. One line is printed per job."""
    t0 = time.perf_counter() if t_start is None else t_start
    pending = list(jobs)
    running: dict[str, tuple[subprocess.Popen, float, Job, Any]] = {}
    done: set[str] = set()
    failed: dict[str, str] = {}
    env = {**os.environ, "PYTHONHASHSEED": "0", "PYTHONUNBUFFERED": "1", "HF_HUB_OFFLINE": os.environ.get("HF_HUB_OFFLINE", "1")}
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *([env["PYTHONPATH"]] if env.get("PYTHONPATH") else [])])
    while pending or running:
        for job in list(pending):
            bad = [d for d in job.deps if d in failed]
            if bad:
                pending.remove(job)
                failed[job.key] = f"skipped: {bad[0]} failed"
                print(f"[{time.perf_counter() - t0:6.0f} s] {job.what}: skipped ({bad[0]} failed)", flush=True)
                continue
            if len(running) >= n_jobs or any(d not in done for d in job.deps):
                continue
            pending.remove(job)
            if before:
                before(job)
            job.log.parent.mkdir(parents=True, exist_ok=True)
            f = open(job.log, "w")  # noqa: SIM115 - closed when the process ends
            f.write("$ " + " ".join(job.argv[1:]) + "\n\n")
            f.flush()
            proc = subprocess.Popen(["nice", "-n", "10", *job.argv], cwd=ROOT, env=env, stdout=f, stderr=subprocess.STDOUT)
            running[job.key] = (proc, time.perf_counter(), job, f)
        if not running:
            if pending:  # unreachable deps (a cycle): nothing can start
                for job in pending:
                    failed[job.key] = "skipped: its dependencies never ran"
                break
            continue
        time.sleep(0.5)
        for key, (proc, t1, job, f) in list(running.items()):
            rc = proc.poll()
            if rc is None:
                continue
            f.close()
            del running[key]
            dt = time.perf_counter() - t1
            summary = ""
            if rc == 0 and job.finish:
                try:
                    summary = job.finish(dt)
                except Exception as e:  # noqa: BLE001 - a run that wrote no usable output counts as failed
                    rc, summary = -1, f"{type(e).__name__}: {e}"
            if rc == 0:
                done.add(key)
                print(f"[{time.perf_counter() - t0:6.0f} s] {job.what}: {dt:.0f} s" + (f"; {summary}" if summary else ""),
                      flush=True)
            else:
                failed[key] = f"exit {rc} after {dt:.0f} s (log {job.log}): {summary or _error_line(job.log)}"
                print(f"[{time.perf_counter() - t0:6.0f} s] {job.what}: FAILED, {failed[key]}", flush=True)
    return failed


def _error_line(log: Path) -> str:
    """The line of a failed run's log that says why: its last ``error:`` / ``...Error`` line, else its last line."""
    lines = [ln.strip() for ln in log.read_text(errors="replace").splitlines() if ln.strip()]
    why = [ln for ln in lines if ln.lower().startswith("error") or "Error:" in ln or "Error(" in ln]
    return (why or lines or ["(empty log)"])[-1][:300]


# ---------------------------------------------------------------------------------- aggregation and output
def point_value(p: Point, ctx: Context) -> float | None:
    if isinstance(p.source, Eval):
        got = eval_valid(p.source, ctx)
    else:
        d = p.source.dir(ctx)
        try:
            got = json.loads((d / "run.json").read_text())["metrics"]
        except (OSError, ValueError, KeyError):
            got = None
    v = None if got is None else got.get(p.metric)
    return None if v is None else float(v) * p.scale


def aggregate(points: list[dict]) -> dict[str, dict[str, list[dict]]]:
    """{panel: {curve: [{n, seeds, values, mean, std}, ...]}} from points {panel, curve, x, seed, value};
    std is the sample standard deviation over the seeds with a value (None for fewer than two); a point with no
    value at any seed has mean None and lists the seeds it misses."""
    out: dict[str, dict[str, dict[Any, dict]]] = {}
    for p in points:
        cell = out.setdefault(p["panel"], {}).setdefault(p["curve"], {}).setdefault(
            p["x"], {"n": p["x"], "seeds": [], "values": [], "missing_seeds": []})
        if p["value"] is None:
            cell["missing_seeds"].append(p["seed"])
        else:
            cell["seeds"].append(p["seed"])
            cell["values"].append(p["value"])
    res: dict[str, dict[str, list[dict]]] = {}
    for panel, curves in out.items():
        res[panel] = {}
        for curve, cells in curves.items():
            rows = []
            for x in sorted(cells, key=lambda v: (v is None, v or 0)):
                c = cells[x]
                vals = c["values"]
                c["mean"] = statistics.fmean(vals) if vals else None
                c["std"] = statistics.stdev(vals) if len(vals) > 1 else None
                rows.append(c)
            res[panel][curve] = rows
    return res


PANEL_TEXT = {
    "left": ("tagged training questions", "entity F1 (%)", "concept tagger F1 vs tagged questions"),
    "middle": ("supervised programs", "VQA accuracy, val Overall (%)", "VQA accuracy vs programs"),
    "right": ("training question-answer pairs", "VQA accuracy, val closed (%)", "VQA accuracy vs QA pairs"),
}


def _fmt(v) -> str:
    return "-" if v is None else f"{v:.1f}"


def markdown(table: dict, data: str, budget: str, notes: dict[str, list[str]]) -> str:
    lines = [f"## Fig. 5 on {data} (budget={budget}; mean ± sample std over seeds)", ""]
    for panel in PANELS:
        if panel not in table and not notes.get(panel):
            continue
        x_label, y_label, title = PANEL_TEXT[panel]
        lines += [f"### {panel}: {title}", "", f"| curve | {x_label} | seeds | mean {y_label} | std | per seed |",
                  "|---|---:|---|---:|---:|---|"]
        for curve, rows in (table.get(panel) or {}).items():
            for r in rows:
                per = ", ".join(f"{s}: {v:.1f}" for s, v in zip(r["seeds"], r["values"]))
                miss = f" (missing seeds {', '.join(map(str, r['missing_seeds']))})" if r["missing_seeds"] else ""
                lines.append(f"| {curve} | {r['n']:,} | {len(r['seeds'])} | {_fmt(r['mean'])} | {_fmt(r['std'])} | {per}{miss} |")
        lines += [""] + [f"- {n}" for n in notes.get(panel, [])] + ([""] if notes.get(panel) else [])
    return "\n".join(lines).rstrip() + "\n"


def _draw(ax, panel: str, curves: dict[str, list[dict]], notes: list[str]) -> None:
    """One panel: a line per curve with sample-std error bars; a tagger's val and gen_test share its colour
    (gen_test dashed); the notes (missing runs, skipped curves) in small print."""
    from matplotlib.ticker import NullFormatter, ScalarFormatter

    x_label, y_label, title = PANEL_TEXT[panel]
    bases = list(dict.fromkeys(c.rsplit(" (", 1)[0] for c in curves))
    markers = "osD^vPX"
    xs: set[int] = set()
    for curve, rows in curves.items():
        rows = [r for r in rows if r["mean"] is not None]
        if not rows:
            continue
        i = bases.index(curve.rsplit(" (", 1)[0])
        xs.update(r["n"] for r in rows)
        ax.errorbar([r["n"] for r in rows], [r["mean"] for r in rows], yerr=[r["std"] or 0.0 for r in rows],
                    color=f"C{i}", marker=markers[i % len(markers)], linestyle="--" if curve.endswith("(gen_test)") else "-",
                    capsize=3, markersize=4, label=curve)
    ax.set_xscale("log")
    if xs:
        ax.set_xticks(sorted(xs))
        ax.xaxis.set_major_formatter(ScalarFormatter())
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.tick_params(axis="x", labelsize=7)
    ax.set_xlabel(x_label)
    ax.set_ylabel(y_label)
    ax.set_title(title, fontsize=10)
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, loc="best")
    else:
        ax.text(0.5, 0.5, "no points yet", transform=ax.transAxes, ha="center", va="center", color="0.5")
    if notes:  # under the axes: the panel's caption (skipped curves, missing runs)
        ax.text(0.0, -0.2, "\n".join(_wrap(n, 95) for n in notes[:6]), transform=ax.transAxes, fontsize=5,
                va="top", ha="left", color="0.3")


def _wrap(text: str, width: int) -> str:
    import textwrap

    return "\n".join(textwrap.wrap(text, width)) or text


def plot(table: dict, notes: dict[str, list[str]], out_dir: Path, data: str, budget: str, panels: list[str]) -> list[Path]:
    """One PNG per panel and the panels side by side; returns the paths written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    caption = f"Fig. 5 on {data}, budget={budget}; error bars: sample std over seeds"
    for panel in panels:
        fig, ax = plt.subplots(figsize=(5, 4.6))
        _draw(ax, panel, table.get(panel) or {}, notes.get(panel, []))
        fig.suptitle(caption, fontsize=7)
        fig.tight_layout()
        path = out_dir / f"figure5_{panel}_{data}.png"
        fig.savefig(path, dpi=130)
        plt.close(fig)
        written.append(path)
    fig, axes = plt.subplots(1, len(panels), figsize=(5 * len(panels), 4.6), squeeze=False)
    for ax, panel in zip(axes[0], panels):
        _draw(ax, panel, table.get(panel) or {}, notes.get(panel, []))
    fig.suptitle(caption, fontsize=8)
    fig.tight_layout()
    path = out_dir / f"figure5_{data}.png"
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return [*written, path]


def write_outputs(points: list[dict], notes: dict[str, list[str]], root: Path, data: str, budget: str,
                  panels: list[str], extra: dict | None = None) -> dict:
    from nsman.scene.io import atomic_write_text

    table = aggregate(points)
    md = markdown(table, data, budget, notes)
    tables = root / "outputs" / "tables"
    tables.mkdir(parents=True, exist_ok=True)
    atomic_write_text(tables / f"figure5_{data}.md", md)
    atomic_write_text(tables / f"figure5_{data}.json", json.dumps(
        {"data": data, "budget": budget, "panels": table, "notes": notes, "points": points, **(extra or {})},
        indent=2, default=str) + "\n")
    figures = plot(table, notes, root / "outputs" / "figures", data, budget, panels)
    print("\n" + md)
    print("wrote " + ", ".join(str(p.relative_to(root)) for p in [tables / f"figure5_{data}.md", tables / f"figure5_{data}.json", *figures]))
    return table


# ---------------------------------------------------------------------------------- entry
def run(options: dict[str, str], root: Path | None = None) -> None:
    """``figure=5`` of scripts/reproduce.py: train / evaluate every missing point of the selected panels, then
    write the table and the figures (module docstring). ``root``: the folder holding ``data/``,
    ``checkpoints/`` and ``outputs/`` (default: the repository)."""
    opts = parse_options(options)
    ctx = Context(Path(root or ROOT).resolve(), opts.data, opts.budget)
    if not (ctx.dataset / "questions" / "train.jsonl").is_file():
        raise MissingInput(f"no dataset {ctx.dataset}; generate it first: python scripts/generate_data.py data={opts.data}")
    t0 = time.perf_counter()
    notes: dict[str, list[str]] = {p: [] for p in opts.panels}
    points: list[Point] = []
    for panel in opts.panels:
        points += BUILDERS[panel](ctx, panel_spec(panel), opts, notes[panel])
    failed: dict[str, str] = {}
    if opts.train:
        jobs, cached = _jobs(points, ctx, opts)
        n_train = sum(j.argv[1] == "train.py" for j in jobs)
        print(f"figure 5 ({', '.join(opts.panels)}; data={opts.data}, budget={opts.budget}): {len(points)} points, "
              f"{n_train} runs to train, {len(jobs) - n_train} to evaluate, {len(cached)} cached; "
              f"{opts.jobs} side by side; logs in {ctx.logs.relative_to(ctx.root)}/", flush=True)
        for line in cached:
            print(f"  {line}")
        evals = {str(p.source.path(ctx)): p.source for p in points if isinstance(p.source, Eval)}
        failed = run_jobs(jobs, opts.jobs, lambda j: _eval_spec(j, evals, ctx) if "--evaluate" in j.argv else None, t0)
    rows = []
    for p in points:
        v = point_value(p, ctx)
        rows.append({"panel": p.panel, "curve": p.curve, "x": p.x, "seed": p.seed, "value": v,
                     "run": p.source.run.key if isinstance(p.source, Eval) else p.source.key})
    for panel in opts.panels:
        missing = sorted({f"{r['curve']} at {r['x']:,} (seed {r['seed']})" for r in rows if r["panel"] == panel and r["value"] is None})
        if missing:
            notes[panel].append(f"missing ({len(missing)}): " + "; ".join(missing[:8]) + ("; ..." if len(missing) > 8 else ""))
    previous = ctx.root / "outputs" / "tables" / f"figure5_{opts.data}.json"
    try:  # the panels not run now keep their points of the last call at this budget (one table, one figure)
        old = json.loads(previous.read_text())
    except (OSError, ValueError):
        old = {}
    if old.get("budget") == opts.budget:
        kept = [p for p in PANELS if p not in opts.panels and any(r.get("panel") == p for r in old.get("points", []))]
        rows += [r for r in old["points"] if r.get("panel") in kept]
        notes.update({p: [*old.get("notes", {}).get(p, []), "(points of an earlier call)"] for p in kept})
    drawn = [p for p in PANELS if p in opts.panels or any(r["panel"] == p for r in rows)]
    write_outputs(rows, notes, ctx.root, opts.data, opts.budget, drawn,
                  {"seconds": round(time.perf_counter() - t0, 1), "failed": failed})
    print(f"figure 5: {time.perf_counter() - t0:.0f} s")
    if failed:
        raise SystemExit(f"figure 5: {len(failed)} run(s) failed or were skipped (their points are missing; the lines "
                         f"above name each log): {', '.join(list(failed)[:6])}{', ...' if len(failed) > 6 else ''}")


def main(argv: list[str] | None = None) -> None:
    from nsman.checkpoint import exit_on_input_error

    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--evaluate"]:
        evaluate(json.loads(argv[1]))
        return
    with exit_on_input_error():
        opts: dict[str, str] = {}
        for a in argv:
            k, sep, v = a.partition("=")
            if not sep:
                raise ConfigError(f"figure=5: expected key=value, got {a!r}; allowed: {', '.join(ALLOWED)}")
            opts[k] = v
        opts.pop("figure", None)
        run(opts)


if __name__ == "__main__":
    main()
