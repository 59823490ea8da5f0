"""Wall time of the demo's curriculum at a bigger scale, from measured per-item rates:
``python scripts/scale_estimate.py [times=outputs/demo/times.json] [to=small,synhots]``.

Reads the wall time of every step of one ``python scripts/demo.py`` run (``times.json``, which the demo
writes beside its logs; or the demo's printed output, whose last table is the same), the dataset the run
was on (``data/<data>/meta.json`` and the question files: scenes and questions per split) and the target
presets (``configs/data/<name>.yaml``: scenes per split, questions per scene). Each step's time is scaled
by the count that drives it, with every stage's settings unchanged (epochs, 500 tagged questions, 300
programs, beam width):

===============  ================================================================================
step             scaled by
===============  ================================================================================
generate         all scenes (render + settle + questions per scene)
features         all scenes (segmentation + CNN crops per scene)
grounders        train + val scenes (30 epochs over train, validation each epoch)
tagger, parser   val + gen_test questions: the fit is fixed-size, the end-of-fit evaluation over the
                 splits grows (an upper bound: the fixed part is counted as growing too)
reinforce        train questions (3 epochs over every training question; its 500 val questions fixed)
eval <split>     that split's questions
manip pairs,     fixed: 50 + 20 robot scenes, the 150-instruction dev set on 5 scenes each
parser_manip,
eval freeform
===============  ================================================================================

Prints per step the measured time, the driver's ratio and the estimate, and two totals: every step one
after another (one job) and the critical path of the demo's step graph (enough parallel jobs). A step the
measured run skipped (0 s: its output existed) cannot be scaled and is named. Writes
``outputs/tables/scale_estimate_<from>.md`` and ``.json``. Linear scaling is a model, not a measurement:
data loading that stops fitting in memory, or evaluation batches, change it; a GPU's rate is not estimated
here (it has to be measured on one: ``trainer=gpu``).
"""

from __future__ import annotations

import importlib.util
import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from nsman.checkpoint import ConfigError, MissingInput, exit_on_input_error  # noqa: E402

SPLITS = ("train", "val", "gen_test")
FIXED = ("manip pairs", "parser_manip", "eval freeform", "eval holdout")
DRIVERS = {  # step -> (what scales it, which splits' scenes or questions)
    "generate": ("scenes", SPLITS),
    "features": ("scenes", SPLITS),
    "grounders": ("scenes", ("train", "val")),
    "tagger": ("questions", ("val", "gen_test")),
    "parser": ("questions", ("val", "gen_test")),
    "reinforce": ("questions", ("train",)),
    "eval val": ("questions", ("val",)),
    "eval gen_test": ("questions", ("gen_test",)),
}
DEFAULTS = {"times": "outputs/demo/times.json", "to": "small,synhots"}


def parse_args(argv: list[str]) -> dict[str, str]:
    out = dict(DEFAULTS)
    for a in argv:
        k, sep, v = a.partition("=")
        if not sep or k not in out:
            raise ConfigError(f"usage: python scripts/scale_estimate.py [times=outputs/demo/times.json] "
                              f"[to=small,synhots]; got {a!r}")
        out[k] = v
    return out


def read_times(path: Path) -> dict:
    """``{"data", "steps": {name: s}, "total"}`` from a demo's ``times.json`` or its printed output."""
    if not path.is_file():
        raise MissingInput(f"{path}: no such file (python scripts/demo.py writes outputs/demo[/seed<N>]/times.json)")
    text = path.read_text(errors="replace")
    if path.suffix == ".json":
        try:
            d = json.loads(text)
        except json.JSONDecodeError as e:
            raise MissingInput(f"{path}: not JSON ({e.msg} at line {e.lineno})") from None
        if not isinstance(d.get("steps"), dict) or not d.get("data"):
            raise MissingInput(f"{path}: expected the fields 'data' and 'steps' (a demo's times.json)")
        return d
    # the demo's stdout: "NS-MAN demo on data=<d>, ..." and its last table "## Wall time per step"
    m = re.search(r"NS-MAN demo on data=([\w-]+)", text)
    head, sep, rest = text.rpartition("## Wall time per step")
    rows = [ln for ln in rest.splitlines() if ln.startswith("|")]
    if not (m and sep and len(rows) >= 3):
        raise MissingInput(f"{path}: neither a times.json nor a finished demo's output (no 'NS-MAN demo on data=' "
                           "line or no 'Wall time per step' table)")
    names = [c.strip() for c in rows[0].strip("|").split("|")]
    vals = [float(c) for c in rows[2].strip("|").split("|")]
    steps = dict(zip(names, vals, strict=True))
    return {"data": m.group(1), "steps": {k: v for k, v in steps.items() if k != "total"}, "total": steps.get("total")}


def sizes_measured(data: str, root: Path = ROOT) -> dict[str, dict[str, int]]:
    """Scenes and questions per split of the generated ``data/<data>``."""
    ds = root / "data" / data
    meta = ds / "meta.json"
    if not meta.is_file():
        raise MissingInput(f"{meta}: missing; the times were measured on data={data}, which must be here to count "
                           f"its scenes and questions (python scripts/generate_data.py data={data})")
    splits = json.loads(meta.read_text()).get("splits") or {}
    out = {"scenes": {}, "questions": {}}
    for s in SPLITS:
        q = ds / "questions" / f"{s}.jsonl"
        if s not in splits or not q.is_file():
            raise MissingInput(f"{ds}: split {s!r} missing (meta.json splits or {q})")
        out["scenes"][s] = int(splits[s])
        with q.open() as f:
            out["questions"][s] = sum(1 for ln in f if ln.strip())
    return out


def sizes_target(name: str, measured: dict, measured_cfg: dict, root: Path = ROOT) -> dict[str, dict[str, int]]:
    """A preset's scenes per split, and questions at the measured dataset's questions per scene (scaled by
    the presets' ``per_scene`` ratio)."""
    cfg = load_preset(name, root)
    per = cfg.get("per_scene", measured_cfg.get("per_scene")) / measured_cfg.get("per_scene", 1)
    out = {"scenes": {}, "questions": {}}
    for s in SPLITS:
        n = int((cfg.get("splits") or {}).get(s, 0))
        out["scenes"][s] = n
        out["questions"][s] = round(n * per * measured["questions"][s] / max(1, measured["scenes"][s]))
    return out


def load_preset(name: str, root: Path = ROOT) -> dict:
    from omegaconf import OmegaConf

    p = root / "configs" / "data" / f"{name}.yaml"
    if not p.is_file():
        known = ", ".join(sorted(q.stem for q in (root / "configs" / "data").glob("*.yaml")))
        raise ConfigError(f"to={name}: no {p} (presets: {known})")
    return OmegaConf.to_container(OmegaConf.load(p), resolve=True)


def demo_deps() -> dict[str, list[str]]:
    """The demo's step graph (scripts/demo.py's steps), for the critical path."""
    spec = importlib.util.spec_from_file_location("demo_script", ROOT / "scripts" / "demo.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("demo_script", mod)
    spec.loader.exec_module(mod)
    return {s.name: list(s.deps) for s in mod.steps("mini", True)}


def critical_path(times: dict[str, float], deps: dict[str, list[str]]) -> float:
    done: dict[str, float] = {}

    def finish(n: str) -> float:
        if n not in done:
            done[n] = times.get(n, 0.0) + max((finish(d) for d in deps.get(n, []) if d in times), default=0.0)
        return done[n]

    return max((finish(n) for n in times), default=0.0)


def ratio(step: str, src: dict, dst: dict) -> float | None:
    if step in FIXED:
        return 1.0
    if step not in DRIVERS:
        return None
    kind, splits = DRIVERS[step]
    return sum(dst[kind][s] for s in splits) / max(1, sum(src[kind][s] for s in splits))


def fmt_s(s: float) -> str:
    return f"{s:.0f} s" if s < 120 else (f"{s / 60:.1f} min" if s < 3600 else f"{s / 3600:.1f} h")


def run(argv: list[str], root: Path = ROOT) -> dict:
    args = parse_args(argv)
    tpath = Path(args["times"]) if Path(args["times"]).is_absolute() else root / args["times"]
    t = read_times(tpath)
    data = t["data"]
    src = sizes_measured(data, root)
    src_cfg = load_preset(data, root)
    targets = [n for n in args["to"].split(",") if n.strip()]
    if not targets:
        raise ConfigError("to=: name at least one data preset, e.g. to=small,synhots")
    steps = {k: float(v) for k, v in t["steps"].items()}
    skipped = [k for k, v in steps.items() if v <= 0]
    unknown = [k for k in steps if ratio(k, src, src) is None]
    deps = demo_deps()
    result = {"measured": {"times": str(tpath.relative_to(root)) if tpath.is_relative_to(root) else str(tpath),
                           "data": data, "sizes": src, "steps": steps, "total": t.get("total"),
                           "sum": sum(steps.values()), "critical_path": critical_path(steps, deps)},
              "skipped": skipped, "unknown": unknown, "targets": {}}
    for name in targets:
        dst = sizes_target(name, src, src_cfg, root)
        est = {k: v * r for k, v in steps.items() if (r := ratio(k, src, dst)) is not None and v > 0}
        result["targets"][name] = {"sizes": dst, "ratios": {k: ratio(k, src, dst) for k in est},
                                   "steps": est, "sum": sum(est.values()), "critical_path": critical_path(est, deps)}
    md = markdown(result)
    print(md)
    out = root / "outputs" / "tables"
    out.mkdir(parents=True, exist_ok=True)
    (out / f"scale_estimate_{data}.md").write_text(md)
    (out / f"scale_estimate_{data}.json").write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {out / f'scale_estimate_{data}.md'} and .json")
    return result


def markdown(r: dict) -> str:
    m, targets = r["measured"], r["targets"]
    size = lambda z: (f"{z['scenes']['train']:,} + {z['scenes']['val']:,} + {z['scenes']['gen_test']:,} scenes, "  # noqa: E731
                      f"{sum(z['questions'].values()):,} questions")
    lines = [f"## Scale-up estimate from the demo on data={m['data']} ({m['times']})", "",
             f"Measured on data={m['data']}: {size(m['sizes'])}. Targets: "
             + "; ".join(f"{n}: {size(v['sizes'])}" for n, v in targets.items()) + ".", "",
             "| step | measured | " + " | ".join(f"x {n} | {n}" for n in targets) + " |",
             "|---|---:|" + "---:|---:|" * len(targets)]
    for k, v in m["steps"].items():
        cells = []
        for tv in targets.values():
            cells += ([f"{tv['ratios'][k]:.1f}", fmt_s(tv["steps"][k])] if k in tv["steps"] else ["-", "-"])
        lines.append(f"| {k} | {fmt_s(v) if v > 0 else 'skipped'} | " + " | ".join(cells) + " |")
    for label, key in (("one after another", "sum"), ("critical path (enough jobs)", "critical_path")):
        lines.append(f"| **{label}** | {fmt_s(m[key])} | "
                     + " | ".join(f" | {fmt_s(tv[key])}" for tv in targets.values()) + " |")
    if m.get("total"):
        lines += ["", f"The measured demo's own wall time: {fmt_s(m['total'])} (its steps side by side)."]
    if r["skipped"]:
        lines += ["", f"Skipped in the measured run (their output existed), so missing from the estimates: "
                      f"{', '.join(r['skipped'])}; measure them with a run that does them (python scripts/demo.py --force)."]
    if r["unknown"]:
        lines += ["", f"Steps with no scaling rule (left out): {', '.join(r['unknown'])}."]
    lines += ["", "Linear in the driving count per step (scripts/scale_estimate.py's docstring); every stage's "
                  "settings as in the demo. Not a GPU estimate."]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    with exit_on_input_error():
        run(sys.argv[1:] if argv is None else argv)


if __name__ == "__main__":
    main()
