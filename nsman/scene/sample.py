"""Symbolic layout sampler: random non-overlapping tabletop layouts of catalogue objects.

Each object gets a random yaw; its footprint is the axis-aligned box of the rotated extents.
``scattered`` spreads objects over the placement area with a clear gap; ``crowded`` packs them into
a smaller central region with little gap. ``distractors`` forces objects that share an attribute
(category, colour or material) with an object already chosen, so that referring expressions need
more than one concept to be unique. The MuJoCo renderer places meshes at the sampled poses and
re-measures the boxes after physics settling.

CLI: ``python -m nsman.scene.sample --n-objects 8 --seed 0 --out scene.json``
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass

import numpy as np

from nsman.domain.catalogue import Catalogue, Instance, synhots
from nsman.scene.graph import SceneGraph, SceneObject, Workspace


@dataclass(frozen=True)
class LayoutConfig:
    n_objects: int = 8
    mode: str = "scattered"  # scattered | crowded
    distractors: int = 2  # objects forced to share an attribute with an earlier one
    # placement area in metres (robot-base frame): x in [-half_x, half_x], y in [y_min, y_max]
    half_x: float = 0.42
    y_min: float = 0.12
    y_max: float = 0.64
    max_tries: int = 200

    def __post_init__(self) -> None:
        if self.mode not in ("scattered", "crowded"):
            raise ValueError(f"mode: {self.mode!r} is not one of scattered, crowded")
        if self.n_objects < 1:
            raise ValueError(f"n_objects: must be at least 1, got {self.n_objects}")


MODE_PARAMS = {  # (fraction of the placement area used, gap between footprints in metres)
    "scattered": (1.0, 0.03),
    "crowded": (0.72, 0.005),
}
ATTRIBUTES = ("category", "color", "material")


class LayoutError(RuntimeError):
    pass


def choose_instances(rng: np.random.Generator, catalogue: Catalogue, n: int, distractors: int) -> list[Instance]:
    """n distinct instances; ``distractors`` of them share an attribute with an earlier pick."""
    pool = list(catalogue)
    if n > len(pool):
        raise LayoutError(f"n_objects: {n} exceeds the {len(pool)} instances of catalogue {catalogue.name!r}")
    chosen: list[Instance] = []
    n_free = max(1, n - max(0, distractors))
    for i in rng.permutation(len(pool))[:n_free]:
        chosen.append(pool[i])
    while len(chosen) < n:
        names = {c.name for c in chosen}
        rest = [p for p in pool if p.name not in names]
        anchor = chosen[rng.integers(len(chosen))]
        attr = ATTRIBUTES[rng.integers(len(ATTRIBUTES))]
        same = [p for p in rest if getattr(p, attr) == getattr(anchor, attr)]
        cands = same or rest
        chosen.append(cands[rng.integers(len(cands))])
    order = rng.permutation(len(chosen))
    return [chosen[i] for i in order]


def footprint(inst: Instance, yaw: float) -> tuple[float, float]:
    """World-axis-aligned extents (x, y) of the instance rotated by yaw about z."""
    lx, ly, _ = inst.dims
    c, s = abs(math.cos(yaw)), abs(math.sin(yaw))
    return lx * c + ly * s, lx * s + ly * c


def place(
    rng: np.random.Generator, instances: list[Instance], cfg: LayoutConfig, grow: float = 0.0
) -> list[tuple[float, float, float, float, float]]:
    """Rejection-sample (x, y, yaw, ex, ey) per instance with non-overlapping footprints.

    ``grow`` widens the used fraction of the placement area (retries of a crowded layout that did not fit).
    """
    frac, gap = MODE_PARAMS[cfg.mode]
    frac = min(1.0, frac + grow)
    cx, cy = 0.0, (cfg.y_min + cfg.y_max) / 2
    hx, hy = cfg.half_x * frac, (cfg.y_max - cfg.y_min) / 2 * frac
    placed: list[tuple[float, float, float, float, float]] = []
    # biggest first: they are the hardest to fit
    for inst in sorted(instances, key=lambda i: -i.dims[0] * i.dims[1]):
        for _ in range(cfg.max_tries):
            yaw = float(rng.uniform(0, math.pi))
            ex, ey = footprint(inst, yaw)
            if ex / 2 > hx or ey / 2 > hy:
                continue
            x = float(rng.uniform(cx - hx + ex / 2, cx + hx - ex / 2))
            y = float(rng.uniform(cy - hy + ey / 2, cy + hy - ey / 2))
            if all(
                abs(x - px) >= (ex + pex) / 2 + gap or abs(y - py) >= (ey + pey) / 2 + gap
                for px, py, _, pex, pey in placed
            ):
                placed.append((x, y, yaw, ex, ey))
                break
        else:
            raise LayoutError(f"could not place {inst.name} after {cfg.max_tries} tries")
    order = sorted(range(len(instances)), key=lambda i: -instances[i].dims[0] * instances[i].dims[1])
    by_inst = [None] * len(instances)
    for slot, i in enumerate(order):
        by_inst[i] = placed[slot]
    return by_inst  # type: ignore[return-value]


def sample_layout(
    rng: np.random.Generator | int,
    cfg: LayoutConfig | None = None,
    catalogue: Catalogue | None = None,
    workspace: Workspace | None = None,
    scene_id: str = "",
) -> SceneGraph:
    """A random SceneGraph whose objects rest upright on the table at non-overlapping poses."""
    rng = np.random.default_rng(rng)
    cfg = cfg or LayoutConfig()
    catalogue = catalogue or synhots()
    workspace = workspace or Workspace()
    for attempt in range(20):
        instances = choose_instances(rng, catalogue, cfg.n_objects, cfg.distractors)
        try:
            poses = place(rng, instances, cfg, grow=0.03 * attempt)
            break
        except LayoutError:
            continue
    else:
        raise LayoutError(f"no layout of {cfg.n_objects} objects in mode {cfg.mode!r} after 20 attempts")
    objects = []
    for k, (inst, (x, y, yaw, ex, ey)) in enumerate(zip(instances, poses), 1):
        lz = inst.dims[2]
        box = workspace.normalise_box((x, y, lz / 2), (ex, ey, lz))
        objects.append(
            SceneObject(
                id=k,
                instance=inst.name,
                category=inst.category,
                color=inst.color,
                material=inst.material,
                box=box,  # type: ignore[arg-type]
                pose=(x, y, lz / 2, yaw),
            )
        )
    return SceneGraph(objects=tuple(objects), workspace=workspace, scene_id=scene_id)


def main(argv: list[str] | None = None) -> int:
    from nsman.scene.io import save_scene

    ap = argparse.ArgumentParser(prog="python -m nsman.scene.sample", description=__doc__.split("\n\n")[0])
    ap.add_argument("--n-objects", type=int, default=8)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--mode", choices=["scattered", "crowded"], default="scattered")
    ap.add_argument("--distractors", type=int, default=2)
    ap.add_argument("--out", required=True, help="where to write scene.json")
    args = ap.parse_args(argv)
    try:
        cfg = LayoutConfig(n_objects=args.n_objects, mode=args.mode, distractors=args.distractors)
        scene = sample_layout(args.seed, cfg, scene_id=f"sample_{args.seed:06d}")
        save_scene(scene, args.out)
    except (LayoutError, ValueError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"wrote {args.out}: {len(scene)} objects ({', '.join(o.instance for o in scene.objects)})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
