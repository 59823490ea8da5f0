import json
import subprocess
import sys

import pytest

from nsman.dsl.__main__ import main
from nsman.scene.io import save_scene


@pytest.fixture
def scene_file(tmp_path, toy_scene):
    p = tmp_path / "scene.json"
    save_scene(toy_scene, p)
    return p


def test_answer_exit_0(scene_file, capsys):
    assert main(["--scene", str(scene_file), "--program", "scene filter_color[blue] unique query_category"]) == 0
    out = capsys.readouterr().out
    assert "step  3  query_category" in out and out.strip().endswith("answer: soda_can")


def test_failure_exit_3(scene_file, capsys):
    assert main(["--scene", str(scene_file), "--program", "scene filter_color[red] unique query_category"]) == 3
    assert "FAILED step 2 `unique`: 2 objects match 'red' (ids 1, 3)" in capsys.readouterr().out


def test_json_output(scene_file, capsys):
    assert main(["--scene", str(scene_file), "--program", "scene filter_color[red] count", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["answer"] == 2


@pytest.mark.parametrize("args, message", [
    (["--scene", "MISSING", "--program", "scene count"], "no such file"),
    (["--program", "scene filter_colr[red] count"], "--program: step 1 'filter_colr': unknown primitive"),
    (["--program", ""], "--program: empty program"),
])
def test_bad_input_exit_2_one_line(scene_file, tmp_path, args, message):
    args = [a.replace("MISSING", str(tmp_path / "missing.json")) for a in args]
    if "--scene" not in args:
        args = ["--scene", str(scene_file), *args]
    proc = subprocess.run([sys.executable, "-m", "nsman.dsl", *args], capture_output=True, text=True)
    assert proc.returncode == 2
    assert message in proc.stderr
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


def test_malformed_json_exit_2(tmp_path):
    bad = tmp_path / "scene.json"
    bad.write_text("{not json")
    proc = subprocess.run([sys.executable, "-m", "nsman.dsl", "--scene", str(bad), "--program", "scene count"],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "scene.json: malformed JSON" in proc.stderr and "Traceback" not in proc.stderr
