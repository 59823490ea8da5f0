"""SceneImages: an object's pixels from given images, the scene itself or the dataset folder, in the
scene's object order, and errors that name the scene and how to give its images."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from nsman.data.scene_images import SceneImages, object_masks, split_of
from nsman.scene.dataset import ImageError
from nsman.scene.graph import SceneGraph, SceneObject


def scene(sid: str = "gen_test_000003") -> SceneGraph:
    objs = tuple(SceneObject(i, f"o{i}", "mug", "red", "ceramic", (0, 0.5, 0.1, 0.1, 0.1, 0.1)) for i in (5, 2))
    return SceneGraph(objs, scene_id=sid)


def pixels():
    rgb = np.zeros((8, 10, 3), np.uint8)
    rgb[..., 0] = 9
    ids = np.zeros((8, 10), np.uint8)
    ids[1:3, 1:3] = 2
    ids[5:7, 5:9] = 5
    return rgb, ids


def test_split_of_reads_the_split_off_a_dataset_scene_id():
    assert split_of("gen_test_000003") == "gen_test" and split_of("val_000012") == "val"
    for bad in ("toy", "val_", "_000001", "val_x1"):
        with pytest.raises(ImageError, match="not a dataset scene id"):
            split_of(bad)


def test_masks_follow_the_scene_object_order_from_every_source(tmp_path):
    s = scene()
    rgb, ids = pixels()
    want = np.stack([ids == 5, ids == 2])
    got_rgb, got = SceneImages(images={s.scene_id: (rgb, ids)})(s)
    assert (got == want).all() and (got_rgb == rgb).all()
    assert (SceneImages(images={s.scene_id: (rgb, want)})(s)[1] == want).all()
    d = tmp_path / "scenes" / "gen_test" / s.scene_id
    d.mkdir(parents=True)
    cv2.imwrite(str(d / "rgb.png"), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    cv2.imwrite(str(d / "mask.png"), ids)
    disk = SceneImages(dataset_dir=tmp_path, cache_size=1)
    r, m = disk(s)
    assert (m == want).all() and (r == rgb).all()
    assert disk(s)[0] is r  # cached
    with pytest.raises(ImageError, match="val_000000/rgb.png: no such image"):
        disk(scene("val_000000"))


def test_errors_name_the_scene_and_the_fix():
    s = scene("toy_scene")
    with pytest.raises(ImageError, match="'toy_scene': no image to ground on; give the dataset folder"):
        SceneImages()(s)
    rgb, ids = pixels()
    with pytest.raises(ImageError, match="masks of shape"):
        SceneImages(images={"toy_scene": (rgb, np.zeros((3, 8, 10), bool))})(s)
    with pytest.raises(ImageError, match="expected an \\(H, W, 3\\) uint8 image"):
        SceneImages(images={"toy_scene": (rgb[..., 0], ids)})(s)
    with pytest.raises(ImageError, match="masks of size"):
        SceneImages(images={"toy_scene": (rgb[:4], ids)})(s)
    assert object_masks(s, ids).shape == (2, 8, 10)
