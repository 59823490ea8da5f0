"""The main job, at mini scale: ``make demo`` = ``python scripts/demo.py [--force] [--jobs 2] [--no-gen-test] [--seed N]``.

Generate the mini dataset (the generator resumes: existing scenes are kept), extract the scene
encoder's features, train every curriculum stage (grounders, tagger from 500 tagged questions + 100 robot instructions,
parser from 300 programs, REINFORCE on question-answer pairs), evaluate the whole model, and print
the Table-2 row and one question's full trace (question, tags, program, every step).

Each step runs the entry point a user runs (``python scripts/generate_data.py``, ``python train.py
stage=...``, ``python eval.py ...``) as a subprocess, with its log in ``outputs/demo/<step>.log``.
A step whose output already exists is skipped unless ``--force`` (every step) or ``--rerun STEP``
(that step and every step after it). Independent steps run side by
side (``--jobs``, default 2: the tagger trains, once the manipulation pairs are written, while features
are extracted and the grounders and the parser train). A failed step stops the demo with its log's tail and the command to rerun it.

``--seed N`` trains every stage with ``seed=N`` into a checkpoint folder of its own,
``checkpoints/<data>/seed<N>/`` (seed 0, the default, is ``checkpoints/<data>/`` itself), with its logs in
``outputs/demo/seed<N>/``; the dataset is the same for every seed. Each evaluation also writes its numbers to
``outputs/demo[/seed<N>]/eval_<split>.json`` and the steps' wall times to ``times.json`` there;
``python scripts/seed_summary.py`` prints the mean and spread over the seeds found there, and
``python scripts/scale_estimate.py`` projects the wall times to a bigger ``data=``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_VERBOSITY", "error")  # no weight-loading reports between the tables
os.environ.setdefault("HF_HUB_DISABLE_PROGRESS_BARS", "1")

from nsman.checkpoint import ConfigError, exit_on_input_error  # noqa: E402

DATA = "mini"
ENCODER = "efficientnet_lite0"
SEGMENTATION = "depth"
SPLITS = ("train", "val", "gen_test")
HOLDOUT = "nsman/questions/freeform/holdout.jsonl"  # the free-form hold-out set (docs/freeform.md)


@dataclass
class Step:
    name: str
    argv: list[str]
    outputs: list[Path]  # the step is done when all exist (and ``incomplete`` finds nothing missing)
    deps: list[str] = field(default_factory=list)
    show: bool = False  # print the step's stdout tables
    incomplete: Callable[[], str | None] | None = None  # why existing outputs are not the whole result

    def missing(self) -> str | None:
        """None when the step's outputs are complete, else what is missing."""
        absent = [p for p in self.outputs if not p.exists()]
        if absent:
            return f"{absent[0]} does not exist"
        return self.incomplete() if self.incomplete else None


def dataset_incomplete(ds: Path) -> str | None:
    """What a generated dataset lacks: a split whose scene folders differ from meta.json's count (a deleted
    scene folder), read as :func:`nsman.scene.dataset.scene_dirs` reads it; None when complete."""
    from nsman.checkpoint import InputError
    from nsman.scene.dataset import load_meta, scene_dirs

    try:
        meta = load_meta(ds)
        for split in meta.get("splits") or {}:
            scene_dirs(ds, split, must_exist=False, meta=meta)
    except InputError as e:
        return str(e)
    return None


def ckpt_dir(data: str, seed: int = 0) -> Path:
    """Where a seed's checkpoints go: ``checkpoints/<data>/`` for seed 0, ``checkpoints/<data>/seed<N>/`` else."""
    return ROOT / "checkpoints" / data / (f"seed{seed}" if seed else "")


def out_dir(seed: int = 0) -> Path:
    """A seed's logs and evaluation numbers: ``outputs/demo/`` for seed 0, ``outputs/demo/seed<N>/`` else."""
    return ROOT / "outputs" / "demo" / (f"seed{seed}" if seed else "")


def steps(data: str, gen_test: bool, seed: int = 0) -> list[Step]:
    ds, ck = ROOT / "data" / data, ckpt_dir(data, seed)
    py = [sys.executable]
    feats = [ds / "features" / f"{ENCODER}-{SEGMENTATION}" / f"{s}.pt" for s in SPLITS]
    # every training / evaluation step: the seed and its checkpoint folder (seed 0: the defaults)
    seeded = [f"seed={seed}", f"paths.ckpt_dir={ck}"] if seed else []
    quiet = ["callbacks.progress=null", *seeded]
    res = out_dir(seed)
    out = [
        Step("generate", py + ["scripts/generate_data.py", f"data={data}"],
             [ds / "meta.json"] + [ds / "questions" / f"{s}.jsonl" for s in SPLITS],
             incomplete=lambda: dataset_incomplete(ds)),
        Step("features", py + ["scripts/extract_features.py", f"data={data}", f"encoder={ENCODER}",
                               f"segmentation={SEGMENTATION}", "progress=false"], feats, ["generate"]),
        Step("tagger", py + ["train.py", "stage=tagger", f"data={data}", "datamodule.n_samples=500"] + quiet,
             [ck / "tagger.ckpt"], ["generate", "manip pairs"]),  # it also learns from 100 of the pairs
        Step("grounders", py + ["train.py", "stage=grounders", f"data={data}", f"datamodule.encoder={ENCODER}",
                                f"datamodule.segmentation={SEGMENTATION}"] + quiet, [ck / "grounders.ckpt"], ["features"]),
        Step("parser", py + ["train.py", "stage=parser", f"data={data}", "datamodule.n_samples=300"] + quiet,
             [ck / "parser.ckpt"], ["generate"]),
        Step("reinforce", py + ["train.py", "stage=reinforce", f"data={data}"] + quiet, [ck / "reinforce.ckpt"],
             ["tagger", "grounders", "parser"]),
        Step("eval val", py + ["eval.py", f"data={data}", "split=val", *seeded, f"task.out_json={res / 'eval_val.json'}"],
             [], ["reinforce"], show=True),
    ]
    if gen_test:
        out.append(Step("eval gen_test", py + ["eval.py", f"data={data}", "split=gen_test", *seeded,
                                               f"task.out_json={res / 'eval_gen_test.json'}"], [], ["reinforce"], show=True))
    # the manipulation fine-tune (docs/robot.md) and the hand-written free-form dev set (docs/freeform.md),
    # which covers pick_and_place and sort: its parser is parser_manip.ckpt, the robot's
    manip = ds / "manip"
    out += [
        Step("manip pairs", py + ["scripts/manip_pairs.py", f"data={data}"],
             [manip / "train.jsonl", manip / "held_out.jsonl"], ["generate"]),
        Step("parser_manip", py + ["train.py", "stage=parser_manip", f"data={data}"] + quiet,
             [ck / "parser_manip.ckpt"], ["manip pairs", "reinforce"]),
        Step("eval freeform", py + ["eval.py", "task=freeform", f"data={data}", *seeded,
                                    f"task.out_json={res / 'eval_freeform.json'}"], [], ["parser_manip"], show=True),
        # the hold-out set: written by someone who had not seen the templates or the dev set; never tuned on
        Step("eval holdout", py + ["eval.py", "task=freeform", f"data={data}", *seeded, f"task.dev_set={HOLDOUT}",
                                   f"task.out_json={res / 'eval_holdout.json'}"], [], ["parser_manip"], show=True),
    ]
    return out


def _tables(text: str) -> str:
    """The Markdown an eval prints (from its first heading on), without library noise."""
    lines = text.splitlines()
    start = next((i for i, ln in enumerate(lines) if ln.startswith("## ")), len(lines))
    keep = [ln for ln in lines[start:] if ln.startswith(("#", "|", "full pipeline", "exact")) or not ln.strip()]
    return "\n".join(keep).strip()


def downstream(todo: list[Step], names: list[str]) -> set[str]:
    """The named steps and every step that depends on them, transitively."""
    known = {s.name.split()[0] for s in todo} | {s.name for s in todo}
    bad = [n for n in names if n not in known]
    if bad:
        raise ConfigError(f"demo: --rerun: unknown step(s) {', '.join(bad)}; steps: {', '.join(s.name for s in todo)}")
    out = {s.name for s in todo if s.name in names or s.name.split()[0] in names}
    changed = True
    while changed:
        changed = False
        for s in todo:
            if s.name not in out and any(d in out for d in s.deps):
                out.add(s.name)
                changed = True
    return out


def run_steps(todo: list[Step], jobs: int, force: bool | set[str], log_dir: Path) -> dict[str, float]:
    log_dir.mkdir(parents=True, exist_ok=True)
    done: dict[str, float] = {}
    pending = list(todo)
    running: dict[str, tuple[subprocess.Popen, float, Path, Step]] = {}
    env = {**os.environ, "HF_HUB_OFFLINE": os.environ.get("HF_HUB_OFFLINE", "1"), "PYTHONUNBUFFERED": "1"}
    env.setdefault("MUJOCO_GL", "egl")
    t_all = time.perf_counter()

    def stamp() -> str:
        return f"[{time.perf_counter() - t_all:6.0f} s]"

    def start(s: Step) -> None:
        """Skip ``s`` when its outputs exist (and it is not forced), else launch it; a skip counts as done."""
        forced = force if isinstance(force, bool) else s.name in force
        why = s.missing() if s.outputs else "no outputs"
        if why is None and not forced:
            print(f"{stamp()} {s.name}: skipped (exists: {s.outputs[0].relative_to(ROOT)}"
                  f"{' ...' if len(s.outputs) > 1 else ''}; --force reruns it)", flush=True)
            done[s.name] = 0.0
            return
        if s.outputs and all(p.exists() for p in s.outputs) and why and not forced:
            print(f"{stamp()} {s.name}: outputs incomplete ({why}); rerunning", flush=True)
        log = log_dir / f"{s.name.replace(' ', '_')}.log"
        print(f"{stamp()} {s.name}: {' '.join(Path(a).name if i == 0 else a for i, a in enumerate(s.argv))}"
              f"  (log {log.relative_to(ROOT)})", flush=True)
        f = open(log, "w")  # noqa: SIM115 - closed when the process ends
        proc = subprocess.Popen(s.argv, cwd=ROOT, env=env, stdout=f, stderr=subprocess.STDOUT)
        running[s.name] = (proc, time.perf_counter(), log, s)

    def start_ready() -> None:
        """Start every step whose dependencies are done, up to ``jobs`` at once; a skipped step can free its
        dependants, so scan again until nothing more starts."""
        while True:
            ready = [s for s in pending if all(d in done for d in s.deps)]
            if not ready or len(running) >= jobs:
                return
            s = ready[0]
            pending.remove(s)
            start(s)

    def finish(name: str, rc: int, t0: float, log: Path, s: Step) -> None:
        dt = time.perf_counter() - t0
        del running[name]
        text = log.read_text(errors="replace")
        if rc != 0:
            for other, *_ in running.values():
                other.terminate()
            tail = "\n".join(text.splitlines()[-25:])
            raise SystemExit(f"\ndemo: step '{name}' failed (exit {rc}) after {dt:.0f} s; last lines of {log}:\n{tail}\n\n"
                             f"rerun it alone: {' '.join(s.argv)}")
        done[name] = dt
        summary = [ln for ln in text.splitlines() if ln.startswith(("final metrics", "REINFORCE:", "done:"))]
        print(f"{stamp()} {name}: done in {dt:.0f} s" + ("".join(f"\n    {ln}" for ln in summary[-3:]) if summary else ""),
              flush=True)
        if s.show:
            print("\n" + _tables(text) + "\n", flush=True)

    while pending or running:
        start_ready()
        if not running and pending:
            missing = {d for s in pending for d in s.deps if d not in done}
            raise SystemExit(f"demo: cannot schedule {', '.join(s.name for s in pending)} (waiting on {missing})")
        time.sleep(0.5)
        for name, (proc, t0, log, s) in list(running.items()):
            rc = proc.poll()
            if rc is not None:
                finish(name, rc, t0, log, s)
    return done


def write_times(path: Path, times: dict[str, float], total: float, data: str, seed: int, jobs: int) -> None:
    """The wall time of every step (0 = skipped) and the whole demo, for ``scripts/scale_estimate.py``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"data": data, "seed": seed, "jobs": jobs,
                                "steps": {k: round(v, 1) for k, v in times.items()}, "total": round(total, 1)},
                               indent=2) + "\n")


def show_trace(data: str, seed: int = 0) -> None:
    """One val question through the whole model: question, tags, program, every step, answer."""
    import torch

    torch.set_num_threads(1)
    from nsman.eval.vqa import eval_beam, neural_model
    from nsman.models.nsman import NSMAN
    from nsman.models.parser import Parser
    from nsman.scene.dataset import load_questions, load_scenes

    ds, ck = ROOT / "data" / data, ckpt_dir(data, seed)
    # the grounders on the features they were trained on, eval's beam: the model eval.py scores
    model, feats_name = neural_model(ck / "grounders.ckpt", ds, "val", data,
                                     lambda: Parser.from_checkpoints(ck / "tagger.ckpt", ck / "reinforce.ckpt"),
                                     n_best=eval_beam())
    feats = model.features
    records = load_questions(ds, "val")
    rec = next((r for r in records if r["task"] == "ref" and r["scene_id"] in feats), records[0])
    result = model.answer(feats[rec["scene_id"]], rec["question"])
    # name the (matched) objects by their ground-truth instance in the trace
    result.scene = load_scenes(ds, "val", [rec["scene_id"]])[rec["scene_id"]]
    print(f"## One question, end to end (scene {rec['scene_id']}, detections {feats_name})\n")
    print(result.format())
    print(f"gold answer: {rec['answer']}; {'correct' if NSMAN.correct(result, rec['answer']) else 'wrong'}")
    print("\nA query the model cannot carry out is answered with a message, not a traceback:")
    for q in ("", "florp zindle?"):
        print(f"  {q!r:<18} -> {model.answer(feats[rec['scene_id']], q).message}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--force", action="store_true", help="rerun every step even when its output exists")
    ap.add_argument("--rerun", nargs="+", default=[], metavar="STEP",
                    help="rerun these steps and every step after them (e.g. --rerun reinforce)")
    ap.add_argument("--jobs", type=int, default=2, help="steps run side by side (default 2)")
    ap.add_argument("--no-gen-test", action="store_true", help="skip the gen_test evaluation (Table 4)")
    ap.add_argument("--data", default=DATA)
    ap.add_argument("--seed", type=int, default=0,
                    help="train every stage with this seed into checkpoints/<data>/seed<N>/ (0: checkpoints/<data>/)")
    args = ap.parse_args(argv)
    if args.seed < 0:
        with exit_on_input_error():
            raise ConfigError(f"demo: --seed {args.seed}: expected a non-negative integer")
    t0 = time.perf_counter()
    todo = steps(args.data, not args.no_gen_test, args.seed)
    with exit_on_input_error():  # --rerun <no such step>: one line, exit 2
        force = True if args.force else downstream(todo, args.rerun)
    print(f"NS-MAN demo on data={args.data}, seed {args.seed} (checkpoints {ckpt_dir(args.data, args.seed).relative_to(ROOT)}): "
          "generate -> features -> grounders, tagger, parser -> reinforce -> evaluate\n")
    times = run_steps(todo, max(1, args.jobs), force, out_dir(args.seed))
    print()
    show_trace(args.data, args.seed)
    total = time.perf_counter() - t0
    write_times(out_dir(args.seed) / "times.json", times, total, args.data, args.seed, max(1, args.jobs))
    print("\n## Wall time per step (s; 0 = skipped)\n")
    print("| " + " | ".join(times) + " | total |\n|" + "---:|" * (len(times) + 1))
    print("| " + " | ".join(f"{v:.0f}" for v in times.values()) + f" | {total:.0f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
