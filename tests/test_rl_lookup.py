"""baselines.rl.lookup: gains tuned on a (clearance, payload) grid, interpolated, read off the observation."""
import gymnasium as gym
import numpy as np
import pytest

from baselines.rl.lookup import LookupGains
from fj_gym.constants import PID_HIGH, PID_LOW
from fj_gym.envs import ENV_ID

GRID = LookupGains((0.0, 0.5), (0.0, 5.0), (((0.0, 0.0, 0.0), (4.0, 0.0, 10.0)), ((2.0, 6.0, 0.0), (6.0, 6.0, 10.0))))


def test_grid_points_give_their_gains_and_between_them_the_bilinear_mean():
    assert np.allclose(GRID.gains_at(0.5, 0.0), [[2.0, 6.0, 0.0]])
    assert np.allclose(GRID.gains_at(0.25, 2.5), [[3.0, 3.0, 5.0]])
    assert np.allclose(GRID.gains_at(9.0, -1.0), GRID.gains_at(0.5, 0.0))  # outside: the nearest edge


def test_the_lookup_reads_clearance_and_payload_off_the_env_observation():
    env = gym.make(ENV_ID, scenario="short", clearance_mm=0.25, payload_kg=2.5, normalize_actions=True)
    try:
        observation, _ = env.reset(seed=0)
    finally:
        env.close()
    action, _ = GRID.predict(observation)
    gains = PID_LOW + (action[0] + 1.0) / 2.0 * (PID_HIGH - PID_LOW)
    assert np.allclose(gains, [3.0, 3.0, 5.0], atol=1e-4)


def test_a_bad_grid_is_named():
    with pytest.raises(ValueError, match="payloads_kg: expected at least 2 finite ascending"):
        LookupGains((0.0, 0.5), (5.0, 0.0), np.zeros((2, 2, 3)))
    with pytest.raises(ValueError, match=r"gains: expected finite values of shape \(2, 2, 3\)"):
        LookupGains((0.0, 0.5), (0.0, 5.0), np.zeros((2, 3)))
