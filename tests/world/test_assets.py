"""Procedural models: one per catalogue instance, at catalogue size, with looks and collision."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from nsman.domain.catalogue import hots, synhots
from nsman.world.assets import (
    MATERIAL_PARAMS,
    SHAPE_BUILDERS,
    _signed_volume,
    build_asset,
    build_shape,
    catalogue_assets,
    lathe,
)


@pytest.fixture(scope="module")
def assets():
    return catalogue_assets(synhots())


def test_one_asset_per_instance_covering_all_categories(assets):
    cat = synhots()
    assert [a.instance.name for a in assets] == [i.name for i in cat]
    assert len(assets) == 58
    assert len({a.instance.category for a in assets}) == 25


def test_models_match_catalogue_dims_and_are_centred(assets):
    for a in assets:
        v = a.vertices
        lo, hi = v.min(0), v.max(0)
        np.testing.assert_allclose(hi - lo, a.instance.dims, atol=1e-6, err_msg=a.instance.name)
        np.testing.assert_allclose((lo + hi) / 2, 0, atol=1e-6, err_msg=a.instance.name)


def test_meshes_are_well_formed(assets):
    for a in assets:
        for p in a.parts:
            where = f"{a.instance.name}/{p.name}"
            assert p.faces.min() >= 0 and p.faces.max() < len(p.vertices), where
            tri = p.vertices[p.faces]
            area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
            assert (area > 0).mean() > 0.99, where  # no (or hardly any) degenerate triangles
            if p.texcoord is not None:
                assert p.texcoord.shape == (len(p.vertices), 2), where
            if p.look.texture is not None:
                assert p.look.texture.dtype == np.uint8 and p.look.texture.ndim == 3, where
        for h in a.hulls:  # convex pieces must have volume (not flat, not a line)
            c = h - h.mean(0)
            assert len(h) >= 4 and np.linalg.matrix_rank(c, tol=1e-6) == 3, a.instance.name


def test_closed_parts_are_outward_oriented():
    v, f, _ = lathe([(0, 0), (0.05, 0), (0.05, 0.1), (0, 0.1)], 32)
    vol = _signed_volume(v, f)
    assert vol == pytest.approx(np.pi * 0.05**2 * 0.1, rel=0.02)


def test_materials_and_colours_are_distinct(assets):
    by = {a.instance.name: a for a in assets}
    glass = by["cup_glass_blue"].parts[0].look.params()
    assert glass["alpha"] < 0.7  # transparent
    metal, paper = MATERIAL_PARAMS["metal"], MATERIAL_PARAMS["paper"]
    assert metal["specular"] > paper["specular"] + 0.5 and metal["shininess"] > paper["shininess"] + 0.5
    # labels / covers are textures
    assert by["can_coke"].parts[0].look.texture is not None
    assert any(p.look.texture is not None for p in by["book_scifi"].parts)
    # hollow vessels are decomposed into several convex pieces (a gripper can hold the wall)
    for name in ("bowl_white", "mug_red", "cup_glass_green"):
        assert len(by[name].hulls) >= 8, name


def test_asset_build_is_deterministic():
    inst = synhots()["sponge_pink"]
    a, b = build_asset(inst, seed=3), build_asset(inst, seed=3)
    np.testing.assert_array_equal(a.parts[0].look.texture, b.parts[0].look.texture)
    np.testing.assert_array_equal(a.surface_points, b.surface_points)


def test_solid_bodies_are_watertight(assets):
    """trimesh check of the closed surfaces (seam vertices merged): cans, tubes, fruit, vessels."""
    trimesh = pytest.importorskip("trimesh")
    by = {a.instance.name: a for a in assets}
    for name in ("can_coke", "pringles_original", "apple", "pear", "orange", "bowl_blue", "mug_red", "cup_beer", "book_cv"):
        for p in by[name].parts:
            m = trimesh.Trimesh(p.vertices, p.faces, process=True)
            m.merge_vertices()
            assert m.is_watertight, f"{name}/{p.name}"
            assert m.volume > 0, f"{name}/{p.name}"


def test_every_catalogue_shape_has_a_builder_and_unknown_shapes_are_named():
    shapes = {i.shape for i in synhots()} | {i.shape for i in hots()}
    assert shapes <= set(SHAPE_BUILDERS), shapes - set(SHAPE_BUILDERS)
    inst = replace(synhots()["sponge_pink"], shape="teapot")
    with pytest.raises(ValueError, match=r"sponge_pink.*'teapot'.*known shapes: .*apple.*sponge"):
        build_shape(inst, 0)


def test_only_fruit_rolls():
    rolls = {a.instance.name for a in catalogue_assets(synhots()) if a.rolling}
    assert rolls == {i.name for i in synhots() if i.shape in ("apple", "pear", "sphere", "lemon")}
