"""The robot-table scene source of the web app (nsman.app.reasoning): the app resets the robot's
TabletopEnv, perceives its RGB-D, answers on it, and runs an action in the simulator with a
VideoRecorder (a GIF of more than one frame and the SkillOutcome); an action on a dataset scene says
the robot runs on robot-table scenes. The tiny run's grounders read synthetic features, so with them
the robot table gets GT perception and a given ActionRequest; the mini checkpoints (``make demo``),
where present, run the whole path: perceive, ask, act."""

from __future__ import annotations

import json
import os

os.environ.setdefault("MUJOCO_GL", "egl")

from pathlib import Path  # noqa: E402

import pytest  # noqa: E402

from nsman.app.reasoning import ROBOT_NOTE, Reasoner  # noqa: E402
from nsman.dsl.executor import ActionRequest  # noqa: E402

MINI = Path(__file__).resolve().parents[2] / "checkpoints" / "mini"
MINI_DATA = Path(__file__).resolve().parents[2] / "data" / "mini"


def n_frames(path) -> int:
    import imageio.v2 as iio

    return len(iio.mimread(path))


@pytest.fixture(scope="module")
def reasoner(tiny_run):
    data, ckpts, _ = tiny_run
    return Reasoner(ckpts, data)


@pytest.fixture(scope="module")
def table(reasoner):
    return reasoner.robot_scene(0, "scattered")


def test_an_action_on_a_dataset_scene_says_the_robot_runs_on_robot_tables(reasoner, tiny_run):
    data, _, _ = tiny_run
    recs = [json.loads(line) for line in (data / "questions" / "val.jsonl").read_text().splitlines() if line.strip()]
    for r in recs:
        if r["task"] in ("grasp", "pick_and_place", "sort"):
            scene = reasoner.dataset_scene("val", r["scene_id"])
            view = reasoner.ask(scene, r["question"])
            if view.ok and view.kind == "action":
                break
    else:
        pytest.skip("the tiny model answered no val action question")
    assert view.action is None and view.note == ROBOT_NOTE and "robot-table scenes" in view.note
    run = reasoner.run_on_robot(scene, ActionRequest("grasp", (1,)))
    assert not run.ok and run.video is None and "robot-table scenes" in run.message


def test_the_robot_table_is_reset_and_perceived(reasoner, table):
    assert table.key == "robot/scattered_0" and table.robot is not None
    assert table.rgb.shape == (240, 320, 3) and table.mask.shape == (240, 320)
    assert len(table.robot.perceived) >= 3 and set(table.mask.ravel()) - {0} <= {o.id for o in table.robot.perceived.objects}
    # synthetic grounders cannot read the camera image: said, and GT perception (the simulator's graph) works
    assert table.neural is None and "synthetic" in table.neural_error
    assert table.robot.gt_view is not None and len(table.robot.gt_view.gt) >= len(table.robot.gt_to_det) >= 3
    view = reasoner.ask(table, "how many objects are there?")
    assert not view.ok and "synthetic" in view.message
    again = reasoner.robot_scene(0, "scattered")  # the same seed gives the same table
    assert len(again.robot.perceived) == len(table.robot.perceived)
    for seed, mode in ((-1, "scattered"), ("x", "scattered"), (0, "messy")):
        with pytest.raises(ValueError):
            reasoner.robot_scene(seed, mode)


def test_an_action_runs_on_the_robot_with_a_video(reasoner, table, tmp_path):
    oid = table.robot.perceived.objects[0].id
    run = reasoner.run_on_robot(table, ActionRequest("grasp", (oid,)), "pick it up", f"grasp({oid})", tmp_path)
    assert run.video is not None and Path(run.video).parent == tmp_path and Path(run.video).suffix == ".gif"
    assert run.frames > 1 and n_frames(run.video) > 1  # (a GIF merges the repeated still frames)
    assert run.message.startswith("✓ success") if run.ok else "failed" in run.message
    # the table was acted on: a second run resets it to the same seed first; from another thread, as the
    # page's handlers call it (the env stays on its own thread: MuJoCo's EGL context is per thread)
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(1) as pool:
        run2 = pool.submit(reasoner.run_on_robot, table, ActionRequest("grasp", (oid,)), "pick it up", "", tmp_path).result()
    assert "internal error" not in run2.message, run2.message
    assert run2.video is not None and run2.frames > 1
    none = reasoner.run_on_robot(table, None)
    assert not none.ok and "no action" in none.message


@pytest.mark.skipif(not (MINI / "grounders.ckpt").is_file() or not (MINI_DATA / "meta.json").is_file(),
                    reason="needs the make demo checkpoints (checkpoints/mini, data/mini): the tiny run's synthetic "
                           "grounders cannot perceive the robot's camera image")
def test_the_mini_model_perceives_answers_and_acts_on_the_robot_table(tmp_path):
    r = Reasoner(MINI, MINI_DATA)
    assert r.grounders_error is None, r.grounders_error
    table = r.robot_scene(0, "scattered")
    assert table.neural is table.robot.perceived and table.neural_error is None
    count = r.ask(table, "How many objects are there?")
    assert count.ok and count.kind == "answer" and count.action is None
    view = r.ask(table, "pick up the mug")
    assert view.ok and view.kind == "action" and view.action is not None and view.action.action == "grasp"
    assert "Run on the robot" in view.note and len(view.steps) >= 3
    run = r.run_on_robot(table, view.action, view.query, view.program, tmp_path)
    assert run.video is not None and run.frames > 1 and n_frames(run.video) > 1
    assert run.ok == run.message.startswith("✓"), run.message
