"""The main job, at mini scale: ``make demo``.

For now (foundation): sample a tabletop scene, print its objects and relations, run a few programs
on the SymbolicBackend and print their traces, including failures explained step by step. Later
stages grow this into generate -> train -> evaluate.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from nsman.domain.spatial import RELATIONS  # noqa: E402
from nsman.dsl import execute  # noqa: E402
from nsman.scene.sample import LayoutConfig, sample_layout  # noqa: E402


def main() -> int:
    scene = sample_layout(0, LayoutConfig(n_objects=8, mode="scattered", distractors=3), scene_id="demo_000000")
    print(f"Scene {scene.scene_id}: {len(scene)} objects (boxes normalised to the workspace, robot-base frame)\n")
    print(f"{'id':>3}  {'instance':<22}{'category':<11}{'colour':<8}{'material':<10}  x      y      lx     ly")
    for o in scene.objects:
        x, y, _, lx, ly, _ = o.box
        print(f"{o.id:>3}  {o.instance:<22}{o.category:<11}{o.color:<8}{o.material:<10}  {x:+.2f}  {y:.2f}   {lx:.2f}   {ly:.2f}")
    print("\nrelation pairs: " + ", ".join(f"{r} {int(scene.relation(r).sum())}" for r in RELATIONS))

    cats = [o.category for o in scene.objects]
    colours = [o.color for o in scene.objects]
    o1, o2 = [o for o in scene.objects if cats.count(o.category) == 1][:2]
    lone_colour = next(o.color for o in scene.objects if colours.count(o.color) == 1)
    twin = next(o.category for o in scene.objects if cats.count(o.category) > 1)
    programs = [
        ("How many objects are there?", "scene count"),
        (f"What colour is the {o1.category}?", f"scene filter_category[{o1.category}] unique query_color"),
        (f"Is there anything left of the {o2.color} {o2.category}?",
         f"scene filter_category[{o2.category}] filter_color[{o2.color}] unique relate[left] exist"),
        ("What is the leftmost object?", "scene locate[leftmost] query_category"),
        (f"How many things are closer to the {o1.category} than to the {o2.category}?",
         f"scene filter_category[{o1.category}] unique scene filter_category[{o2.category}] unique hyper_relate[closer] count"),
        (f"Grasp the {lone_colour} thing.", f"scene filter_color[{lone_colour}] unique grasp"),
        (f"Grasp the {twin}.  (ill-posed: the executor explains why)", f"scene filter_category[{twin}] unique grasp"),
    ]
    for question, text in programs:
        print(f"\n> {question}\n  program: {text}")
        result = execute(text, scene)
        print("  " + result.format_trace(scene).replace("\n", "\n  "))
    return 0


if __name__ == "__main__":
    sys.exit(main())
