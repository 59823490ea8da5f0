"""Relation features, matching, the rectangle metric, and the feature-cache extraction end to end."""

from __future__ import annotations

import numpy as np
import torch
from omegaconf import OmegaConf

from nsman.domain.spatial import RELATIONS
from nsman.perception.grasping import rectangle_match
from nsman.perception.matching import match
from nsman.perception.relation_features import hyper_relation_features, relation_features
from nsman.scene.relations import relation_tensor


def test_relation_features_are_boxes_plus_zeta(toy_scene):
    b = toy_scene.boxes
    r = relation_features(b)
    n = len(b)
    assert r.shape == (n, n, 12 + len(RELATIONS))
    assert torch.allclose(r[1, 3, :6], torch.tensor(b[1], dtype=torch.float32))
    assert torch.allclose(r[1, 3, 6:12], torch.tensor(b[3], dtype=torch.float32))
    assert (r[..., 12:].permute(2, 0, 1).bool().numpy() == relation_tensor(b)).all()
    assert r[0, 2, 12 + RELATIONS.index("left")] == 1  # mug (x=-0.4) is left of the coke (x=0)
    h = hyper_relation_features(b)
    assert h.shape == (n, n, n, r.shape[-1]) and torch.allclose(h[0, 1, 2], r[0, 1] - r[0, 2])


def test_hungarian_matching_assigns_one_to_one():
    gt = np.zeros((2, 10, 10), bool)
    gt[0, :5, :5] = True
    gt[1, 5:, 5:] = True
    pred = np.stack([gt[1], gt[0] | np.eye(10, dtype=bool), np.zeros((10, 10), bool)])
    ids, iou, _ = match(pred, gt, [7, 9])
    assert ids.tolist() == [9, 7, -1] and iou[0] == 1.0


def test_rectangle_metric():
    g = np.array([0.0, 0.3, 0.5, 0.06, 1.0])
    assert rectangle_match(g, g)
    assert rectangle_match(g + [0.005, 0, 0.2, 0, 0], g)  # 5 mm and 11 degrees off
    assert not rectangle_match(g + [0, 0, np.deg2rad(35), 0, 0], g)  # angle
    assert not rectangle_match(g + [0.05, 0, 0, 0, 0], g)  # position: no overlap
    assert rectangle_match(g + [0, 0, np.pi, 0, 0], g)  # angles are modulo pi


def test_extract_features_writes_loadable_caches(tiny_dataset):
    from nsman.data.extract import run
    from nsman.data.features import feature_cache_path, load_feature_cache

    cfg = OmegaConf.create({"dataset_dir": str(tiny_dataset), "splits": ["train", "val"], "encoder": "cnn", "segmentation": "depth",
                            "grasp": "analytic", "batch_size": 16, "heightmap": {"cell": 0.004, "crop": 48}, "progress": False})
    out = run(cfg)
    cache = load_feature_cache(out["val"])
    assert out["val"] == str(feature_cache_path(tiny_dataset, "cnn", "depth", "val"))
    assert cache.meta["encoder"] == "cnn" and cache.meta["dim"] == 256 and cache.meta["split"] == "val"
    assert {"segmentation", "dataset", "crop"} <= set(cache.meta)
    s = cache["val_000000"]
    assert s.visual.shape == (len(s), 256) and s.grasps.shape == (len(s), 5)
    assert (s.object_ids >= 0).float().mean() >= 0.8  # most detections matched to a ground-truth object
    assert len(load_feature_cache(out["train"])) == 2
