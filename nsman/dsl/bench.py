"""Benchmark of the symbolic executor: ``python scripts/benchmark.py executor [--programs N] [--scenes K]``.

Samples K layouts and N random well-typed programs over them, then times ``execute`` (type check,
stack execution and full trace) on one core. Prints executions per second and the share of programs
that reach an answer rather than a Failure.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from nsman.dsl.backends.symbolic import SymbolicBackend
from nsman.dsl.executor import execute
from nsman.dsl.sampling import random_program
from nsman.scene.sample import LayoutConfig, sample_layout


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="benchmark.py executor")
    ap.add_argument("--programs", type=int, default=10_000)
    ap.add_argument("--scenes", type=int, default=100)
    ap.add_argument("--n-objects", type=int, default=8)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    scenes = [sample_layout(rng, LayoutConfig(n_objects=args.n_objects)) for _ in range(args.scenes)]
    for s in scenes:  # relation tensors are per-scene data, computed once like a loaded scene's
        _ = s.relations, s.hyper_relations, s.attribute_arrays
    jobs = [(random_program(rng, scenes[i % len(scenes)]), scenes[i % len(scenes)]) for i in range(args.programs)]
    backend = SymbolicBackend()
    for p, s in jobs[:200]:  # warm-up
        execute(p, s, backend)
    for trace in (True, False):
        t0 = time.perf_counter()
        ok = sum(execute(p, s, backend, trace=trace).ok for p, s in jobs)
        dt = time.perf_counter() - t0
        steps = sum(len(p) for p, _ in jobs)
        print(
            f"symbolic executor ({'with' if trace else 'without'} trace): {len(jobs)} programs "
            f"({steps / len(jobs):.1f} steps avg) on {len(scenes)} scenes of {args.n_objects} objects: "
            f"{len(jobs) / dt:,.0f} executions/s ({dt * 1e6 / len(jobs):.1f} us each), "
            f"{ok / len(jobs):.0%} reach an answer"
        )
    return 0
