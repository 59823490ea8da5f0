"""Our free-form instruction set (``nsman/robot/data/freeform.json``: 56 hand-written instructions on 5
hand-placed scenes, outside the templates), evaluated separately from the template trials.

``python -m nsman.robot.freeform [ckpt_dir=checkpoints/mini] [parser=<ckpt>]`` prints, per task:
parsing accuracy (program equal to the gold one up to argument wording), program accuracy (the
predicted program gives the gold action on the ground-truth scene graph: equivalent programs
count) and grounded accuracy (on the robot's perceived scene the action targets the gold objects).
"""

from __future__ import annotations

import json
import sys
from collections import defaultdict
from pathlib import Path

FREEFORM = Path(__file__).with_name("data") / "freeform.json"


def fixed_layout(objects, scene_id: str = "fixed"):
    """A layout from [(instance, x, y, yaw), ...] (catalogue instances, metres in the robot frame)."""
    from nsman.domain.catalogue import synhots
    from nsman.scene.graph import SceneGraph, SceneObject, Workspace

    cat = {i.name: i for i in synhots()}
    ws = Workspace()
    objs = []
    for k, (name, x, y, yaw) in enumerate(objects, 1):
        inst = cat[name]
        lx, ly, lz = inst.dims
        objs.append(SceneObject(id=k, instance=name, category=inst.category, color=inst.color, material=inst.material,
                                box=ws.normalise_box((x, y, lz / 2), (lx, ly, lz)), pose=(x, y, lz / 2, yaw)))
    return SceneGraph(objects=tuple(objs), workspace=ws, scene_id=scene_id)


def load(path: str | Path = FREEFORM) -> dict:
    d = json.loads(Path(path).read_text())
    for i, r in enumerate(d["instructions"]):
        for k in ("scene", "text", "program"):
            if k not in r:
                raise ValueError(f"{path}: instructions[{i}].{k}: missing")
        if r["scene"] not in d["scenes"]:
            raise ValueError(f"{path}: instructions[{i}].scene: unknown scene {r['scene']!r}")
    return d


def task_of(program: str) -> str:
    return program.split()[-1].split("[")[0]


def evaluate(model=None, encoder=None, world=None, path: str | Path = FREEFORM) -> dict:
    """Gold programs are checked on the settled scenes; with a model, its three accuracies per task."""
    from nsman.dsl.answers import target_of
    from nsman.dsl.executor import execute
    from nsman.dsl.program import canonical_program
    from nsman.robot.trials import detection_to_gt
    from nsman.robot.world import RobotConfig, RobotWorld

    d = load(path)
    w = world or RobotWorld(RobotConfig())
    rows = defaultdict(lambda: {"n": 0, "parse": 0, "program": 0, "grounded": 0})
    bad = []
    by_scene = defaultdict(list)
    for r in d["instructions"]:
        by_scene[r["scene"]].append(r)
    for sid, items in by_scene.items():
        gt = w.render(fixed_layout(d["scenes"][sid], sid))
        perceived, d2g = None, {}
        if model is not None:
            rgb, depth = w.observe()
            perceived = encoder.encode(rgb, depth, w.camera, scene_id=sid)
            d2g = detection_to_gt(perceived, gt.mask, gt.scene.ids)
        for r in items:
            g = execute(r["program"], gt.scene, trace=False)
            if not g.ok:
                bad.append((sid, r["text"], str(g.failure)))
                continue
            gold = g.answer_json()
            row = rows[task_of(r["program"])]
            row["n"] += 1
            if model is None:
                continue
            res = model.answer(perceived, r["text"])
            prog = None if res.program is None else str(res.program)
            row["parse"] += prog is not None and canonical_program(prog) == canonical_program(r["program"])
            if prog is not None:
                p = execute(prog, gt.scene, trace=False)
                ok_prog = p.ok and target_of(p.answer_json()) == target_of(gold) if isinstance(p.answer_json(), dict) else False
                row["program"] += bool(ok_prog)
                act = res.action
                if ok_prog and act is not None:
                    mapped = {**act.to_json(), "targets": [d2g.get(t, -1) for t in act.targets]}
                    row["grounded"] += target_of(mapped) == target_of(gold)
    return {"rows": dict(rows), "invalid_gold": bad}


def main(argv: list[str] | None = None) -> int:
    import os

    os.environ.setdefault("MUJOCO_GL", "egl")
    from nsman.checkpoint import ConfigError, exit_on_input_error
    from nsman.perception.scene_encoder import SceneEncoder
    from nsman.robot.trials import load_model

    args = {"ckpt_dir": "checkpoints/mini", "parser": None}
    with exit_on_input_error():
        for a in (sys.argv[1:] if argv is None else argv):
            k, sep, v = a.partition("=")
            if k not in args or not sep:
                raise ConfigError(f"python -m nsman.robot.freeform: unknown argument {a!r} (options: ckpt_dir=, parser=)")
            args[k] = v
        model, enc_cfg, parser_ckpt = load_model(args["ckpt_dir"], parser=args["parser"])
        out = evaluate(model, SceneEncoder(enc_cfg))
    print(f"free-form instructions ({FREEFORM}), parser {parser_ckpt}")
    print("| task | n | Pars.Acc | Prog.Acc (GT scene) | Grounded (perceived scene) |\n|---|---|---|---|---|")
    tot = {"n": 0, "parse": 0, "program": 0, "grounded": 0}
    for t, r in sorted(out["rows"].items()):
        for k in tot:
            tot[k] += r[k]
        print(f"| {t} | {r['n']} | {100 * r['parse'] / r['n']:.1f} | {100 * r['program'] / r['n']:.1f} | {100 * r['grounded'] / r['n']:.1f} |")
    print(f"| total | {tot['n']} | {100 * tot['parse'] / tot['n']:.1f} | {100 * tot['program'] / tot['n']:.1f} | "
          f"{100 * tot['grounded'] / tot['n']:.1f} |")
    if out["invalid_gold"]:
        print("invalid gold programs:", out["invalid_gold"])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
