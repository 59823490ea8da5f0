"""Each appendix relation on both sides of its threshold, with hand-made normalised boxes."""

import numpy as np
import pytest

from nsman.domain.spatial import HYPER_RELATIONS, RELATIONS
from nsman.scene.relations import hyper_relation_tensor, relation_tensor


def rel(name, bn, bm):
    """Is "n is <name> of m" for two boxes (x, y, z, lx, ly, lz)?"""
    return bool(relation_tensor(np.array([bn, bm]))[RELATIONS.index(name), 0, 1])


EPS = 1e-3


@pytest.mark.parametrize("gap, expected", [(EPS, True), (-EPS, False)])
def test_left_right_edges(gap, expected):
    # n spans x in [-0.15, -0.05]; m's left edge is at -0.05 + gap
    n = (-0.1, 0.5, 0.1, 0.1, 0.1, 0.2)
    m = (0.0 + gap, 0.5, 0.1, 0.1, 0.1, 0.2)
    assert rel("left", n, m) is expected
    assert rel("right", m, n) is expected
    assert rel("right", n, m) is False


@pytest.mark.parametrize("dx, overlap", [(0.099, True), (0.101, False)])
@pytest.mark.parametrize("dy, beyond", [(0.201, True), (0.199, False)])
def test_behind_front_need_x_overlap_and_y_separation(dx, overlap, dy, beyond):
    # (lx_n + lx_m)/2 = 0.1 ; (ly_n + ly_m)/2 = 0.2
    m = (0.0, 0.3, 0.1, 0.1, 0.2, 0.2)
    n = (dx, 0.3 + dy, 0.1, 0.1, 0.2, 0.2)
    assert rel("behind", n, m) is (overlap and beyond)
    assert rel("front", m, n) is (overlap and beyond)
    assert rel("front", n, m) is False


@pytest.mark.parametrize("gap, expected", [(EPS, True), (-EPS, False)])
def test_closer_further_y_edges(gap, expected):
    n = (0.3, 0.2, 0.1, 0.1, 0.2, 0.2)  # y in [0.1, 0.3]
    m = (-0.3, 0.4 + gap, 0.1, 0.1, 0.2, 0.2)  # front edge at 0.3 + gap
    assert rel("closer", n, m) is expected
    assert rel("further", m, n) is expected
    assert rel("closer", m, n) is False


@pytest.mark.parametrize("ratio, bigger", [(1.46, True), (1.44, False)])
def test_bigger_smaller_relative_volume_margin(ratio, bigger):
    m = (0.0, 0.5, 0.1, 0.1, 0.1, 0.1)
    n = (0.3, 0.5, 0.1, 0.1, 0.1, 0.1 * ratio)
    assert rel("bigger", n, m) is bigger
    assert rel("smaller", m, n) is bigger
    assert rel("smaller", n, m) is False


@pytest.mark.parametrize("d, expected", [(0.249, True), (0.251, False)])
def test_next_to_centre_distance(d, expected):
    m = (0.0, 0.5, 0.1, 0.05, 0.05, 0.1)
    n = (d * 0.6, 0.5 + d * 0.8, 0.1, 0.05, 0.05, 0.1)  # distance exactly d
    assert rel("next", n, m) is expected
    assert rel("next", m, n) is expected


def test_no_object_relates_to_itself():
    boxes = np.random.default_rng(0).uniform(0.05, 0.5, size=(6, 6))
    t = relation_tensor(boxes)
    assert t.shape == (len(RELATIONS), 6, 6)
    assert not t[:, np.arange(6), np.arange(6)].any()


def test_hyper_relations_closer_further_than():
    # n at origin, m at distance 0.1, k at distance 0.3 (+ z equal)
    boxes = np.array([
        (0.0, 0.5, 0.1, 0.05, 0.05, 0.1),
        (0.1, 0.5, 0.1, 0.05, 0.05, 0.1),
        (-0.3, 0.5, 0.1, 0.05, 0.05, 0.1),
    ])
    h = hyper_relation_tensor(boxes)
    closer, further = HYPER_RELATIONS.index("closer"), HYPER_RELATIONS.index("further")
    assert h[closer, 0, 1, 2] and not h[closer, 0, 2, 1]
    assert h[further, 0, 2, 1] and not h[further, 0, 1, 2]
    # n must differ from m and k, and m from k
    assert not h[:, 1, 1, 2].any() and not h[:, 1, 0, 1].any() and not h[:, 0, 1, 1].any()


def test_hyper_equal_distances_are_neither():
    boxes = np.array([(0.0, 0.5, 0.1, 0.05, 0.05, 0.1), (0.1, 0.5, 0.1, 0.05, 0.05, 0.1),
                      (-0.1, 0.5, 0.1, 0.05, 0.05, 0.1)])
    h = hyper_relation_tensor(boxes)
    assert not h[:, 0, 1, 2].any()
