"""Benchmarks (not tests), run by ``python scripts/benchmark.py <name> [options]``.

Tooling above the ``nsman`` package: a benchmark may import any layer of it. Each one is a module
here with ``main(argv) -> int``; :data:`BENCHMARKS` names them for the dispatcher.
"""

BENCHMARKS: dict[str, str] = {  # module benchmarks.<name> -> what it measures
    "executor": "symbolic executor: executions per second over random well-typed programs",
    "questions": "question engine: questions generated per second",
    "render": "MuJoCo renderer: scenes per second at 320x240 and 640x480",
    "features": "visual encoders: crops per second, fp32 and bf16",
    "inference": "parse + execute: queries per second and p50/p95 latency",
    "end_to_end": "new scene from RGB-D + NSMAN.answer (neural, beam): ms per scene + query, queries/s",
    "prior": "the program prior's settings, one query at a time: parse ms p50 / p95 / mean, beams consulted",
}
