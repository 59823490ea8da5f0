"""NSMAN/Tabletop-v0 passes gymnasium's env checker and moves the end effector as commanded."""

from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.slow


def test_env_checker_and_registration():
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    import nsman.robot.env  # noqa: F401 - registers the id

    env = gym.make("NSMAN/Tabletop-v0", obs_mode="rgbd", robot=None)
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=3, options={"scene": "crowded"})
    assert obs["rgb"].shape == (240, 320, 3) and obs["depth"].dtype == np.uint16
    assert 7 <= len(env.unwrapped.layout.objects) <= 9
    z0 = obs["proprio"][10]
    for _ in range(5):
        obs, r, term, trunc, info = env.step(np.array([0, 0, -1, 0, 1], np.float32))
        assert info["ik_ok"]
    assert z0 - obs["proprio"][10] > 0.05  # moved down ~2 cm per step
    env.close()
