"""The grasp and detector stages train through the real pipeline on the tiny dataset (tmp paths) and
their checkpoints load into the scene encoder's backends."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from nsman.pipelines.train import run
from tests.compose import compose_config

ROOT = Path(__file__).resolve().parents[2]


def compose_stage(tmp_path, dataset, stage, *overrides):
    return compose_config("train", tmp_path, f"stage={stage}", *overrides, dataset=dataset)


def test_grasp_stage_trains_and_loads(tmp_path, tiny_dataset):
    from nsman.perception.grasping import GRConvNetGrasps
    from nsman.scene.graph import Workspace

    cfg = compose_stage(tmp_path, tiny_dataset, "grasp", "trainer.max_epochs=2", "model.channels=8")
    out = run(cfg)
    assert "val/acc" in out["metrics"] or "val/loss" in out["metrics"]
    g = GRConvNetGrasps(out["checkpoint"])
    hm = np.zeros((2, 48, 48), np.float32)
    hm[:, 20:28, 18:30] = 0.05
    res = g(None, hm, np.array([[0, 0.5, 0.1, 0.05, 0.05, 0.2]] * 2), Workspace())
    assert res.shape == (2, 5) and np.isfinite(res).all()


@pytest.mark.slow
def test_detector_stage_trains_and_loads(tmp_path, tiny_dataset):
    from nsman.perception.segmentation import MaskRCNNSegmenter

    cfg = compose_stage(tmp_path, tiny_dataset, "detector", "trainer.max_epochs=1")
    out = run(cfg)
    assert np.isfinite(out["metrics"]["train/loss"])
    seg = MaskRCNNSegmenter(out["checkpoint"], score_threshold=0.0)
    assert seg.module.hparams.backbone == "resnet18"
