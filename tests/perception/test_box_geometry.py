"""Amodal 3D boxes from visible points: the learned linear correction (geometry.BOX_CORRECTION)."""

import numpy as np

from nsman.perception.geometry import BOX_CORRECTION, box_features, fit_box_correction, object_box
from nsman.scene.graph import Workspace

CAM = (0.0, -0.15, 1.0)


def _front_half_cylinder(cx, cy, r, h, n=40):
    """The points a camera in front (-y) sees of an upright cylinder: the top disc and the front half wall."""
    t = np.linspace(np.pi, 2 * np.pi, n)
    wall = np.concatenate([np.c_[cx + r * np.cos(t), cy + r * np.sin(t), np.full(n, z)] for z in np.linspace(0.004, h, 8)])
    rr, a = np.meshgrid(np.linspace(0, r * 0.9, 6), np.linspace(0, 2 * np.pi, 24))
    top = np.c_[cx + (rr * np.cos(a)).ravel(), cy + 0.6 * (rr * np.sin(a)).ravel(), np.full(rr.size, h)]  # back of the top half-hidden
    return np.concatenate([wall, top])


def test_amodal_box_restores_the_hidden_back_and_keeps_the_visible_box_without_camera():
    ws = Workspace()
    p = _front_half_cylinder(0.1, 0.45, 0.035, 0.12)
    vis = ws.metric_box(object_box(p, ws))
    amo = ws.metric_box(object_box(p, ws, camera_pos=CAM))
    vis_back, amo_back = vis[0][1] + vis[1][1] / 2, amo[0][1] + amo[1][1] / 2
    assert amo_back > vis_back + 0.005  # a tall object far from the camera hides its back
    assert amo[1][0] > vis[1][0]  # and a rim of its silhouette
    assert abs(amo[0][2] * 2 - amo[1][2]) < 1e-9  # still resting on the table: z in [0, top]
    assert np.allclose(object_box(p, ws, camera_pos=CAM, correction=np.zeros_like(BOX_CORRECTION)), object_box(p, ws))


def test_fit_box_correction_recovers_a_linear_map_despite_outliers():
    rng = np.random.default_rng(0)
    X = np.c_[np.ones(400), rng.uniform(0.02, 0.3, (400, 2)), rng.uniform(0.01, 0.2, 400), rng.uniform(0, 0.15, 400)]
    W = rng.normal(0, 0.02, (5, 5))
    T = X @ W + rng.normal(0, 1e-4, (400, 5))
    T[:20] += 0.2  # leaky masks
    assert np.abs(fit_box_correction(X, T) - W).max() < 2e-3


def test_box_features_obliqueness_grows_with_distance_from_the_camera():
    near, far = _front_half_cylinder(0.0, 0.1, 0.03, 0.1), _front_half_cylinder(0.0, 0.6, 0.03, 0.1)
    assert box_features(far, CAM)[4] > 2 * box_features(near, CAM)[4] > 0
