"""Shared fixtures: tiny scenes built by code."""

from __future__ import annotations

import pytest

from nsman.scene.graph import SceneGraph, SceneObject


def make_object(oid, instance="mug_red", category="mug", color="red", material="ceramic", box=(0, 0.5, 0.1, 0.1, 0.1, 0.2)):
    return SceneObject(id=oid, instance=instance, category=category, color=color, material=material, box=tuple(box))


@pytest.fixture
def toy_scene() -> SceneGraph:
    """Five objects on a line from left to right (x = -0.4 .. 0.4), hand-placed:

    id 1 red ceramic mug      x=-0.4 y=0.2   small
    id 2 white paper book     x=-0.2 y=0.5   big, flat
    id 3 red aluminium soda   x= 0.0 y=0.2
    id 4 blue aluminium soda  x= 0.0 y=0.8   (behind 3: same x)
    id 5 white ceramic bowl   x= 0.4 y=0.5
    """
    objs = (
        make_object(1, "mug_red", "mug", "red", "ceramic", (-0.4, 0.2, 0.15, 0.1, 0.1, 0.3)),
        make_object(2, "book_cv", "book", "white", "paper", (-0.2, 0.5, 0.05, 0.16, 0.3, 0.1)),
        make_object(3, "can_coke", "soda_can", "red", "aluminium", (0.0, 0.2, 0.2, 0.07, 0.1, 0.4)),
        make_object(4, "can_pepsi", "soda_can", "blue", "aluminium", (0.0, 0.8, 0.2, 0.07, 0.1, 0.4)),
        make_object(5, "bowl_white", "bowl", "white", "ceramic", (0.4, 0.5, 0.1, 0.15, 0.2, 0.2)),
    )
    return SceneGraph(objects=objs, scene_id="toy")


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory):
    """(dataset dir, checkpoint dir, val feature cache path) of a tiny run made by code in seconds
    (:mod:`tests.tiny_run`), once per session: the notebook and web-app tests share it."""
    from tests.tiny_run import build_tiny_run

    return build_tiny_run(tmp_path_factory.mktemp("tiny_run"))
