import json

import pytest

from nsman.scene.graph import Grasp, SceneGraph
from nsman.scene.io import SceneValidationError, load_scene, save_scene, scene_from_dict, scene_to_dict
from nsman.scene.sample import LayoutConfig, sample_layout


def test_json_round_trip(tmp_path, toy_scene):
    obj = toy_scene.objects[0]
    scene = SceneGraph(
        objects=(obj.__class__(**{**obj.__dict__, "bbox2d": (1.0, 2.0, 30.0, 40.0),
                                  "grasp": Grasp(10.0, 20.0, 0.5, 0.04, 0.9, (0.1, 0.2, 0.05))}),
                 *toy_scene.objects[1:]),
        scene_id="toy",
    )
    p = tmp_path / "scene.json"
    save_scene(scene, p)
    back = load_scene(p)
    assert back == scene
    assert (back.relations == scene.relations).all()


def test_sampled_scene_round_trip(tmp_path):
    scene = sample_layout(3, LayoutConfig(n_objects=9, mode="crowded"))
    save_scene(scene, tmp_path / "s.json")
    assert load_scene(tmp_path / "s.json") == scene


@pytest.mark.parametrize("mutate, message", [
    (lambda d: d["objects"][1].__setitem__("box", [0, 0, 0, 1, 1]), r"objects\[1\]\.box: expected a list of 6 numbers, got 5"),
    (lambda d: d["objects"][0].__setitem__("box", [0, 0, 0, 1, "x", 1]), r"objects\[0\]\.box\[4\]: expected a finite number"),
    (lambda d: d["objects"][2].pop("color"), r"objects\[2\]\.color: expected a non-empty string"),
    (lambda d: d["objects"][2].__setitem__("id", 1), r"objects\[2\]\.id: duplicate id 1"),
    (lambda d: d["objects"][0].__setitem__("id", -3), r"objects\[0\]\.id: expected a positive integer"),
    (lambda d: d["objects"][0].__setitem__("box", [0, 0, 0, 0.1, 0.0, 0.1]), r"objects\[0\]\.box: sizes"),
    (lambda d: d["objects"][3].__setitem__("grasp", {"u": 1, "v": 2, "angle": 0, "width": 0.1}), r"objects\[3\]\.grasp\.quality: missing"),
    (lambda d: d.__setitem__("objects", {}), r"objects: expected a list"),
    (lambda d: d.__setitem__("version", 99), r"version: unsupported"),
])
def test_validation_names_the_bad_field(toy_scene, mutate, message):
    d = json.loads(json.dumps(scene_to_dict(toy_scene)))
    mutate(d)
    with pytest.raises(SceneValidationError, match=message):
        scene_from_dict(d, source="x.json")


def test_load_errors_name_the_file(tmp_path):
    with pytest.raises(SceneValidationError, match="nope.json: no such file"):
        load_scene(tmp_path / "nope.json")
    bad = tmp_path / "bad.json"
    bad.write_text('{"objects": [}')
    with pytest.raises(SceneValidationError, match=r"bad.json: malformed JSON at line 1"):
        load_scene(bad)


def test_save_is_atomic(tmp_path, toy_scene, monkeypatch):
    p = tmp_path / "scene.json"
    save_scene(toy_scene, p)
    before = p.read_text()

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr("nsman.scene.io.os.replace", boom)
    with pytest.raises(OSError):
        save_scene(SceneGraph(objects=toy_scene.objects[:2]), p)
    assert p.read_text() == before
    assert [f.name for f in tmp_path.iterdir()] == ["scene.json"]  # no temp file left behind
