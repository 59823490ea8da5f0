"""How often each spatial relation holds, and how often ``locate`` is unambiguous, on sampled layouts.

    python scripts/relation_stats.py [--scenes 500] [--n-objects 8] [--mode scattered|crowded]

DESIGN.md asks that a relation which is a poor fit (almost never true, or a location that almost
always ties) be measured before it is changed; this prints those measurements as Markdown.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from nsman.domain.spatial import HYPER_RELATIONS, LOCATIONS, RELATIONS  # noqa: E402
from nsman.dsl import execute  # noqa: E402
from nsman.scene.sample import LayoutConfig, LayoutError, sample_layout  # noqa: E402


def positive_int(text: str) -> int:
    """argparse type: a positive integer (a negative count printed an empty table with exit 0)."""
    if not text.isdigit() or int(text) < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return int(text)


def object_count(text: str) -> int:
    """argparse type: at least 2 objects (relations are shares of ordered pairs: 1 object divided by zero)."""
    if not text.isdigit() or int(text) < 2:
        raise argparse.ArgumentTypeError(f"expected an integer >= 2 (relations hold between pairs), got {text!r}")
    return int(text)


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", type=positive_int, default=500)
    ap.add_argument("--n-objects", type=object_count, default=8)
    ap.add_argument("--mode", choices=["scattered", "crowded"], default="scattered")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    n = args.n_objects
    rel = np.zeros(len(RELATIONS))
    hyp = np.zeros(len(HYPER_RELATIONS))
    loc_ok = np.zeros(len(LOCATIONS))
    for _ in range(args.scenes):
        try:
            s = sample_layout(rng, LayoutConfig(n_objects=n, mode=args.mode))
        except LayoutError as e:  # more objects than the catalogue holds or the table fits
            ap.error(f"--n-objects {n}: {e}")
        rel += s.relations.sum(axis=(1, 2)) / (n * (n - 1))
        hyp += s.hyper_relations.sum(axis=(1, 2, 3)) / max(1, n * (n - 1) * (n - 2))
        loc_ok += [execute(f"scene locate[{loc}]", s, trace=False).ok for loc in LOCATIONS]
    k = args.scenes
    print(f"{k} {args.mode} layouts of {n} objects (seed {args.seed})\n")
    print("| relation | share of ordered pairs |\n|---|---|")
    for r, v in zip(RELATIONS, rel / k):
        print(f"| {r} | {v:.1%} |")
    for h, v in zip(HYPER_RELATIONS, hyp / k):
        print(f"| hyper {h} | {v:.1%} of ordered triples |")
    print("\n| location | `scene locate[...]` unambiguous |\n|---|---|")
    for loc, v in zip(LOCATIONS, loc_ok / k):
        print(f"| {loc} | {v:.1%} |")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
