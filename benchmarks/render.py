"""Render benchmark: ``python scripts/benchmark.py render [--scenes N] [--objects K] [--no-shadows]``.

Scenes per second of the whole per-scene pipeline (layout sampling, physics settling, RGB + depth +
segmentation rendering, 3D boxes, 2D boxes, grasp annotation; no disk writes) on one process, at
320x240 and 640x480, with the time split into its stages.
"""

from __future__ import annotations

import argparse
import time

from nsman.scene.sample import LayoutConfig, sample_layout
from nsman.world import render as R


def _bench(width: int, height: int, n: int, k: int, shadows: bool) -> dict[str, float]:
    t0 = time.perf_counter()
    r = R.SceneRenderer(R.RenderConfig(width=width, height=height, shadows=shadows))
    build = time.perf_counter() - t0
    lays = [sample_layout(s, LayoutConfig(n_objects=k, mode="crowded" if s % 3 == 0 else "scattered")) for s in range(n + 1)]
    r.render(lays[0])  # warm-up
    settle = images = total = 0.0
    for lay in lays[1:]:
        a = time.perf_counter()
        r.render(lay)
        total += time.perf_counter() - a
        # stage split, measured again on the same layout
        a = time.perf_counter()
        r.settle(lay)
        b = time.perf_counter()
        r._images()
        c = time.perf_counter()
        settle += b - a
        images += c - b
    r.close()
    return {"build_s": build, "scene_ms": 1000 * total / n, "settle_ms": 1000 * settle / n,
            "render_ms": 1000 * images / n, "annotate_ms": 1000 * max(0.0, total - settle - images) / n,
            "scenes_per_s": n / total}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python scripts/benchmark.py render", description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", type=int, default=20)
    ap.add_argument("--objects", type=int, default=8)
    ap.add_argument("--no-shadows", action="store_true")
    args = ap.parse_args(argv)
    import mujoco  # after nsman.world.render, which defaults MUJOCO_GL before MuJoCo's first import

    print(f"MuJoCo {mujoco.__version__}, {args.objects} objects per scene, {args.scenes} scenes per size, "
          f"shadows {'off' if args.no_shadows else 'on'}, one process")
    print(f"{'size':>9} {'scenes/s':>9} {'ms/scene':>9} {'settle':>8} {'render':>8} {'annotate':>9} {'build s':>8}")
    for w, h in ((320, 240), (640, 480)):
        s = _bench(w, h, args.scenes, args.objects, not args.no_shadows)
        print(f"{w}x{h:<5} {s['scenes_per_s']:9.2f} {s['scene_ms']:9.1f} {s['settle_ms']:8.1f} {s['render_ms']:8.1f} "
              f"{s['annotate_ms']:9.1f} {s['build_s']:8.2f}")
    return 0
