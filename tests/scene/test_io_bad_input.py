"""Issue 17: bad scene files end in one SceneValidationError naming the file / field, never a traceback."""

import json
import os
import stat

import pytest

from nsman.scene.io import (
    SceneValidationError,
    atomic_write_text,
    load_scene,
    save_scene,
    scene_from_dict,
    scene_to_dict,
)


def _dict(scene):
    return json.loads(json.dumps(scene_to_dict(scene)))


def test_non_utf8_scene_json_names_the_file(tmp_path, toy_scene):
    p = tmp_path / "scene.json"
    save_scene(toy_scene, p)
    p.write_bytes(p.read_bytes().replace(b'"id"', b'"\xff\xfeid"', 1))
    with pytest.raises(SceneValidationError, match=r"scene.json: not UTF-8 text"):
        load_scene(p)


def test_binary_scene_json_names_the_file(tmp_path):
    p = tmp_path / "scene.json"
    p.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(SceneValidationError, match=r"scene.json: "):
        load_scene(p)


def test_huge_int_in_box_names_the_field(toy_scene):
    d = _dict(toy_scene)
    d["objects"][0]["box"][0] = 10 ** 400
    with pytest.raises(SceneValidationError, match=r"objects\[0\]\.box\[0\]: expected a finite number, got a 401-digit"):
        scene_from_dict(d, source="x.json")


def test_5000_digit_number_names_the_file(tmp_path):
    p = tmp_path / "scene.json"
    p.write_text('{"objects": [{"id": 1, "box": [' + "9" * 5000 + ', 0, 0, 1, 1, 1]}]}')
    with pytest.raises(SceneValidationError, match=r"scene.json: malformed JSON: .*digits"):
        load_scene(p)


def test_huge_object_id_names_the_field(toy_scene):
    d = _dict(toy_scene)
    d["objects"][0]["id"] = 10 ** 20
    with pytest.raises(SceneValidationError, match=r"objects\[0\]\.id: expected a positive integer below 2\*\*31"):
        scene_from_dict(d, source="x.json")


def test_deep_json_nesting_names_the_file(tmp_path):
    p = tmp_path / "scene.json"
    p.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(SceneValidationError, match=r"scene.json: malformed JSON: nested too deeply"):
        load_scene(p)


def test_atomic_write_honours_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        atomic_write_text(tmp_path / "a.txt", "x")
        os.umask(0o077)
        atomic_write_text(tmp_path / "b.txt", "x")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "a.txt").stat().st_mode) == 0o644
    assert stat.S_IMODE((tmp_path / "b.txt").stat().st_mode) == 0o600


@pytest.mark.parametrize("field, value, message", [
    ("color", "Red", r"objects\[0\]\.color: 'Red' is not a known color \(did you mean 'red'\?\)"),
    ("category", "unicorn", r"objects\[0\]\.category: 'unicorn' is not a known category \(known: apple, banana"),
    ("material", "adamantium", r"objects\[0\]\.material: 'adamantium' is not a known material"),
])
def test_scene_with_an_unknown_colour_or_category_names_it(toy_scene, field, value, message):
    d = _dict(toy_scene)
    d["objects"][0][field] = value
    with pytest.raises(SceneValidationError, match=message):
        scene_from_dict(d, source="x.json")


def test_scene_with_a_box_centre_at_x_50_names_it(toy_scene):
    d = _dict(toy_scene)
    d["objects"][2]["box"][0] = 50
    with pytest.raises(SceneValidationError, match=r"objects\[2\]\.box: centre x=50 is outside the workspace"):
        scene_from_dict(d, source="x.json")
    d["objects"][2]["box"][0] = 0.55  # just off the table edge: a real layout can do that
    assert scene_from_dict(d).objects[2].box[0] == 0.55
