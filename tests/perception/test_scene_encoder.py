"""Scene encoder backends on a tiny rendered scene: segmentation, boxes, crops, encoders, grasps, errors."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from nsman.perception.matching import gt_masks, match
from nsman.perception.scene_encoder import SceneEncoder
from nsman.scene.dataset import ImageError, camera_from_meta, load_meta, read_rgbd
from nsman.scene.graph import UNKNOWN
from nsman.scene.io import load_scene

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def scene(tiny_dataset):
    d = tiny_dataset / "scenes" / "val" / "val_000000"
    rgb, depth, mask = read_rgbd(d, with_mask=True)
    return rgb, depth, mask, load_scene(d / "scene.json"), camera_from_meta(load_meta(tiny_dataset))


def _recall(s, mask, gt):
    ids = [o.id for o in gt.objects if (mask == o.id).sum() >= 40]
    m, iou, _ = match(s.masks, gt_masks(mask, ids), ids)
    return (m >= 0).sum() / len(ids), m


def test_depth_segmentation_recovers_objects_and_boxes(scene):
    rgb, depth, mask, gt, cam = scene
    s = SceneEncoder({"segmentation": "depth", "encoder": "none", "grasp": "none"}).encode(rgb, depth, cam)
    rec, m = _recall(s, mask, gt)
    assert rec >= 0.8, rec
    ws = gt.workspace
    errs = [np.linalg.norm(ws.metric_box(s.objects[i].box)[0] - ws.metric_box(gt.objects[gt.index_of[int(k)]].box)[0])
            for i, k in enumerate(m) if k >= 0]
    assert np.median(errs) < 0.02, errs  # box centres within 2 cm
    assert all(o.category == UNKNOWN and o.color == UNKNOWN for o in s.objects)  # no labels used


@pytest.mark.parametrize("encoder,dim", [("efficientnet_lite0", 1280), ("cnn", 256),
                                         ({"name": "resnet50", "pretrained": False, "crop_size": 64}, 2048)])
def test_encoders_give_one_feature_per_object(scene, encoder, dim):
    rgb, depth, mask, gt, cam = scene
    s = SceneEncoder({"segmentation": "gt", "encoder": encoder, "grasp": "none"}).encode(rgb, depth, cam, gt_mask=mask)
    assert s.visual.shape == (len(s), dim) and torch.isfinite(s.visual).all()
    assert sorted(s.gt_ids.tolist()) == sorted(set(np.unique(mask).tolist()) - {0})
    # masked crops: a different object gives a different feature
    assert not torch.allclose(s.visual[0], s.visual[1])


def test_bf16_features_are_close_to_fp32(scene):
    from nsman.perception.crops import masked_crops
    from nsman.perception.encoders import make_encoder

    rgb, depth, mask, gt, cam = scene
    crops = masked_crops(rgb, gt_masks(mask, [o.id for o in gt.objects]), 64)
    a = make_encoder("efficientnet_lite0", bf16=False).encode(crops)
    b = make_encoder("efficientnet_lite0", bf16=True).encode(crops)
    cos = torch.nn.functional.cosine_similarity(a, b).min()
    assert cos > 0.95, cos


def test_analytic_grasps_in_world_frame(scene):
    rgb, depth, mask, gt, cam = scene
    s = SceneEncoder({"segmentation": "gt", "encoder": "none", "grasp": "analytic"}).encode(rgb, depth, cam, gt_mask=mask)
    assert s.grasps.shape == (len(s), 5)
    for o, g in zip(s.objects, s.grasps):
        (x, y, _), (lx, ly, _) = gt.workspace.metric_box(o.box)
        # on the object: within its (robust, 2-98th percentile) footprint, plus 3 cm for edge grasps
        assert abs(g[0] - x) <= lx / 2 + 0.03 and abs(g[1] - y) <= ly / 2 + 0.03, (o.box, g)
        assert 0 <= g[2] < np.pi and o.grasp.position is not None


def _fake_ckpt(module, path):
    from nsman.checkpoint import CONFIG_KEY

    target = f"{type(module).__module__}.{type(module).__name__}"
    torch.save({"state_dict": module.state_dict(), CONFIG_KEY: {"module": {"_target_": target, **dict(module.hparams)}}}, path)


def test_grconvnet_backend_from_a_checkpoint(scene, tmp_path):
    from nsman.models.lit_grasp import LitGrasp

    rgb, depth, mask, gt, cam = scene
    ckpt = tmp_path / "grasp.ckpt"
    _fake_ckpt(LitGrasp(channels=8, n_res=1), ckpt)
    s = SceneEncoder({"segmentation": "gt", "encoder": "none", "grasp": {"name": "grconvnet", "ckpt": str(ckpt)}}).encode(
        rgb, depth, cam, gt_mask=mask)
    assert s.grasps.shape == (len(s), 5) and np.isfinite(s.grasps).all()
    assert s.heightmaps.shape == (len(s), 48, 48) and s.heightmaps.max() > 0.01


def test_maskrcnn_backend_from_a_checkpoint(scene, tmp_path):
    from nsman.models.lit_detector import LitDetector

    rgb, depth, mask, gt, cam = scene
    ckpt = tmp_path / "detector.ckpt"
    _fake_ckpt(LitDetector(backbone="resnet18"), ckpt)
    enc = SceneEncoder({"segmentation": {"name": "maskrcnn", "ckpt": str(ckpt), "score_threshold": 0.0},
                        "encoder": "none", "grasp": "none"})
    s = enc.encode(rgb, depth, cam)  # untrained: any number of detections, but well-formed
    assert s.masks.shape[1:] == mask.shape and len(s.scores) == len(s)


def test_missing_checkpoints_name_the_train_command(tmp_path):
    with pytest.raises(FileNotFoundError, match="stage=detector"):
        SceneEncoder({"segmentation": {"name": "maskrcnn", "ckpt": str(tmp_path / "none.ckpt")}, "encoder": "none"})
    with pytest.raises(FileNotFoundError, match="stage=grasp"):
        SceneEncoder({"segmentation": "depth", "encoder": "none", "grasp": {"name": "grconvnet", "ckpt": str(tmp_path / "x")}})


def test_missing_or_corrupt_image_names_its_path(tiny_dataset, tmp_path):
    import shutil

    d = tmp_path / "scene"
    shutil.copytree(tiny_dataset / "scenes" / "val" / "val_000000", d)
    (d / "depth.png").unlink()
    with pytest.raises(ImageError, match=str(d / "depth.png") + ": no such image"):
        read_rgbd(d)
    (d / "rgb.png").write_bytes(b"\x89PNG garbage")
    with pytest.raises(ImageError, match=str(d / "rgb.png") + ": cannot decode"):
        read_rgbd(d)


def test_unknown_backend_is_named():
    with pytest.raises(ValueError, match="segmentation: unknown backend 'sam'"):
        SceneEncoder({"segmentation": "sam", "encoder": "none"})
    with pytest.raises(ValueError, match="encoder: unknown visual encoder 'vit'"):
        SceneEncoder({"segmentation": "depth", "encoder": "vit"})
