"""Benchmark of the program prior's cost: ``python scripts/benchmark.py prior [--data mini] [--split val]
[--n 120] [--n-best 4] [--threads 1] [--ckpt-dir DIR] [--parser-ckpt CKPT]``.

Parses ``--n`` questions of a split one at a time (tagger -> seq2seq beam -> binder, no execution) under four
settings of the program prior (docs/parser.md "Program prior"), interleaved query by query in one process so
that the machine's noise falls on all of them alike:

- ``no prior``: ``prior_weight`` 0, the beam as decoded;
- ``prior``: the beam reordered by the nearest examples, every beam consulted (``prior_gate`` 1), no retrieved
  candidates;
- ``prior + candidates``: the nearest examples' programs also scored into the beam (``prior_candidates`` 4);
- ``prior + candidates + gate``: the checkpoint's defaults (a beam whose best program is at least ``prior_gate``
  probable, 0.99, is left as decoded without embedding its query).

The sentence embedder's cache is emptied before every query (the examples' embeddings stay: the prior keeps
them), so each query pays its own MiniLM pass, as a new query typed by a user does. Prints p50 / p95 / mean
milliseconds per query, and how many of the queries' beams the prior was consulted for (``gate``).
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import torch

from nsman.models.parser import Parser
from nsman.scene.dataset import load_questions

SETTINGS = {  # name -> Parser.set_prior arguments
    "no prior": {"weight": 0.0},
    "prior": {"weight": 2.0, "candidates": 0, "gate": 1.0},
    "prior + candidates": {"weight": 2.0, "candidates": 4, "gate": 1.0},
    "prior + candidates + gate": {"weight": 2.0, "candidates": 4, "gate": 0.99},
}


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="benchmark.py prior")
    ap.add_argument("--data", default="mini")
    ap.add_argument("--data-dir", default=None, help="dataset directory (default data/<data>)")
    ap.add_argument("--split", default="val")
    ap.add_argument("--n", type=int, default=120, help="questions, each parsed once per setting")
    ap.add_argument("--n-best", type=int, default=4, help="beam width (eval.py decodes with 4)")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--ckpt-dir", default=None, help="default checkpoints/<data>")
    ap.add_argument("--parser-ckpt", default=None, help="default <ckpt-dir>/reinforce.ckpt")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)

    from nsman.models.components.text_models import MINILM, sentence_embedder

    root = Path(args.data_dir or Path("data") / args.data)
    ck = Path(args.ckpt_dir or Path("checkpoints") / args.data)
    tagger_ckpt, parser_ckpt = ck / "tagger.ckpt", Path(args.parser_ckpt or ck / "reinforce.ckpt")
    for p, stage in ((tagger_ckpt, "tagger"), (parser_ckpt, "reinforce")):
        if not p.is_file():
            print(f"error: {p} does not exist; train it first: python train.py stage={stage} data={args.data}")
            return 2
    try:
        texts = [r["question"] for r in load_questions(root, args.split)[: args.n]]
    except ValueError as e:
        print(f"error: {e}")
        return 2
    parser = Parser.from_checkpoints(tagger_ckpt, parser_ckpt)
    lit = getattr(parser.parser, "parser", parser.parser)
    if getattr(lit, "prior", None) is None:
        print(f"error: {parser_ckpt} has no program prior (no training examples; python scripts/add_exemplars.py)")
        return 2
    prior = lit.prior  # one object whatever the weight (LitParser keeps it)
    _ = prior.embeddings  # the examples' embeddings, once (kept by the prior, as in any session)
    sentences = sentence_embedder(prior.text_model or MINILM)
    consulted = {k: 0 for k in SETTINGS}
    real = prior.neighbours

    def counting(name):
        def neighbours(query_tokens):
            consulted[name] += len(query_tokens)
            return real(query_tokens)
        return neighbours

    for s in SETTINGS.values():  # warm-up
        parser.set_prior(**s)
        parser.parse_batch(texts[:4], n_best=args.n_best)
    lat: dict[str, list[float]] = {k: [] for k in SETTINGS}
    for t in texts:
        for name, s in SETTINGS.items():
            parser.set_prior(**s)
            sentences._cache.clear()  # this query's embedding is not known yet (the examples' are the prior's)
            prior.neighbours = counting(name)
            t0 = time.perf_counter()
            parser.parse_batch([t], n_best=args.n_best)
            lat[name].append((time.perf_counter() - t0) * 1e3)
    prior.neighbours = real

    print(f"program prior benchmark: {len(texts)} {args.data}/{args.split} questions one at a time, parse only "
          f"({parser_ckpt.name}, beam {args.n_best}, {len(prior)} examples), {args.threads} thread(s)")
    print("| setting | p50 ms | p95 ms | mean ms | beams consulted |\n|---|---:|---:|---:|---:|")
    for name, v in lat.items():
        v = sorted(v)
        print(f"| {name} | {statistics.median(v):.1f} | {v[min(len(v) - 1, int(0.95 * len(v)))]:.1f} | "
              f"{statistics.mean(v):.1f} | {consulted[name]} / {len(texts)} |")
    return 0
