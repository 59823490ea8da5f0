"""Issue 17: generate_questions refuses bad counts, an output directory and repeated scene ids up front."""

import subprocess
import sys
from pathlib import Path

import pytest

from nsman.checkpoint import ConfigError
from nsman.questions.generate import generate_questions
from nsman.scene.io import SceneValidationError, save_scene

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("scenes, per_scene, message", [
    ("sampled:-3", 5, r"scenes: 'sampled:-3': expected sampled:<N> with N a positive integer"),
    ("sampled:abc", 5, r"scenes: 'sampled:abc': expected sampled:<N>"),
    ("sampled:2", -1, r"per_scene: expected a positive integer, got -1"),
    ("sampled:2", 0, r"per_scene: expected a positive integer, got 0"),
])
def test_generate_questions_with_negative_counts_is_a_config_error(tmp_path, scenes, per_scene, message):
    out = tmp_path / "q.jsonl"
    with pytest.raises(ConfigError, match=message):
        generate_questions(scenes, out, per_scene=per_scene, progress=False)
    assert not out.exists()  # no empty file


def test_generate_questions_out_a_directory_fails_before_the_work(tmp_path, monkeypatch):
    import nsman.questions.generate as gen

    monkeypatch.setattr(gen, "sampled_scenes", lambda *a: pytest.fail("generated before checking out"))
    with pytest.raises(ConfigError, match=rf"out: {tmp_path} is a directory"):
        generate_questions("sampled:2", tmp_path, per_scene=2, progress=False)


def test_two_scene_dirs_with_the_same_scene_id_are_named(tmp_path, toy_scene):
    save_scene(toy_scene, tmp_path / "scenes" / "a" / "scene.json")
    save_scene(toy_scene, tmp_path / "scenes" / "b" / "scene.json")
    with pytest.raises(SceneValidationError, match=r"b/scene.json: scene_id .* is also the scene_id of .*a/scene.json"):
        generate_questions(tmp_path / "scenes", tmp_path / "q.jsonl", per_scene=2, progress=False)


def test_generate_questions_script_negative_count_one_line_exit_2(tmp_path):
    r = subprocess.run([sys.executable, "scripts/generate_questions.py", "scenes=sampled:-3", f"out={tmp_path / 'q.jsonl'}"],
                       cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.strip().startswith("error: scenes: 'sampled:-3'") and "\n" not in r.stderr.strip()
    assert not (tmp_path / "q.jsonl").exists()
