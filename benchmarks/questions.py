"""Question-engine benchmark: questions generated per second on one core.

    python scripts/benchmark.py questions [--scenes 30] [--per-scene 66] [--split train]

Scenes are sampled before timing; the timed loop is instantiation + DSL execution + rendering.
"""

from __future__ import annotations

import argparse
import os
import random
import time

from nsman.questions.engine import QuestionEngine
from nsman.questions.generate import sampled_scenes, scene_seed


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="benchmark.py questions", description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", type=int, default=30)
    ap.add_argument("--per-scene", type=int, default=66)
    ap.add_argument("--split", default="train", choices=["train", "val", "gen_test"])
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    if hasattr(os, "sched_setaffinity"):
        try:
            os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})  # one core
        except OSError:
            pass
    scenes = list(sampled_scenes(args.scenes, args.split, args.seed))
    engine = QuestionEngine()
    for s in scenes:  # warm the scenes' relation tensors: part of scene loading, not of question generation
        _ = s.relations, s.hyper_relations
    t0 = time.perf_counter()
    n = 0
    for s in scenes:
        n += len(engine.generate_scene(s, random.Random(scene_seed(args.seed, s.scene_id)), args.per_scene, args.split))
    dt = time.perf_counter() - t0
    st = engine.stats
    print(f"questions: {n} in {dt:.2f}s on one core = {n / dt:.0f} questions/s "
          f"({args.scenes} scenes, {args.per_scene} per scene, split {args.split}); "
          f"attempts {st.attempts}, accepted {st.accepted}, DSL disagreements {st.disagreements}")
    return 0
