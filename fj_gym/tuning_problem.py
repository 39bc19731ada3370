"""`TuningProblem`: the one path every tuner scores gains through (the vector env).

It is an `optimizers.FunctionProblem` whose objective is the batched env, so it
shares that class's counting rules: every distinct gain vector simulated is
charged once, repeats are free cache hits, a batch that needs more than the
remaining budget raises `BudgetExceededError` before anything runs, and a
candidate whose evaluation raises is a failed evaluation (cost +inf) while the
run goes on.
"""
from __future__ import annotations

import gymnasium as gym
import numpy as np

from optimizers.problem import FunctionProblem

from .envs import ENV_ID

DEFAULT_BATCH = 50
KEPT_VECTOR_ENVS = 8


class TuningProblem(FunctionProblem):
    """Score PID gain vectors on `FlexJointClearance-v0` in tuning mode, through the vector env.

    Parameters
    ----------
    env : str or dict
        The env id, or a dict of env keywords (optionally with "id"); e.g.
        ``{"scenario": "short", "per_joint": True, "clearance_mm": 0.5}``. `mode` must be tuning;
        `normalize_actions` is forced off, so bounds and points are gains in the paper's box.
    budget : int > 0
        Maximum number of charged evaluations.
    seed : int
        Every candidate's env is reset with this seed, so with `randomize` all candidates
        face the same drawn scenario (a fair comparison).
    batch_size : int > 0
        Most candidates simulated in one vector-env call (default 50, the fish-swarm population).

    `evaluate(X)` takes (n, d) gains and returns (costs (n,), infos): the env `info` of each
    candidate plus `cached`, `failed` and `error`.
    """

    def __init__(self, env=ENV_ID, budget: int = 1000, seed: int = 0, batch_size: int = DEFAULT_BATCH):
        kwargs = {"id": env} if isinstance(env, str) else dict(env)
        self.env_id = kwargs.pop("id", ENV_ID)
        if kwargs.get("mode", "tuning") != "tuning":
            raise ValueError("env: TuningProblem scores whole episodes; mode must be 'tuning'")
        kwargs["normalize_actions"] = False
        if isinstance(batch_size, bool) or not isinstance(batch_size, (int, np.integer)) or batch_size < 1:
            raise ValueError(f"batch_size: expected a positive integer, got {batch_size!r}")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed: expected a non-negative integer, got {seed!r}")
        self.env_kwargs = kwargs
        self.seed = int(seed)
        self.batch_size = int(batch_size)
        self._vector_envs: dict[int, gym.vector.VectorEnv] = {}
        self._env_infos: dict[bytes, dict] = {}
        probe = gym.make(self.env_id, **kwargs).unwrapped
        bounds = np.column_stack([probe.gain_low, probe.gain_high])
        probe.close()
        super().__init__(self._simulate, bounds, budget)

    def evaluate(self, X):
        costs, infos = super().evaluate(X)
        points = np.ascontiguousarray(np.atleast_2d(np.asarray(X, dtype=float)) + 0.0)
        for row, info in enumerate(infos):
            info.update(self._env_infos.get(points[row].tobytes(), {}))
        return costs, infos

    def close(self) -> None:
        for env in self._vector_envs.values():
            env.close()
        self._vector_envs.clear()

    # ----------------------------------------------------------------------
    def _vector_env(self, n: int):
        """A vector env of n sub-envs; a few sizes are kept (tuners repeat their batch sizes)."""
        if n in self._vector_envs:
            self._vector_envs[n] = self._vector_envs.pop(n)  # most recently used last
        else:
            while len(self._vector_envs) >= KEPT_VECTOR_ENVS:
                self._vector_envs.pop(next(iter(self._vector_envs))).close()
            self._vector_envs[n] = gym.make_vec(self.env_id, num_envs=n, vectorization_mode="vector_entry_point",
                                                **self.env_kwargs)
        return self._vector_envs[n]

    def _simulate(self, X: np.ndarray) -> np.ndarray:
        costs = np.empty(X.shape[0])
        for start in range(0, X.shape[0], self.batch_size):
            chunk = X[start:start + self.batch_size]
            env = self._vector_env(chunk.shape[0])
            env.reset(seed=[self.seed] * chunk.shape[0])
            _, rewards, _, _, infos = env.step(chunk)
            costs[start:start + chunk.shape[0]] = -rewards
            for row in range(chunk.shape[0]):
                key = np.ascontiguousarray(chunk[row] + 0.0).tobytes()
                self._env_infos[key] = unbatch_info(infos, row)
        return costs


def unbatch_info(infos: dict, index: int) -> dict:
    """Sub-env `index`'s info from a Gymnasium vector-env info dict (masks `_key` dropped)."""
    out = {}
    for key, value in infos.items():
        if key.startswith("_"):
            continue
        mask = infos.get(f"_{key}")
        if mask is not None and not mask[index]:
            continue
        out[key] = unbatch_info(value, index) if isinstance(value, dict) else value[index]
    return out
