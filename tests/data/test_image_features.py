"""Whole-image feature maps: the stride-16 grid of the default encoder, resizing, the cache format."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from nsman.data.image_features import (ImageFeatureError, ImageFeatures, build_feature_map_encoder, image_feature_path,
                                       load_image_features, save_image_features)

torch.set_num_threads(1)


def test_efficientnet_lite0_map_is_112_x_15_x_20_for_any_input_size():
    enc = build_feature_map_encoder("efficientnet_lite0", bf16=False)
    rng = np.random.default_rng(0)
    full = rng.integers(0, 255, (2, 240, 320, 3), dtype=np.uint8)
    assert tuple(enc(full).shape) == (2, 112, 15, 20)
    small = full[:, ::2, ::2]  # resized to image_size first
    assert tuple(enc(small).shape) == (2, 112, 15, 20)
    assert not torch.allclose(enc(full[:1]), enc(full[1:]))  # the map depends on the image


def test_cache_round_trip_and_bad_files(tmp_path):
    maps = torch.randn(3, 4, 2, 5)
    path = image_feature_path(tmp_path, "x", "val")
    save_image_features(ImageFeatures({"encoder": "x"}, ["a", "b", "c"], maps), path)
    got = load_image_features(path)
    assert got.scene_ids == ["a", "b", "c"] and got.shape == (4, 2, 5) and got.row["c"] == 2
    assert torch.allclose(got.maps.float(), maps, atol=1e-2)
    with pytest.raises(ImageFeatureError, match="no such"):
        load_image_features(tmp_path / "missing.pt")
    torch.save({"version": 1, "maps": maps, "scene_ids": ["a"]}, path)
    with pytest.raises(ImageFeatureError, match="one scene id per row"):
        load_image_features(path)
