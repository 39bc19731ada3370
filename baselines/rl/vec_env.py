"""The native vector env of `FlexJointClearance-v0` as a stable-baselines3 `VecEnv`.

`gym.make_vec(..., vectorization_mode="vector_entry_point")` returns a Gymnasium 1.x
`VectorEnv`: batched episodes in one compiled call, NEXT_STEP autoreset, infos as a dict of
arrays. SB3 wants its own `VecEnv`: same-step autoreset with the last observation in
`infos[i]["terminal_observation"]`, and one info dict per sub-env. `NativeVecEnv` translates:
after a step that ends some episodes it resets exactly those sub-envs at once (one batched
call for their no-PID baselines), so SB3 never sees the native env's reward-0 reset step.
"""
from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvWrapper

from fj_gym.envs import ENV_ID
from fj_gym.tuning.problem import unbatch_info


class NativeVecEnv(VecEnv):
    """SB3 `VecEnv` over a Gymnasium `VectorEnv` of fj-gym (sub-envs in `vector_env.envs`).

    Seeds given through `seed(s)` reach the next `reset()` as s, s + 1, ...; options set with
    `set_options` go to that reset too (the native env takes one options dict for all sub-envs,
    so the first sub-env's options are used).
    """

    def __init__(self, vector_env: gym.vector.VectorEnv):
        self.vector_env = vector_env
        self.envs = list(getattr(vector_env, "envs", []))
        super().__init__(vector_env.num_envs, vector_env.single_observation_space,
                         vector_env.single_action_space)
        self._actions: np.ndarray | None = None

    # ------------------------------------------------------------ VecEnv API
    def reset(self):
        seeds = None if all(seed is None for seed in self._seeds) else list(self._seeds)
        options = dict(self._options[0]) if self._options and self._options[0] else None
        observations, infos = self.vector_env.reset(seed=seeds, options=options)
        self.reset_infos = [unbatch_info(infos, i) for i in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return observations

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions).reshape((self.num_envs,) + self.action_space.shape)

    def step_wait(self):
        observations, rewards, terminated, truncated, infos = self.vector_env.step(self._actions)
        dones = terminated | truncated
        per_env = [unbatch_info(infos, i) for i in range(self.num_envs)]
        for i in np.flatnonzero(dones):
            per_env[i]["terminal_observation"] = observations[i].copy()
            per_env[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        if dones.any():
            # Same-step autoreset, as SB3 expects: only the finished sub-envs are reset.
            reset_observations, reset_infos = self.vector_env.reset(options={"reset_mask": dones})
            observations = observations.copy()
            observations[dones] = reset_observations[dones]
            for i in np.flatnonzero(dones):
                self.reset_infos[i] = unbatch_info(reset_infos, i)
        return observations, rewards.astype(np.float32), dones, per_env

    def close(self) -> None:
        self.vector_env.close()

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self.envs[i], attr_name) for i in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        for i in self._get_indices(indices):
            setattr(self.envs[i], attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        return [getattr(self.envs[i], method_name)(*method_args, **method_kwargs) for i in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]  # the sub-envs are bare envs


def make_native_vec_env(env_kwargs: dict, n_envs: int, seed: int | None = None) -> NativeVecEnv:
    """`NativeVecEnv` of `n_envs` `FlexJointClearance-v0` sub-envs with `env_kwargs`, seeded seed, seed + 1, ...

    SB3 needs a symmetric action box, so `normalize_actions` is forced on ([-1, 1] onto the gain box).
    """
    kwargs = dict(env_kwargs)
    kwargs["normalize_actions"] = True
    vector_env = gym.make_vec(ENV_ID, num_envs=n_envs, vectorization_mode="vector_entry_point", **kwargs)
    venv = NativeVecEnv(vector_env)
    if seed is not None:
        venv.seed(seed)
    return venv


class RewardFloor(VecEnvWrapper):
    """Floor each episode's return at `floor` (default −10): a step's reward is at least
    `floor` minus the return its episode has had so far.

    A diverged run costs at most J_CAP + 1 (4, `fj_gym.task.metrics.diverged_cost`; it cost 1000
    when this wrapper was written, an outlier that set the scale of every advantage and value
    target of a batch). The floor keeps divergence the worst outcome by far (10 × untuned) and the
    ranking of everything else. In tuning mode (one step per episode) it clips the reward. In
    scheduling mode (the return is −J, paid over the segments) a floor on each step instead
    would make diverging early cheaper than finishing a costly episode, and the policy would
    learn to diverge on purpose; floored as a return, ending early never pays.
    In rl-zoo3 YAML: `vec_env_wrapper: [{baselines.rl.vec_env.RewardFloor: {floor: -10}}]`.
    """

    def __init__(self, venv, floor: float = -10.0):
        super().__init__(venv)
        self.floor = float(floor)
        if not np.isfinite(self.floor) or self.floor >= 0:
            raise ValueError(f"RewardFloor: floor must be a finite negative reward, got {floor!r}")
        self.episode_returns = np.zeros(self.num_envs)

    def reset(self):
        self.episode_returns[:] = 0.0
        return self.venv.reset()

    def step_wait(self):
        observations, rewards, dones, infos = self.venv.step_wait()
        rewards = np.maximum(rewards, self.floor - self.episode_returns)
        self.episode_returns += rewards
        self.episode_returns[dones] = 0.0
        return observations, rewards.astype(np.float32), dones, infos


class LogCostReward(VecEnvWrapper):
    """Tuning mode: reward −log J instead of −J (J clamped at `min_cost` from below).

    The log is monotone, so the best gains are the same, and bounded: a diverged run gets at
    least −log(J_CAP + 1) = −log 4 ≈ −1.4 (`fj_gym.task.metrics.diverged_cost`), J = 1 (untuned)
    0, better gains a positive reward. In rl-zoo3 YAML: `vec_env_wrapper: [baselines.rl.vec_env.LogCostReward]`.
    """

    def __init__(self, venv, min_cost: float = 1e-3):
        super().__init__(venv)
        self.min_cost = float(min_cost)
        if not np.isfinite(self.min_cost) or self.min_cost <= 0:
            raise ValueError(f"LogCostReward: min_cost must be a finite positive cost, got {min_cost!r}")

    def reset(self):
        return self.venv.reset()

    def step_wait(self):
        observations, rewards, dones, infos = self.venv.step_wait()
        costs = np.maximum(-np.asarray(rewards, dtype=float), self.min_cost)
        return observations, (-np.log(costs)).astype(np.float32), dones, infos
