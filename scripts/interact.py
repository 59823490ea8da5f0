"""Interactive NS-MAN with the simulated Panda: ``python scripts/interact.py [key=value ...]``.

Shows the scene (the robot camera's view written to ``<out>/scene.png``, the detections listed),
takes an instruction, parses and executes it with NSMAN on the robot's perceived scene and, when a
step fails, says which and why and asks back (:class:`nsman.interact.Dialogue`); a completed action
is carried out by the robot and the physical result reported. Lines: an instruction or an answer;
``:scene [seed]`` new scene, ``:trace`` the last trace, ``:quit``.

Arguments: ``ckpt_dir`` (checkpoints/mini), ``parser`` (another parser checkpoint), ``seed`` (0), ``scene`` (scattered | crowded),
``robot`` (true: execute actions; false: only answer), ``script`` (a file of user lines: a scripted
dialogue, echoed), ``out`` (outputs/interact).

Python API: ``Dialogue(model, perceived_scene, act=env.execute).say("pick up the soda")``.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("HF_HUB_OFFLINE", "1")

from nsman.checkpoint import ConfigError, exit_on_input_error  # noqa: E402


def parse_args(argv: list[str]) -> dict:
    """key=value arguments; a bad one is a ConfigError naming it before anything is loaded."""
    args = {"ckpt_dir": "checkpoints/mini", "parser": None, "seed": "0", "scene": "scattered", "robot": "true", "script": None,
            "out": "outputs/interact"}
    for a in argv:
        k, eq, v = a.partition("=")
        if not eq or k not in args:
            raise ConfigError(f"interact: expected key=value with key in {', '.join(args)}, got {a!r}")
        args[k] = v
    if not args["seed"].isdigit():
        raise ConfigError(f"interact: seed={args['seed']!r}: expected a non-negative integer")
    for k, allowed in {"scene": ("scattered", "crowded"), "robot": ("true", "false")}.items():
        if args[k] not in allowed:
            raise ConfigError(f"interact: {k}={args[k]!r} is not one of {', '.join(allowed)}")
    if args["script"] and not Path(args["script"]).is_file():
        raise ConfigError(f"interact: script={args['script']}: no such file")
    return args


def main(argv: list[str] | None = None) -> int:
    with exit_on_input_error():  # a bad argument or a missing checkpoint: one line, exit 2
        return run(parse_args(sys.argv[1:] if argv is None else argv))


def run(args: dict) -> int:
    import imageio.v2 as iio

    from nsman.interact import Dialogue
    from nsman.robot.env import TabletopEnv
    from nsman.robot.trials import load_model

    model, enc_cfg, parser_ckpt = load_model(args["ckpt_dir"], parser=args["parser"])
    print(f"parser: {parser_ckpt}")
    env = TabletopEnv(encoder_cfg=enc_cfg)
    out = Path(args["out"])
    out.mkdir(parents=True, exist_ok=True)

    def new_scene(seed: int):
        env.reset(seed=seed, options={"scene": args["scene"], "work_pose": False})
        perceived, rgb, _ = env.perceive(scene_id=f"interact_{seed}")
        iio.imwrite(out / "scene.png", rgb)
        print(f"scene {seed} ({args['scene']}): {len(perceived)} objects detected; the robot's view: {out / 'scene.png'}")
        for o in perceived.objects:
            (x, y, _z), _ = perceived.workspace.metric_box(o.box)
            print(f"  object {o.id}: at x={x:+.2f} m, y={y:.2f} m")
        return perceived

    def act(req, scene):
        if args["robot"] != "true":
            return None
        outcome = env.execute(req, scene)
        env.skills.to_observe_pose()
        return outcome

    perceived = new_scene(int(args["seed"]))
    dialogue = Dialogue(model, perceived, act=act)
    lines = Path(args["script"]).read_text().splitlines() if args["script"] else None
    last = None
    while True:
        if lines is not None:
            if not lines:
                break
            text = lines.pop(0).strip()
            print(f"you> {text}")
        else:
            try:
                text = input("you> ").strip()
            except EOFError:
                break
        if not text:
            continue
        if text in (":quit", ":q"):
            break
        if text.startswith(":scene"):
            parts = text.split()
            if len(parts) > 1 and not parts[1].isdigit():  # was a ValueError that ended the session
                print(f"robot> :scene takes a seed (a non-negative integer), got {parts[1]!r}")
                continue
            perceived = new_scene(int(parts[1]) if len(parts) > 1 else int(args["seed"]) + 1)
            dialogue.reset(perceived)
            continue
        if text == ":trace":
            print(last.result.format_trace() if last is not None and last.result is not None else "(no trace yet)")
            continue
        last = dialogue.say(text)
        if last.program is not None:
            print(f"      program: {last.program}")
        print(f"robot> {last.text}")
    env.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
