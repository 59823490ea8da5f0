"""Benchmark of inference: ``python scripts/benchmark.py inference [--data mini] [--split val] [--n 512]``.

Parse (tagger -> seq2seq -> binder) + execute (SymbolicBackend on the ground-truth scene graph, or
``--backend neural`` hook left to :mod:`nsman.models.nsman`) on CPU, for ``--n`` questions of a split:
batched (``--batch`` queries per tagger / decoder pass) and one query at a time. Prints queries per
second and p50 / p95 latency per query (batched: latency of the batch a query is in).
Checkpoints: ``--tagger-ckpt`` / ``--parser-ckpt`` (default ``checkpoints/<data>/{tagger,parser}.ckpt``).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from nsman.dsl import execute
from nsman.dsl.backends.symbolic import SymbolicBackend
from nsman.models.parser import Parser
from nsman.scene.dataset import load_questions, load_scenes


def _percentiles(lat: list[float]) -> tuple[float, float]:
    a = np.asarray(lat) * 1e3
    return float(np.percentile(a, 50)), float(np.percentile(a, 95))


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="benchmark.py inference")
    ap.add_argument("--data", default="mini")
    ap.add_argument("--data-dir", default=None, help="dataset directory (default data/<data>)")
    ap.add_argument("--split", default="val")
    ap.add_argument("--n", type=int, default=512, help="questions timed")
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--tagger-ckpt", default=None)
    ap.add_argument("--parser-ckpt", default=None)
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)

    root = Path(args.data_dir or Path("data") / args.data)
    ck = Path("checkpoints") / args.data
    tagger_ckpt = Path(args.tagger_ckpt or ck / "tagger.ckpt")
    parser_ckpt = Path(args.parser_ckpt or ck / "parser.ckpt")
    for p, stage in ((tagger_ckpt, "tagger"), (parser_ckpt, "parser")):
        if not p.is_file():
            print(f"error: {p} does not exist; train it first: python train.py stage={stage} data={args.data}")
            return 2
    try:
        records = load_questions(root, args.split)[: args.n]
    except ValueError as e:
        print(f"error: {e}")
        return 2
    scenes = load_scenes(root, args.split, {r["scene_id"] for r in records})
    for s in scenes.values():
        _ = s.relations, s.hyper_relations, s.attribute_arrays  # per-scene data, as a loaded scene's
    parser = Parser.from_checkpoints(tagger_ckpt, parser_ckpt)
    backend = SymbolicBackend()
    texts = [r["question"] for r in records]

    def run(batch: list[int]) -> int:
        res = parser.parse_batch([texts[i] for i in batch])
        ok = 0
        for i, r in zip(batch, res):
            if r.ok:
                ok += execute(r.program, scenes[records[i]["scene_id"]], backend).ok
        return ok

    run(list(range(min(8, len(texts)))))  # warm-up
    print(f"inference benchmark: {len(texts)} {args.data}/{args.split} questions, parse (tagger "
          f"{type(parser.tagger.net).__name__}) + execute (symbolic, with trace), {args.threads} thread(s)")
    print("| mode | queries/s | p50 ms | p95 ms | answered |\n|---|---:|---:|---:|---:|")
    for mode, size in (("batched", args.batch), ("one at a time", 1)):
        lat: list[float] = []
        answered = 0
        t0 = time.perf_counter()
        for s in range(0, len(texts), size):
            idx = list(range(s, min(s + size, len(texts))))
            t1 = time.perf_counter()
            answered += run(idx)
            lat += [time.perf_counter() - t1] * len(idx)
        dt = time.perf_counter() - t0
        p50, p95 = _percentiles(lat)
        label = f"{mode} ({size})" if size > 1 else mode
        print(f"| {label} | {len(texts) / dt:,.1f} | {p50:.1f} | {p95:.1f} | {answered / len(texts):.1%} |")
    return 0
