"""Manipulation instruction-program pairs on novel robot scenes, for ``python train.py stage=parser_manip``.

``python scripts/manip_pairs.py data=mini [scenes=50] [per_scene=10] [held_out=20] [seed=1000]
[held_out_seed=2000] [out_dir=data/<data>/manip] [paraphrase=0.4] [variety=true]``

Each scene is a fresh layout of the robot trials' sampler (:func:`nsman.robot.env.robot_layout`,
scattered and crowded alternately, its own seed range, disjoint from the trials'), settled and
measured in the robot's world (the Panda's table, so object poses are those a trial sees); on it
:func:`nsman.questions.manipulation.manipulation_records` writes ``per_scene`` tagged pick_and_place
and sort instructions, simple and complex (the paper: "10 instruction-program pairs for 50 novel
synthetic scenes"). Written:

- ``<out_dir>/train.jsonl``: the pairs of ``scenes`` scenes (the stage trains on them), ``paraphrase`` of
  them rephrased into everyday frames (:mod:`nsman.questions.paraphrase`; the held-out pairs never are);
- ``<out_dir>/held_out.jsonl``: the pairs of ``held_out`` further scenes (the stage's ``manip/acc``);
  with ``variety`` (default) both use the wider phrasings of :func:`~nsman.questions.manipulation.manipulation_records`
  (objects named by a location, plural heads, where the things go, sorts by relation and unions);
- ``<out_dir>/meta.json``: the arguments and counts.

Deterministic for the same arguments.
"""

from __future__ import annotations

import json
import os
import random
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("MUJOCO_GL", "egl")

from nsman.checkpoint import ConfigError, exit_on_input_error  # noqa: E402

DEFAULTS = {"data": "mini", "scenes": "50", "per_scene": "10", "held_out": "20", "seed": "1000",
            "held_out_seed": "2000", "out_dir": None, "paraphrase": "0.4",
            "variety": "true"}


def make_pairs(n_scenes: int, per_scene: int, seed: int, world=None, prefix: str = "manip", variety: bool = False) -> list[dict]:
    """Tagged pick_and_place / sort records on ``n_scenes`` fresh robot layouts (settled and measured);
    a layout with an object off the table is skipped."""
    import numpy as np

    from nsman.questions.manipulation import manipulation_records
    from nsman.robot.env import robot_layout
    from nsman.robot.world import RobotConfig, RobotWorld
    from nsman.world.dataset import on_table

    w = world or RobotWorld(RobotConfig(shadows=False))
    out: list[dict] = []
    for k in range(n_scenes):
        rng = np.random.default_rng(np.random.SeedSequence([seed, 77, k]))
        mode = ("scattered", "crowded")[k % 2]
        gt = w.render(robot_layout(rng, mode, w, f"ft_{seed}_{k:04d}"))
        if not on_table(gt.scene, w.workspace):
            continue
        recs = manipulation_records(gt.scene, random.Random(int(rng.integers(1 << 31))), per_scene, variety=variety)
        out.extend({"id": f"{prefix}_{gt.scene.scene_id}_{j}", **r, "scene_mode": mode} for j, r in enumerate(recs))
    return out


def _write_jsonl(path: Path, rows: list[dict]) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text("".join(json.dumps(r) + "\n" for r in rows))
    tmp.replace(path)


def parse_args(argv: list[str]) -> dict:
    """key=value arguments; a bad one is a ConfigError naming it (``scenes=abc`` was a ValueError traceback)."""
    args = dict(DEFAULTS)
    for a in argv:
        k, eq, v = a.partition("=")
        if not eq or k not in args:
            raise ConfigError(f"manip_pairs: expected key=value with key in {', '.join(args)}, got {a!r}")
        args[k] = v
    for k in ("scenes", "per_scene", "held_out", "seed", "held_out_seed"):
        if not args[k].isdigit() or (k in ("scenes", "per_scene") and int(args[k]) < 1):
            kind = "a positive" if k in ("scenes", "per_scene") else "a non-negative"
            raise ConfigError(f"manip_pairs: {k}={args[k]!r}: expected {kind} integer")
    if args["variety"] not in ("true", "false"):
        raise ConfigError(f"manip_pairs: variety={args['variety']!r}: expected true or false")
    try:
        share = float(args["paraphrase"])
    except ValueError:
        share = -1.0
    if not 0.0 <= share <= 1.0:
        raise ConfigError(f"manip_pairs: paraphrase={args['paraphrase']!r}: expected a share in [0, 1]")
    return args


def main(argv: list[str] | None = None) -> int:
    with exit_on_input_error():  # a bad argument: one line, exit 2
        args = parse_args(sys.argv[1:] if argv is None else argv)
    out = Path(args["out_dir"] or ROOT / "data" / args["data"] / "manip")
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    from nsman.robot.world import RobotConfig, RobotWorld

    w = RobotWorld(RobotConfig(shadows=False))
    variety = args["variety"] == "true"
    train = make_pairs(int(args["scenes"]), int(args["per_scene"]), int(args["seed"]), w, "manip_train", variety)
    from nsman.questions.paraphrase import paraphrase_records, stream

    train = paraphrase_records(train, float(args["paraphrase"]), stream(int(args["seed"]), "manip_train"))
    held = make_pairs(int(args["held_out"]), int(args["per_scene"]), int(args["held_out_seed"]), w, "manip_held_out", variety)
    _write_jsonl(out / "train.jsonl", train)
    _write_jsonl(out / "held_out.jsonl", held)
    meta = {"command": "python scripts/manip_pairs.py " + " ".join(f"{k}={v}" for k, v in args.items() if v is not None),
            "train": {"pairs": len(train), "scenes": len({r["scene_id"] for r in train}),
                      "paraphrased": sum(1 for r in train if r.get("paraphrase"))},
            "held_out": {"pairs": len(held), "scenes": len({r["scene_id"] for r in held})},
            "seconds": round(time.time() - t0, 1)}
    (out / "meta.json").write_text(json.dumps(meta, indent=1) + "\n")
    print(f"manip_pairs: {out}/train.jsonl {meta['train']['pairs']} pairs ({meta['train']['scenes']} scenes), "
          f"held_out.jsonl {meta['held_out']['pairs']} ({meta['held_out']['scenes']} scenes), {meta['seconds']:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
