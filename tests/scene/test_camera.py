"""Camera: the whole workspace is in view; projection and back-projection agree."""

from __future__ import annotations

import numpy as np

from nsman.scene.camera import Camera
from nsman.scene.graph import Workspace


def test_workspace_in_view_at_both_sizes():
    ws = Workspace()
    corners = np.array([[x, y, z] for x in (-ws.width / 2, ws.width / 2) for y in (0, ws.depth) for z in (0, 0.1)])
    for w, h in ((320, 240), (640, 480)):
        cam = Camera(width=w, height=h)
        uv, depth = cam.project(corners)
        assert (depth > 0).all()
        assert (uv[:, 0] >= 0).all() and (uv[:, 0] <= w).all() and (uv[:, 1] >= 0).all() and (uv[:, 1] <= h).all()


def test_project_backproject_round_trip():
    cam = Camera()
    pts = np.array([[0.1, 0.3, 0.02], [-0.3, 0.6, 0.1], [0.4, 0.05, 0.0]])
    uv, z = cam.project(pts)
    depth = np.zeros((cam.height, cam.width))
    for (u, v), d in zip(uv, z):
        depth[int(v), int(u)] = d
    back = cam.backproject(depth)
    for (u, v), p in zip(uv, pts):
        assert np.linalg.norm(back[int(v), int(u)] - p) < 0.005  # within a pixel's footprint


def test_meta_has_intrinsics_and_pose():
    m = Camera().to_meta()
    for k in ("fx", "fy", "cx", "cy", "width", "height", "cam_to_world"):
        assert k in m
    R = np.array(m["cam_to_world"])[:3, :3]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-6)
