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

    from nsman.robot.trials import run_trials, table5, table6

    a = parse_args(argv)
    task = a["task"]
    torch.set_num_threads(int(a["threads"]))
    out = run_trials(task, int(a["trials"]), a["ckpt_dir"], a["out_dir"], parser=a["parser"],
                     oracle=None if a["oracle"] == "none" else a["oracle"], seed=int(a["seed"]), grasp_select=a["grasp"],
                     resume=a["resume"] == "true", video=a["video"], log=lambda m: print(m, flush=True))
    records = out["records"]
    done = [r for r in records if r.outcome != "skipped"]
    print()
    print(table5(records) if task == "grasp" else table6(records, task))
    print(f"\nwritten: {out['paths']['table']} ({len(done)} trials, {sum(r.seconds for r in done) / max(1, len(done)):.1f} s per trial)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
