"""Benchmark of inference: ``python scripts/benchmark.py inference [--data mini] [--split val] [--n 512]
[--backend both|symbolic|neural] [--batch 64] [--n-best 1] [--threads 1]``.

Parse (tagger -> seq2seq -> binder) + execute, for ``--n`` questions of a split, through the one
inference object (:class:`nsman.models.nsman.NSMAN`, ``answer_batch``, no trace, as ``eval.py``
executes): on the **symbolic** backend (ground-truth scene graphs) and on the **neural** backend (the
trained grounders over the split's cached detections, ``data/<data>/features/<encoder>-<seg>/<split>.pt``,
the encoder / segmentation the grounders were trained on). Batched (``--batch`` queries per tagger /
decoder pass, then one execution per query) and one query at a time. Prints queries per second, p50 /
p95 latency per query (batched: the latency of the batch a query is in) and accuracy against the gold
answers (a detection's id is the ground-truth id it was matched to, as in ``eval.py``).
Checkpoints: ``--ckpt-dir`` (default ``checkpoints/<data>``: tagger.ckpt, grounders.ckpt) and
``--parser-ckpt`` (default ``<ckpt-dir>/reinforce.ckpt``, the parser ``eval.py`` decodes with;
``parser.ckpt`` when there is no reinforce.ckpt).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from nsman.checkpoint import MissingInput
from nsman.dsl.backends.symbolic import SymbolicBackend
from nsman.eval.vqa import neural_model
from nsman.models.nsman import NSMAN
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
    ap.add_argument("--n-best", type=int, default=1, help="beam width (1: greedy; eval.py decodes with 4)")
    ap.add_argument("--backend", choices=("both", "symbolic", "neural"), default="both")
    ap.add_argument("--ckpt-dir", default=None, help="default checkpoints/<data>")
    ap.add_argument("--tagger-ckpt", default=None)
    ap.add_argument("--parser-ckpt", default=None)
    ap.add_argument("--prior-gate", type=float, default=None,
                    help="the program prior's gate (default: the checkpoint's; 1: every beam consulted)")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)

    root = Path(args.data_dir or Path("data") / args.data)
    ck = Path(args.ckpt_dir or Path("checkpoints") / args.data)
    tagger_ckpt = Path(args.tagger_ckpt or ck / "tagger.ckpt")
    parser_ckpt = Path(args.parser_ckpt or (ck / "reinforce.ckpt" if (ck / "reinforce.ckpt").is_file() else ck / "parser.ckpt"))
    for p, stage in ((tagger_ckpt, "tagger"), (parser_ckpt, "reinforce")):
        if not p.is_file():
            print(f"error: {p} does not exist; train it first: python train.py stage={stage} data={args.data}")
            return 2
    try:
        records = load_questions(root, args.split)[: args.n]
    except ValueError as e:
        print(f"error: {e}")
        return 2
    parser = Parser.from_checkpoints(tagger_ckpt, parser_ckpt)
    if args.prior_gate is not None:
        try:
            parser.set_prior(gate=args.prior_gate)
        except ValueError as e:
            print(f"error: --prior-gate: {e}")
            return 2
    models = []
    if args.backend in ("both", "symbolic"):
        scenes = load_scenes(root, args.split, {r["scene_id"] for r in records})
        for s in scenes.values():
            _ = s.relations, s.hyper_relations, s.attribute_arrays  # per-scene data, as a loaded scene's
        models.append(("symbolic (GT scene graphs)", NSMAN(parser, SymbolicBackend(), n_best=args.n_best),
                       [scenes[r["scene_id"]] for r in records]))
    if args.backend in ("both", "neural"):
        try:  # the NeuralBackend over the split's cached detections, as eval.py builds it
            model, name = neural_model(ck / "grounders.ckpt", root, args.split, args.data, lambda: parser, n_best=args.n_best)
        except MissingInput as e:
            print(f"error: {e}")
            return 2
        models.append((f"neural ({name} detections)", model, [r["scene_id"] for r in records]))
    texts = [r["question"] for r in records]

    print(f"inference benchmark: {len(texts)} {args.data}/{args.split} questions, parse (tagger "
          f"{type(parser.tagger.net).__name__}, {parser_ckpt.name}, beam {args.n_best}) + execute (no trace), "
          f"{args.threads} thread(s)")
    print("| backend | mode | queries/s | p50 ms | p95 ms | correct |\n|---|---|---:|---:|---:|---:|")
    for label, model, scene_of in models:
        def run(batch: list[int], model=model, scene_of=scene_of) -> int:
            res = model.answer_batch([scene_of[i] for i in batch], [texts[i] for i in batch], trace=False)
            return sum(NSMAN.correct(r, records[i]["answer"]) for i, r in zip(batch, res))

        run(list(range(min(8, len(texts)))))  # warm-up
        for mode, size in (("batched", args.batch), ("one at a time", 1)):
            lat: list[float] = []
            correct = 0
            t0 = time.perf_counter()
            for s in range(0, len(texts), size):
                idx = list(range(s, min(s + size, len(texts))))
                t1 = time.perf_counter()
                correct += run(idx)
                lat += [time.perf_counter() - t1] * len(idx)
            dt = time.perf_counter() - t0
            p50, p95 = _percentiles(lat)
            mode_label = f"{mode} ({size})" if size > 1 else mode
            print(f"| {label} | {mode_label} | {len(texts) / dt:,.1f} | {p50:.1f} | {p95:.1f} | {correct / len(texts):.1%} |")
    return 0
