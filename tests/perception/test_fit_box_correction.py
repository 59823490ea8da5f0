"""scripts/fit_box_correction.py: the refit of geometry.BOX_CORRECTION from matched detections."""

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np

from nsman.perception import geometry
from nsman.perception.geometry import object_box
from nsman.scene.graph import Workspace

_SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "fit_box_correction.py"
_spec = importlib.util.spec_from_file_location("fit_box_correction", _SCRIPT)
fbc = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = fbc  # dataclasses look their module up
_spec.loader.exec_module(fbc)

CAM = (0.0, -0.15, 1.0)


def _synthetic(W_true, n=300, n_outliers=15, seed=0):
    """Visible points of random upright boxes; the true box = the visible extent completed by ``W_true``."""
    rng = np.random.default_rng(seed)
    dets = []
    for i in range(n):
        c = np.r_[rng.uniform(-0.4, 0.4), rng.uniform(0.1, 0.6)]
        half = rng.uniform(0.01, 0.12, 2)
        top = rng.uniform(0.01, 0.25)
        p = np.c_[rng.uniform(c - half, c + half, (200, 2)), rng.uniform(0, top, 200)]
        p[:40, 2] = top  # a visible top face
        lo, hi, vtop = geometry._visible_extent(p, 2, 98)
        d = geometry.box_features(p, CAM) @ W_true
        gt_lo = np.array([lo[0] + d[0], lo[1] + d[2], 0.0])
        gt_hi = np.array([hi[0] + d[1], hi[1] + d[3], vtop + d[4]])
        if i < n_outliers:  # leaky masks: far off in every coordinate
            gt_hi = gt_hi + 0.1
        dets.append(fbc.MatchedDetection(f"s{i}", 1, p, gt_lo, gt_hi))
    return dets


def test_fit_recovers_a_known_correction_and_object_box_applies_it_back():
    rng = np.random.default_rng(1)
    W_true = geometry.BOX_CORRECTION + rng.normal(0, 0.005, (5, 5))  # not the committed one, boxes stay valid
    dets = _synthetic(W_true)
    assert all((d.gt_hi - d.gt_lo > 0.005).all() for d in dets)
    W = fbc.fit(dets, CAM)
    assert np.abs(W - W_true).max() < 2e-4, np.abs(W - W_true).max()
    # targets and object_box agree on which column corrects which side: the refit reproduces the true boxes
    ws = Workspace()
    for d in dets[20:40]:
        pc, ps = ws.metric_box(object_box(d.points, ws, camera_pos=CAM, correction=W))
        assert np.allclose(pc - ps / 2, d.gt_lo, atol=1e-3) and np.allclose(pc + ps / 2, d.gt_hi, atol=1e-3)
    c_fit, s_fit = fbc.box_errors(dets[20:], ws, CAM, W)
    c_vis, s_vis = fbc.box_errors(dets[20:], ws)
    assert c_fit < 0.05 and s_fit < 0.05 and s_vis > 10 * s_fit


def test_fit_box_correction_writes_a_data_file_not_geometry_py(tmp_path):
    """Issue 17: the refit goes into the JSON file geometry.py reads (atomically), the code is not rewritten."""
    W = np.arange(25, dtype=float).reshape(5, 5) / 1e4 - 0.001
    path = tmp_path / "box_correction.json"
    path.write_text(geometry.BOX_CORRECTION_FILE.read_text())
    geometry.save_box_correction(W, path)
    assert np.allclose(geometry.load_box_correction(path), np.round(W, 4))
    assert json.loads(path.read_text())["produced_by"].startswith("PYTHONPATH=. python scripts/fit_box_correction.py")
    assert "re.compile" not in _SCRIPT.read_text() and "geometry.__file__" not in _SCRIPT.read_text()
    assert np.array_equal(geometry.BOX_CORRECTION, geometry.load_box_correction())  # the committed file


def test_script_runs_on_a_tiny_dataset_and_names_a_missing_split(tiny_dataset, capsys):
    assert fbc.main(["--dataset", str(tiny_dataset), "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "matched detections" in out and "BOX_CORRECTION = np.array([" in out and "refit" in out
    assert fbc.main(["--dataset", str(tiny_dataset), "--split", "nope"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "scenes/nope" in err
