"""Robot trials (the paper's Tables 5 and 6): ``python scripts/robot_trials.py task=grasp trials=200``.

Arguments (key=value): ``task`` = grasp | pick_and_place | sort; ``trials`` (total, split evenly over
the four splits {simple, complex} x {scattered, crowded}); ``ckpt_dir`` (default checkpoints/mini:
tagger, grounders, and the first of parser_manip / reinforce / parser); ``parser`` (another parser
checkpoint; the default is the manipulation fine-tune of ``python train.py stage=parser_manip`` when
present); ``oracle`` = none | parse | grounding (parse: the gold program on the perceived scene;
grounding: the gold action on matched detections, no model);
``grasp`` = clearance | single (clearance: the planner's candidates ranked by the clearance of the
finger landing zones in the robot's depth image, pre-shaped opening, up to 3 tries; single: the
perceived grasp alone, the full opening); ``seed``; ``out_dir`` (default outputs/tables); ``threads`` (torch, default 1); ``resume=true`` keeps
the trials already recorded in ``out_dir`` (the table is rewritten after every trial; splits run
round-robin, so a run cut short stays balanced).
``--video [PATH]``: also record the first trial of the run as a GIF (default docs/media/robot_<task>.gif).

Prints the table (Table 5 for grasp: failures attributed to perception / reasoning / grasping; Table 6
for pick_and_place and sort: parsing accuracy and success rate) and writes it to
``<out_dir>/table5_grasp.md`` / ``table6_<task>.md`` with the per-trial records (``.jsonl``).
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("HF_HUB_OFFLINE", "1")

from nsman.checkpoint import ConfigError, exit_on_input_error  # noqa: E402


def parse_args(argv: list[str]) -> dict:
    args = {"task": "grasp", "trials": "20", "ckpt_dir": "checkpoints/mini", "parser": None, "oracle": "none", "seed": "0",
            "out_dir": "outputs/tables", "threads": "1", "video": None, "resume": "false",
            "grasp": "clearance"}
    it = iter(range(len(argv)))
    for i in it:
        a = argv[i]
        if a == "--video":
            nxt = argv[i + 1] if i + 1 < len(argv) and "=" not in argv[i + 1] and not argv[i + 1].startswith("--") else ""
            args["video"] = nxt
            if nxt:
                next(it)
            continue
        if "=" not in a:
            raise ConfigError(f"robot_trials: expected key=value or --video, got {a!r}")
        k, v = a.split("=", 1)
        if k not in args:
            raise ConfigError(f"robot_trials: unknown argument {k!r} (known: {', '.join(args)})")
        args[k] = v
    check_args(args)
    return args


def check_args(args: dict) -> None:
    """A bad value is a ConfigError naming it before anything is loaded (``trials=abc`` was a ValueError traceback)."""
    from nsman.robot.skills import GRASP_SELECT
    from nsman.robot.trials import TASKS

    if args["task"] not in TASKS:
        raise ConfigError(f"robot_trials: task={args['task']!r} is not one of {', '.join(TASKS)}")
    for k in ("trials", "threads", "seed"):
        v = args[k]
        if not v.isdigit() or (k != "seed" and int(v) < 1):
            raise ConfigError(f"robot_trials: {k}={v!r}: expected a {'non-negative' if k == 'seed' else 'positive'} integer")
    choices = {"oracle": ("none", "parse", "grounding"), "grasp": GRASP_SELECT, "resume": ("true", "false")}
    for k, allowed in choices.items():
        if args[k] not in allowed:
            raise ConfigError(f"robot_trials: {k}={args[k]!r} is not one of {', '.join(allowed)}")


def main(argv: list[str] | None = None) -> int:
    with exit_on_input_error():  # a bad argument or a missing checkpoint: one line, exit 2
        return run(sys.argv[1:] if argv is None else argv)


def run(argv: list[str]) -> int:
    import torch

    from nsman.robot.trials import SPLITS, TrialRunner, load_model, table5, table6, write_outputs
    from nsman.robot.video import VideoRecorder

    a = parse_args(argv)
    task, n = a["task"], int(a["trials"])
    torch.set_num_threads(int(a["threads"]))
    oracle = None if a["oracle"] == "none" else a["oracle"]
    model, enc_cfg, parser_ckpt = (None, None, None)
    if oracle != "grounding":
        model, enc_cfg, parser_ckpt = load_model(a["ckpt_dir"], parser=a["parser"])
    video = VideoRecorder() if a["video"] is not None else None
    runner = TrialRunner(model, task, seed=int(a["seed"]), oracle=oracle, video=video, encoder_cfg=enc_cfg,
                         grasp_select=a["grasp"])
    per = [n // 4 + (1 if k < n % 4 else 0) for k in range(4)]
    # round-robin over the splits, so a run cut short is still balanced; the table is rewritten after
    # every trial, and resume=true keeps the trials already in <out_dir>'s records
    order = [(SPLITS[j], k) for k in range(max(per)) for j in range(4) if k < per[j]]
    records = []
    done_keys = set()
    if a["resume"] == "true":
        from dataclasses import fields

        from nsman.robot.trials import TrialRecord

        name = "table5_grasp" if task == "grasp" else f"table6_{task}"
        path = Path(a["out_dir"]) / f"{name}.jsonl"
        if path.is_file():
            import json

            keys = {f.name for f in fields(TrialRecord)}
            records = [TrialRecord(**{k: v for k, v in json.loads(line).items() if k in keys})
                       for line in path.read_text().splitlines() if line.strip()]
            done_keys = {(r.query, r.scene, r.trial) for r in records}
            print(f"resume: {len(records)} trials from {path}")
    t0 = time.time()
    meta_base = {"task": task, "oracle": a["oracle"], "seed": a["seed"], "checkpoints": a["ckpt_dir"], "parser": parser_ckpt,
                 "grasp": a["grasp"]}
    for (q, s), k in order:
        if (q, s, k) in done_keys:
            continue
        r = runner.run(q, s, k)
        records.append(r)
        write_outputs(records, task, a["out_dir"], {**meta_base, "trials run": len(records), "state": "running"})
        print(f"[{len(records)}/{n}] {q}/{s} #{k}: {r.outcome:<10} {r.seconds:5.1f} s  {r.text}"
              + (f"\n      program: {r.program}\n      gold:    {r.gold_program}\n      why: {r.reason}" if r.outcome != "success" else ""),
              flush=True)
        if video is not None and runner.video is not None:
            path = Path(a["video"] or f"docs/media/robot_{task}.gif")
            video.save(path)
            print(f"video: {path} ({len(video.frames)} frames)")
            runner.video = None
    done = [r for r in records if r.outcome != "skipped"]
    meta = {**meta_base, "trials run": len(done), "skipped (no valid instruction)": len(records) - len(done),
            "wall time": f"{time.time() - t0:.0f} s", "machine": "CPU, MuJoCo software EGL"}
    paths = write_outputs(records, task, a["out_dir"], meta)
    print()
    print(table5(records) if task == "grasp" else table6(records, task))
    print(f"\nwritten: {paths['table']} ({len(done)} trials, {sum(r.seconds for r in done) / max(1, len(done)):.1f} s per trial)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
