"""baselines.rl.initial_policy: a fresh PPO / SAC / TD3 policy starts at the chosen action (no simulation)."""
import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

from baselines.rl.initial_policy import EDGE, action_for_gains, start_at_action

TARGET = np.array([0.6, -0.3, 0.9])


class StubEnv(gym.Env):
    observation_space = spaces.Box(-5.0, 5.0, shape=(4,), dtype=np.float32)
    action_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return self.observation_space.sample(), {}

    def step(self, action):
        return self.observation_space.sample(), 0.0, True, False, {}


def _model(algo):
    import stable_baselines3

    cls = getattr(stable_baselines3, algo)
    kwargs = dict(policy_kwargs={"net_arch": [8]}, seed=0, device="cpu")
    if algo != "PPO":
        kwargs["learning_starts"] = 0
    return cls("MlpPolicy", StubEnv(), **kwargs)


@pytest.mark.parametrize("algo", ["PPO", "SAC", "TD3"])
def test_the_deterministic_action_is_the_target_for_every_observation(algo):
    model = _model(algo)
    observations = np.random.default_rng(1).uniform(-5, 5, size=(6, 4)).astype(np.float32)
    before, _ = model.predict(observations, deterministic=True)
    assert not np.allclose(before, TARGET, atol=0.05)  # the check can fail: a fresh policy is elsewhere
    start_at_action(model, TARGET, sigma=0.1 if algo != "TD3" else None)
    after, _ = model.predict(observations, deterministic=True)
    assert np.allclose(after, np.tile(TARGET, (6, 1)), atol=2 * EDGE)


def test_ppo_explores_with_the_given_scale():
    model = _model("PPO")
    start_at_action(model, TARGET, sigma=0.05)
    samples = np.array([model.predict(np.zeros(4, np.float32), deterministic=False)[0] for _ in range(400)])
    assert np.allclose(samples.mean(axis=0), TARGET, atol=0.02)
    assert np.allclose(samples[:, :2].std(axis=0), 0.05, rtol=0.25)  # the third sits near the clip at 1


def test_gains_map_onto_the_normalised_box_and_bad_input_is_named():
    low, high = np.array([-10.0, 0.0, 0.0]), np.array([10.0, 30.0, 30.0])
    assert np.allclose(action_for_gains([0.0, 15.0, 30.0], low, high), [0.0, 0.0, 1.0])
    with pytest.raises(ValueError, match="gains: expected shape"):
        action_for_gains([1.0, 2.0], low, high)
    model = _model("PPO")
    with pytest.raises(ValueError, match=r"action: expected 3 finite values in \[-1, 1\]"):
        start_at_action(model, [0.0, 2.0, 0.0])
    with pytest.raises(ValueError, match="sigma: expected a finite number > 0"):
        start_at_action(model, TARGET, sigma=0.0)
