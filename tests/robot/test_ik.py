"""IK reach: mink and the damped-least-squares fallback reach top-down poses over the robot's area."""

from __future__ import annotations

import math

import numpy as np
import pytest

from nsman.robot import panda
from nsman.robot.control import IKSolver, closing_direction, topdown_rotation
from nsman.robot.world import BASE_POS

BASE_QUAT = (math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4))


@pytest.mark.parametrize("use_mink", [True, False])
def test_ik_reaches_topdown_poses(use_mink):
    ik = IKSolver(BASE_POS, BASE_QUAT, use_mink=use_mink)
    rng = np.random.default_rng(0)
    for _ in range(12):
        pos = np.array([rng.uniform(-0.35, 0.35), rng.uniform(0.22, 0.58), rng.uniform(0.02, 0.25)])
        phi = rng.uniform(-math.pi / 2, math.pi / 2)
        q, ok, used = ik.solve_topdown(panda.HOME, pos, phi)
        assert ok, (pos, phi)
        assert used == phi or abs(abs(used - phi) - math.pi) < 1e-9
        p, R = ik.fk(q)
        assert np.linalg.norm(p - pos) < 1e-3
        assert R[2, 2] < -0.99  # fingers point down
        d = (closing_direction(R) - phi + math.pi / 2) % math.pi - math.pi / 2
        assert abs(d) < 0.02
        assert np.all(q >= ik.lo - 1e-6) and np.all(q <= ik.hi + 1e-6)
    assert ik.calls["mink" if use_mink else "dls"] >= 12


def test_ik_reports_unreachable():
    ik = IKSolver(BASE_POS, BASE_QUAT)
    q, ok = ik.solve(panda.HOME, np.array([1.5, 1.5, 0.1]), topdown_rotation(0.0), iters=60)
    assert not ok
    assert ik.calls["failed"] == 1
