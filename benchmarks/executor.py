"""Benchmark of the executor: ``python scripts/benchmark.py executor [--programs N] [--scenes K]``.

Samples K layouts and N random well-typed programs over them, then times ``execute`` (type check,
stack execution and full trace) on one core. Prints executions per second and the share of programs
that reach an answer rather than a Failure.

Then the NeuralBackend on the first ``--neural-programs`` programs that the symbolic backend answers
(as every dataset question is): grounding batched at ``bind``
(one forward pass per grounder per program, the paper's "Program Executor") against one forward per
grounding step. Its grounders come from ``--grounders-ckpt`` (default: randomly initialised grounders
over 1280-d features with the ``hashing`` text model: the timing does not depend on the weights).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from nsman.checkpoint import load_module
from nsman.data.features import SceneFeatures, detection_scene, feature_cache_path, load_feature_cache
from nsman.dsl.backends.symbolic import SymbolicBackend
from nsman.dsl.executor import execute
from nsman.dsl.program import parse_program
from nsman.dsl.sampling import random_program
from nsman.models.components.concept_memory import ConceptMemory, hashing_embedder
from nsman.models.components.grounders import Grounders
from nsman.models.neural_backend import NeuralBackend
from nsman.scene.dataset import questions_path, read_jsonl
from nsman.scene.sample import LayoutConfig, sample_layout


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="benchmark.py executor")
    ap.add_argument("--programs", type=int, default=10_000)
    ap.add_argument("--scenes", type=int, default=100)
    ap.add_argument("--n-objects", type=int, default=8)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--neural-programs", type=int, default=2000, help="0 skips the NeuralBackend")
    ap.add_argument("--grounders-ckpt", default=None)
    ap.add_argument("--dataset", default=None, help="also time the ground-truth programs of DATASET/questions/val.jsonl "
                    "on its cached features (needs --grounders-ckpt)")
    ap.add_argument("--encoder", default="efficientnet_lite0")
    ap.add_argument("--segmentation", default="gt")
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
    if args.neural_programs > 0:
        answered = [(p, s) for p, s in jobs if execute(p, s, backend, trace=False).ok]  # as real questions are
        _bench_neural(answered[: args.neural_programs], scenes, args)
    if args.dataset and args.grounders_ckpt:
        _bench_dataset(args)
    return 0


def _bench_neural(jobs, scenes, args) -> None:
    torch.set_num_threads(1)
    if args.grounders_ckpt:
        grounders, source = load_module(args.grounders_ckpt).model, args.grounders_ckpt
    else:
        torch.manual_seed(args.seed)
        memory = ConceptMemory("hashing", embedder=hashing_embedder).build()
        grounders = Grounders(1280, memory.dim, memory=memory, hyper_input="delta_zeta", hyper_hidden=128)
        source = "random init, 1280-d features"
    dim = grounders.visual_dim
    feats = {}
    for s in scenes:
        feats[s.scene_id or str(id(s))] = SceneFeatures(
            s.scene_id, torch.tensor(s.ids), torch.randn(len(s), dim), torch.tensor(s.boxes, dtype=torch.float32)
        )
    dets = {id(s): detection_scene(feats[s.scene_id or str(id(s))], s.scene_id or str(id(s))) for s in scenes}
    runs = {}
    for batched in (True, False):
        backend = NeuralBackend(grounders, feats, batched=batched)
        for p, s in jobs[:50]:  # warm-up
            execute(p, dets[id(s)], backend, trace=False)
        t0 = time.perf_counter()
        ok = sum(execute(p, dets[id(s)], backend, trace=False).ok for p, s in jobs)
        runs[batched] = dt = time.perf_counter() - t0
        print(
            f"neural executor ({'batched: one pass per grounder' if batched else 'one step at a time'}; {source}): "
            f"{len(jobs)} programs: {len(jobs) / dt:,.0f} programs/s ({dt * 1e3 / len(jobs):.2f} ms each), "
            f"{ok / len(jobs):.0%} reach an answer"
        )
    print(f"batched / step-by-step speed-up: {runs[False] / runs[True]:.2f}x")


def _bench_dataset(args) -> None:
    """NeuralBackend on a dataset's ground-truth val programs over its cached detections."""
    torch.set_num_threads(1)
    root = Path(args.dataset)
    cache = load_feature_cache(feature_cache_path(root, args.encoder, args.segmentation, "val"))
    grounders = load_module(args.grounders_ckpt).model
    dets = {sid: detection_scene(f) for sid, f in cache.scenes.items()}
    qs = [q for q in read_jsonl(questions_path(root, "val")) if q["scene_id"] in dets][: args.neural_programs]
    jobs = [(parse_program(q["program"]), dets[q["scene_id"]]) for q in qs]
    runs = {}
    for batched in (True, False):
        backend = NeuralBackend(grounders, cache.scenes, batched=batched)
        for p, s in jobs[:50]:
            execute(p, s, backend, trace=False)
        t0 = time.perf_counter()
        for p, s in jobs:
            execute(p, s, backend, trace=False)
        runs[batched] = dt = time.perf_counter() - t0
        print(f"neural executor on {root.name}/val ground-truth programs ({args.encoder}-{args.segmentation} features, "
              f"{'batched' if batched else 'one step at a time'}): {len(jobs)} programs: {len(jobs) / dt:,.0f} programs/s "
              f"({dt * 1e3 / len(jobs):.2f} ms each)")
    print(f"batched / step-by-step speed-up on dataset programs: {runs[False] / runs[True]:.2f}x")
