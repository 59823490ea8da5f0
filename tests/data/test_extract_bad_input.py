"""Issue 17: feature extraction names a bad input in one line (exit 2) and never caches a split short."""

import json
import shutil

import cv2
import numpy as np
import pytest
from omegaconf import OmegaConf

from nsman.data.extract import extract_split, run
from nsman.scene.camera import Camera
from nsman.scene.dataset import ImageError, scene_dir
from nsman.scene.io import SceneValidationError, save_scene


class NeverCalled:
    def encode(self, *a, **k):
        raise AssertionError("the encoder ran on a bad scene")


def _dataset(root, toy_scene, n=2):
    cam = Camera()
    (root / "meta.json").parent.mkdir(parents=True, exist_ok=True)
    (root / "meta.json").write_text(json.dumps({"name": "t", "camera": cam.to_meta(), "splits": {"train": n}}))
    for i in range(n):
        d = scene_dir(root, "train", f"train_{i:06d}")
        d.mkdir(parents=True)
        cv2.imwrite(str(d / "rgb.png"), np.zeros((cam.height, cam.width, 3), np.uint8))
        cv2.imwrite(str(d / "depth.png"), np.full((cam.height, cam.width), 500, np.uint16))
        cv2.imwrite(str(d / "mask.png"), np.zeros((cam.height, cam.width), np.uint8))
        save_scene(toy_scene, d / "scene.json")
    return root


def _cfg(root):
    return OmegaConf.create({"dataset_dir": str(root), "splits": ["train"], "encoder": "cnn", "segmentation": "gt",
                             "threads": 1, "progress": False})


def test_extract_with_a_scene_dir_deleted_exits_2_naming_it(tmp_path, toy_scene, monkeypatch, capsys):
    root = _dataset(tmp_path / "ds", toy_scene, n=3)
    shutil.rmtree(scene_dir(root, "train", "train_000001"))
    err = _run_one_line(_cfg(root), monkeypatch, capsys)
    assert "meta.json records 3 scenes; missing ['train_000001']" in err


class StubEncoder:
    """What run() reads of a SceneEncoder before the first scene; encoding fails the test."""

    encoder = type("E", (), {"dim": 8, "crop_size": 32})()
    spec = type("S", (), {"cell": 0.004, "crop": 48})()

    def __init__(self, *a, **k):
        pass

    def encode(self, *a, **k):
        raise AssertionError("the encoder ran on a bad scene")


def _run_one_line(cfg, monkeypatch, capsys) -> str:
    import nsman.data.extract as extract

    monkeypatch.setattr(extract, "SceneEncoder", StubEncoder)
    with pytest.raises(SystemExit) as e:
        run(cfg)
    assert e.value.code == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and err.startswith("error: ")
    return err


def test_extract_on_a_truncated_png_exits_2_naming_the_file(tmp_path, toy_scene, monkeypatch, capsys):
    root = _dataset(tmp_path / "ds", toy_scene, n=1)
    png = scene_dir(root, "train", "train_000000") / "rgb.png"
    png.write_bytes(png.read_bytes()[:40])
    err = _run_one_line(_cfg(root), monkeypatch, capsys)
    assert "train_000000/rgb.png: cannot decode" in err
    with pytest.raises(ImageError):  # the same error, from the split reader
        extract_split(NeverCalled(), root, "train", Camera(), {}, progress=False)


@pytest.mark.parametrize("content", [None, bytes(range(256))])
def test_extract_on_a_missing_or_binary_scene_json_exits_2_naming_the_file(tmp_path, toy_scene, monkeypatch, capsys,
                                                                            content):
    root = _dataset(tmp_path / "ds", toy_scene, n=1)
    sj = scene_dir(root, "train", "train_000000") / "scene.json"
    sj.unlink() if content is None else sj.write_bytes(content)
    err = _run_one_line(_cfg(root), monkeypatch, capsys)
    assert "train_000000/scene.json: " + ("no such file" if content is None else "not UTF-8 text") in err
    with pytest.raises(SceneValidationError):
        extract_split(NeverCalled(), root, "train", Camera(), {}, progress=False)
