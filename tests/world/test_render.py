"""Renderer on a few generated scenes: masks, exact 3D boxes, depth, determinism, settling."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from nsman.scene.sample import LayoutConfig, sample_layout
from nsman.world.render import RenderConfig, SceneRenderer, box_corners


@pytest.fixture(scope="module")
def renderer():
    r = SceneRenderer(RenderConfig(width=320, height=240))
    yield r
    r.close()


@pytest.fixture(scope="module")
def rendered(renderer):
    outs = []
    for s in range(6):
        mode = "crowded" if s % 2 else "scattered"
        lay = sample_layout(100 + s, LayoutConfig(n_objects=6 + s % 4, mode=mode), scene_id=f"t{s}")
        outs.append(renderer.render(lay))
    return outs


def test_images_have_the_right_types(rendered):
    for out in rendered:
        assert out.rgb.shape == (240, 320, 3) and out.rgb.dtype == np.uint8
        assert out.depth_mm.shape == (240, 320) and out.depth_mm.dtype == np.uint16
        assert out.mask.shape == (240, 320) and out.mask.dtype == np.uint8
        ids = set(np.unique(out.mask).tolist()) - {0}
        assert ids <= {o.id for o in out.scene.objects}
        assert len(ids) >= len(out.scene) - 1  # at most one object fully hidden in these scenes


def test_projected_3d_box_covers_the_mask(renderer, rendered):
    """The exact 3D box projected into the image contains >= 95% of its object's mask pixels."""
    ws = renderer.workspace
    cam = renderer.camera
    worst = 1.0
    for out in rendered:
        for o in out.scene.objects:
            sel = out.mask == o.id
            if not sel.any():
                continue
            c, s = ws.metric_box(o.box)
            uv, _ = cam.project(box_corners(c - s / 2, c + s / 2))
            hull = cv2.convexHull(np.round(uv * 16).astype(np.int32))
            poly = np.zeros(sel.shape, np.uint8)
            cv2.fillConvexPoly(poly, hull, 1, lineType=cv2.LINE_8, shift=4)
            covered = (poly[sel] > 0).mean()
            worst = min(worst, covered)
            assert covered >= 0.95, (out.scene.scene_id, o.instance, covered)
    assert worst > 0.95


def test_bbox2d_matches_mask(rendered):
    for out in rendered:
        for o in out.scene.objects:
            sel = out.mask == o.id
            if sel.any():
                v, u = np.nonzero(sel)
                assert o.bbox2d == (u.min(), v.min(), u.max() + 1, v.max() + 1)


def test_depth_backprojects_into_the_object_box(renderer, rendered):
    cam, ws = renderer.camera, renderer.workspace
    for out in rendered[:3]:
        pts = cam.backproject(out.depth_mm.astype(float) / 1000.0)
        for o in out.scene.objects:
            sel = out.mask == o.id
            if sel.sum() < 20:
                continue
            c, s = ws.metric_box(o.box)
            p = pts[sel]
            inside = (np.abs(p - c) <= s / 2 + 0.004).all(1).mean()
            assert inside > 0.9, (o.instance, inside)
        table = (out.mask == 0) & (out.depth_mm > 0)
        z = pts[table][:, 2]
        assert np.median(np.abs(z[np.abs(z) < 0.05])) < 0.003  # the table top is at z = 0


def test_objects_settle_upright_on_the_table(renderer, rendered):
    for out in rendered:
        assert out.max_speed < 0.02
        for o in out.scene.objects:
            c, s = renderer.workspace.metric_box(o.box)
            assert abs(c[2] - s[2] / 2) < 0.004, o.instance  # resting on z = 0
        ups = [renderer.data.xmat[b].reshape(3, 3)[2, 2] for b in renderer.body_ids]
        assert min(ups) > 0  # nothing (not even a parked object) upside down


def test_annotations_and_relations(rendered):
    for out in rendered:
        sc = out.scene
        assert sc.relations.shape[1:] == (len(sc), len(sc))
        for o in sc.objects:
            g = o.grasp
            assert g is not None and 0 <= g.quality <= 1 and g.width > 0 and g.position is not None
            assert 0 <= g.u <= 320 and 0 <= g.v <= 240


def test_rendering_is_deterministic(renderer, rendered):
    from nsman.scene.io import scene_to_dict

    lay = sample_layout(100, LayoutConfig(n_objects=6, mode="scattered"), scene_id="t0")
    again = renderer.render(lay)
    assert scene_to_dict(again.scene) == scene_to_dict(rendered[0].scene)
    np.testing.assert_array_equal(again.rgb, rendered[0].rgb)
    np.testing.assert_array_equal(again.mask, rendered[0].mask)
