"""Benchmarks (not tests): ``python scripts/benchmark.py <name> [options]``.

Each benchmark lives beside the code it measures, as a module with ``main(argv) -> int``;
this script only dispatches. ``python scripts/benchmark.py --list`` names them.
"""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

BENCHMARKS = {
    "executor": ("nsman.dsl.bench", "symbolic executor: executions per second over random well-typed programs"),
    "questions": ("nsman.questions.bench", "question engine: questions generated per second"),
    "render": ("nsman.world.bench", "MuJoCo renderer: scenes per second at 320x240 and 640x480"),
    "features": ("nsman.perception.bench", "visual encoders: crops per second, fp32 and bf16"),
    "inference": ("nsman.models.bench", "parse + execute: queries per second and p50/p95 latency"),
}


def main(argv: list[str]) -> int:
    if not argv or argv[0] in ("-h", "--help", "--list"):
        print(__doc__)
        for name, (_, what) in BENCHMARKS.items():
            print(f"  {name:<10} {what}")
        return 0 if argv else 2
    name, rest = argv[0], argv[1:]
    if name not in BENCHMARKS:
        print(f"error: unknown benchmark {name!r}; choose one of {', '.join(BENCHMARKS)}", file=sys.stderr)
        return 2
    module = importlib.import_module(BENCHMARKS[name][0])
    return int(module.main(rest) or 0)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
