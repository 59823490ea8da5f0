"""nsman.pipelines.table3's pieces that need no training: the row overrides and the over-seeds summary."""

from __future__ import annotations

import pytest

from nsman.pipelines.table3 import ROW_NAMES, over_seeds, row_overrides


def _result(seed: int, cat: list[float], ref: list[float | None]) -> dict:
    rows = [{"name": n, "data": "-", "Cat": c, "Col": 50.0, "Mat": 60.0, "REF": r, "VQA": r, "Overall": r,
             "checkpoint": "checkpoints/mini/grounders.ckpt" if n in ("GT", "VG-pretrain (0)") else f"run-{seed}-{n}",
             "train_seconds": None if n == "GT" else 10.0} for n, c, r in zip(ROW_NAMES, cat, ref)]
    return {"rows": rows, "n_questions": 4, "n_ref": 2, "n_objects": 9, "n_scenes": 3,
            "settings": {"epochs": 30, "seed": seed, "encoder": "e", "segmentation": "gt", "pretrained": "p"}}


def test_over_seeds_is_the_mean_and_sample_std_of_every_cell():
    res = over_seeds([_result(0, [100.0, 80, 60, 70, 80, 90, 90], [90.0, 70, 50, 60, 70, 80, 80]),
                      _result(1, [100.0, 84, 60, 74, 84, 90, 92], [90.0, 74, 50, None, 72, 80, 82]),
                      _result(2, [100.0, 88, 60, 78, 88, 90, 94], [90.0, 78, 50, 64, 74, 80, 84])])
    by = {r["name"]: r for r in res["rows"]}
    assert [r["name"] for r in res["rows"]] == ROW_NAMES and res["settings"]["seed"] == [0, 1, 2]
    assert by["VG-no-pretrain"]["Cat"] == pytest.approx(84.0) and by["VG-no-pretrain"]["Cat_std"] == pytest.approx(4.0)
    assert by["VG-pretrain (0)"]["Cat_std"] == 0.0 and by["GT"]["REF"] == 90.0
    assert by["VG-pretrain (1)"]["REF"] is None and by["VG-pretrain (1)"]["per_seed"]["REF"] == [60.0, None, 64.0]
    assert by["VG-pretrain (0)"]["checkpoint"] == "checkpoints/mini/grounders.ckpt"  # one checkpoint for every seed
    assert by["VG-pretrain (5)"]["checkpoint"].startswith("3 runs (run-0-") and by["VG-pretrain (5)"]["train_seconds"] == 30.0
    assert by["GT"]["train_seconds"] is None and res["n_objects"] == 9
    one = over_seeds([_result(0, [100.0] * 7, [90.0] * 7)])
    assert one["rows"][1]["Cat_std"] is None and one["rows"][1]["Cat"] == 100.0


def test_row_overrides_only_init_the_pretrained_rows():
    ov = row_overrides("hots_sim", "5", "/c/grounders.ckpt", 30, 1, "efficientnet_lite0", "gt", {"joint_dim": 256})
    assert "datamodule.per_instance=5" in ov and "init_from=/c/grounders.ckpt" in ov and "model.spatial_weight=0" in ov
    assert "seed=1" in ov and "model.joint_dim=256" in ov
    scratch = row_overrides("hots_sim", "full", None, 30, 0, "efficientnet_lite0", "gt", {})
    assert "datamodule.per_instance=null" in scratch and not any(o.startswith("init_from") for o in scratch)
