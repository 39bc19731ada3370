"""Native batched `FlexJointClearance-v0`: N gain vectors simulated in one compiled, thread-parallel call."""
from __future__ import annotations

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..sim.closed_loop import run_episodes
from ..task.episode import DEFAULT_STEP, prepare_baselines
from .flex_joint_clearance import FlexJointClearanceEnv
from .options import numeric_array


class FlexJointClearanceVectorEnv(VectorEnv):
    """`gym.make_vec("FlexJointClearance-v0", num_envs=N, vectorization_mode="vector_entry_point", **kwargs)`.

    Holds N `FlexJointClearanceEnv` sub-envs (same keywords) but never steps them one by one: every
    `step` gathers the N episodes and advances them in one `run_episodes` call (numba prange over
    the cores); the no-PID baselines that new scenarios need are batched the same way. Each
    episode touches only its own arrays, so results are bitwise those of N serial single envs
    with the same seeds and actions.

    * `reset(seed=s)` seeds sub-env i with s + i (a list of N seeds is also accepted);
      `options` go to every sub-env, and `options["reset_mask"]` (N bools) resets only some.
      With `scenario_set`, `options["draw"]` may be N ints: sub-env i takes draw `draw[i]`.
    * Autoreset: Gymnasium 1.x NEXT_STEP. The step after a sub-env ends resets it (its action is
      ignored) and returns reward 0, terminated = truncated = False.
    * Bad actions (wrong shape, non-finite, non-numeric) raise ValueError before anything runs.
    """

    metadata = {"render_modes": ["rgb_array"], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, **env_kwargs):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs: expected a positive integer, got {num_envs!r}")
        if env_kwargs.get("render_mode") == "human":
            raise ValueError("render_mode: the vector env supports None or 'rgb_array'")
        env_kwargs.pop("max_episode_steps", None)  # episodes end by themselves
        self.num_envs = int(num_envs)
        self.envs = [FlexJointClearanceEnv(**env_kwargs) for _ in range(self.num_envs)]
        first = self.envs[0]
        self.render_mode = first.render_mode
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(first.observation_space, self.num_envs)
        self.action_space = batch_space(first.action_space, self.num_envs)
        self._observations = np.zeros((self.num_envs,) + first.observation_space.shape, dtype=np.float32)
        self._autoreset = np.zeros(self.num_envs, dtype=bool)

    def reset(self, *, seed=None, options=None):
        seeds = self._seeds(seed)
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        mask = np.ones(self.num_envs, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        if mask.shape != (self.num_envs,):
            raise ValueError(f"reset_mask: expected {self.num_envs} bools, got shape {mask.shape}")
        chosen = np.flatnonzero(mask)
        draws = options.pop("draw", None)
        if draws is not None and not np.isscalar(draws):
            draws = list(draws)
            if len(draws) != self.num_envs:
                raise ValueError(f"draw: expected an int or {self.num_envs} ints, got {len(draws)}")
        per_env = [dict(options, **({} if draws is None else {"draw": draws if np.isscalar(draws) else draws[i]}))
                   for i in chosen]
        infos: dict = {}
        for i, info in zip(chosen, self._reset_some(chosen, [seeds[i] for i in chosen], per_env)):
            infos = self._add_info(infos, info, i)
        self._autoreset[chosen] = False
        return self._observations.copy(), infos

    def step(self, actions):
        actions = numeric_array(actions, "actions", self.action_space.shape)
        resetting = np.flatnonzero(self._autoreset)
        stepping = np.flatnonzero(~self._autoreset)
        checked = {i: self.envs[i].check_action(actions[i]) for i in stepping}  # all or nothing
        rewards = np.zeros(self.num_envs)
        terminated = np.zeros(self.num_envs, dtype=bool)
        truncated = np.zeros(self.num_envs, dtype=bool)
        infos: dict = {}
        for i, info in zip(resetting, self._reset_some(resetting, [None] * len(resetting), {})):
            infos = self._add_info(infos, info, i)
        if stepping.size:
            episodes, pids, ends = [], [], []
            for i in stepping:
                episode, pid, tick_end = self.envs[i].begin_step(*checked[i])
                episodes.append(episode)
                pids.append(pid)
                ends.append(tick_end)
            run_episodes(episodes, np.stack(pids), np.ones(len(episodes), dtype=bool), np.array(ends))
            for i in stepping:
                obs, reward, term, trunc, info = self.envs[i].finish_step()
                self._observations[i] = obs
                rewards[i], terminated[i], truncated[i] = reward, term, trunc
                infos = self._add_info(infos, info, i)
        self._autoreset = terminated | truncated
        return self._observations.copy(), rewards, terminated, truncated, infos

    def render(self):
        if self.render_mode is None:
            return None
        return tuple(env.render() for env in self.envs)

    def close_extras(self, **kwargs):
        for env in self.envs:
            env.close()

    # ----------------------------------------------------------------------
    def _seeds(self, seed) -> list:
        """Per-sub-env seeds from None, one non-negative int (s + i) or num_envs of them (None: unseeded)."""
        expected = f"a non-negative int or a list of {self.num_envs} of them"
        if seed is None:
            return [None] * self.num_envs
        if _is_seed(seed):
            return [int(seed) + i for i in range(self.num_envs)]
        if isinstance(seed, (str, bytes)) or not hasattr(seed, "__len__"):
            raise ValueError(f"seed: expected {expected}, got {seed!r}")
        seeds = list(seed)
        if len(seeds) != self.num_envs:
            raise ValueError(f"seed: expected {expected}, got {len(seeds)} seeds")
        bad = [s for s in seeds if s is not None and not _is_seed(s)]
        if bad:
            raise ValueError(f"seed: expected {expected}, got {bad[0]!r} among {seeds!r}")
        return [None if s is None else int(s) for s in seeds]

    def _reset_some(self, indices, seeds, options) -> list:
        """Reset sub-envs `indices`; options is one dict for all, or a list of one dict per index."""
        per_env = options if isinstance(options, list) else [options] * len(indices)
        scenarios = [self.envs[i].begin_reset(s, o) for i, s, o in zip(indices, seeds, per_env)]
        baselines = prepare_baselines(scenarios, self.envs[0].controller_gains, DEFAULT_STEP)
        infos = []
        for i, baseline in zip(indices, baselines):
            obs, info = self.envs[i].finish_reset(baseline)
            self._observations[i] = obs
            infos.append(info)
        return infos


def _is_seed(value) -> bool:
    """A non-negative integer that is not a bool (Gymnasium's seeds)."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_)) and value >= 0
