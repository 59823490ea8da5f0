"""The depth segmenter on a noisy sensor's depth (hots_sim's look: Gaussian noise growing with z², holes, edge
dropout): it estimates the table's height noise, filters the depth and raises its height threshold; on exact
depth (SynHOTS) nothing changes."""

from __future__ import annotations

import numpy as np
import pytest

from nsman.perception.matching import gt_masks, match
from nsman.perception.segmentation import DepthSegmenter
from nsman.scene.dataset import camera_from_meta, read_rgbd, scene_dirs, workspace_from_meta


def _scenes(root):
    import json

    meta = json.loads((root / "meta.json").read_text())
    cam, ws = camera_from_meta(meta), workspace_from_meta(meta)
    return cam, ws, [read_rgbd(d, with_mask=True) for s in ("train", "val") for d in scene_dirs(root, s)]


def _noisy(depth, seed):
    from nsman.world.looks import HOTS, noisy_depth

    return noisy_depth(depth, depth > 0, HOTS, np.random.default_rng(seed)).astype(np.float32) / 1000.0


def _matched(seg, cam, scenes, noise_seed=None):
    got = total = 0
    for k, (rgb, depth, mask) in enumerate(scenes):
        d = depth if noise_seed is None else _noisy(depth, noise_seed + k)
        ids = [i for i in np.unique(mask) if i]
        oid, _, _ = match(seg(rgb, d, cam).masks, gt_masks(mask, ids), ids)
        got, total = got + int((oid >= 0).sum()), total + len(ids)
    return got, total


def test_noisy_depth_is_filtered_and_its_objects_found(tiny_dataset):
    cam, ws, scenes = _scenes(tiny_dataset)
    seg, raw = DepthSegmenter(workspace=ws), DepthSegmenter(workspace=ws, denoise=False)
    rgb, depth, _ = scenes[0]
    noisy = _noisy(depth, 0)
    from nsman.perception.geometry import fit_table_plane, heights_above, world_points

    pts, valid = world_points(noisy, cam)
    assert seg.table_noise(heights_above(pts, fit_table_plane(pts, valid, cam)), valid) > 2 * seg.noise_floor
    got, total = _matched(seg, cam, scenes, noise_seed=0)
    got_raw, _ = _matched(raw, cam, scenes, noise_seed=0)
    assert got >= total - 2 and got > got_raw  # the filter finds what the raw threshold loses in the noise


def test_exact_depth_is_segmented_as_without_the_filter(tiny_dataset):
    cam, ws, scenes = _scenes(tiny_dataset)
    seg, raw = DepthSegmenter(workspace=ws), DepthSegmenter(workspace=ws, denoise=False)
    for rgb, depth, _ in scenes:
        a, b = seg(rgb, depth, cam), raw(rgb, depth, cam)
        assert np.array_equal(a.masks, b.masks) and np.array_equal(a.scores, b.scores)


def test_smooth_must_be_a_median_kernel_cv2_takes():
    seg = DepthSegmenter(smooth=7)
    with pytest.raises(ValueError, match="smooth=7"):
        seg._smoothed(np.ones((8, 8), np.float32), np.ones((8, 8), bool))
