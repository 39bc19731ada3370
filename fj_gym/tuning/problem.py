"""`TuningProblem`: the one path every tuner scores gains through (the vector env).

A gain vector's **training cost** is its mean J over the K draws of the fixed
training scenario set (`fj_gym.task.scenario_sets`, K = 8 by default); its
**validated cost**, the figure every comparison reports, is its mean J over the
disjoint held-out validation set (128 draws), with the standard error, from
`validate(X)`. Both sets are the same for every tuner, seed and process.
`scenario_set=None` keeps the single-scenario objective (K = 1, the paper's
procedure): each candidate's env is reset with `seed`.

It is an `optimizers.FunctionProblem` whose objective is the batched env, so it
shares that class's counting rules: every distinct gain vector is charged once
(whatever K is), repeats are free cache hits, a batch that needs more than the
remaining budget raises `BudgetExceededError` before anything runs, and a
candidate whose evaluation raises is a failed evaluation (cost +inf) while the
run goes on. Configuration errors (a bad env keyword, an infeasible scenario
draw) raise in the constructor, before anything can be charged. Validation is
never charged; `validation_evaluations` counts its episodes.

The env keywords go to every env the problem builds (training, validation and the
probe), so the controller's PID form (`pid_form`, `pid_reference`) is chosen
there, e.g. ``TuningProblem({"scenario": "paper", "pid_form": "raw",
"pid_reference": "pre"})`` for the paper's form.
"""
from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from optimizers.points import point_keys
from optimizers.problem import FunctionProblem
from optimizers.checks import as_batch, as_points_in_box

from ..envs import ENV_ID
from ..sim.closed_loop import is_integrator_failure
from ..task.scenario_sets import set_size
from ..task.task_file import load_task

#: Most episodes simulated in one vector-env call (each holds ~2.5 MB of output buffers on `paper`).
EPISODES_PER_CALL = 200
KEPT_VECTOR_ENVS = 8
#: Per-joint and scalar metrics averaged over a candidate's draws in its info.
AVERAGED_METRICS = ("cost_ripple", "cost_settling", "cost_tracking", "ripple_Nm", "ripple_rms_Nm", "settling_s",
                    "settling_band_s", "tracking_rms_rad", "tracking_window_rms_rad", "tool_deviation_max_mm",
                    "barrier_violations", "energy_J")


@dataclass(frozen=True)
class Validation:
    """Held-out scores of n gain vectors over the V validation draws.

    mean (n,): mean J; se (n,): its standard error, sd(ddof=1)/√V; costs (n, V): J per draw (the
    same draws for every caller, so two gain vectors can be compared draw by draw); infos: n dicts
    of draw-averaged metrics (see `TuningProblem.evaluate`).
    """

    mean: np.ndarray
    se: np.ndarray
    costs: np.ndarray
    infos: list


class TuningProblem(FunctionProblem):
    """Score PID gain vectors on `FlexJointClearance-v0` in tuning mode, through the vector env.

    Parameters
    ----------
    env : str or dict
        The env id, or a dict of env keywords (optionally with "id"); e.g.
        ``{"scenario": "paper", "per_joint": True, "clearance_mm": 0.5}``. `mode` must be tuning;
        `normalize_actions` is forced off, so bounds and points are gains in the paper's box.
        The scenario options set the base that the scenario sets are drawn around. The
        controller's PID form is the env's too: ``{"pid_form": "raw", "pid_reference": "pre"}``
        scores the gains in the paper's form (every training and validation env gets the same
        keywords); each draw's J is still normalised by that draw's no-PID run.
    budget : int > 0
        Maximum number of charged evaluations (distinct gain vectors).
    seed : int >= 0
        Reset seed of every episode (with `scenario_set=None` and `randomize`, every candidate
        faces the same drawn scenario).
    batch_size : int > 0, optional
        Most candidates simulated in one vector-env call (default: EPISODES_PER_CALL // K).
    scenario_set : "train" or None
        "train" (default): the cost is the mean J over the training set. None: one episode of
        the env's own scenario per candidate (K = 1).
    train_size, validation_size : int, optional
        Draws in the training set (default 8) and the validation set (default 128; a task file's
        `[train] size` and `[validation] size` when one is given).
    task_file : path, optional
        A TOML task file (docs/task-file.md), given to every env as its `task_file` keyword: the
        arm, the scenario, the cost weights, the gain box (the problem's bounds), `per_joint` and
        the two sets' sizes, jitter and ranges. The same as ``env={"task_file": path}``.

    `evaluate(X)` takes (n, d) gains and returns (costs (n,), infos): per candidate the mean over
    its draws of every metric in AVERAGED_METRICS, plus `draw_costs` (K,), `cost`, `diverged` (any draw),
    `diverged_fraction`, `never_settled_fraction` (6,), `cached`, `failed` and `error`.
    `validate(X)` returns a `Validation`.
    """

    def __init__(self, env=ENV_ID, budget: int = 1000, seed: int = 0, batch_size: int | None = None,
                 scenario_set: str | None = "train", train_size: int | None = None,
                 validation_size: int | None = None, task_file=None):
        kwargs = {"id": env} if isinstance(env, str) else dict(env)
        self.env_id = kwargs.pop("id", ENV_ID)
        if task_file is not None:
            if kwargs.get("task_file") is not None:
                raise ValueError("task_file: give it once, as TuningProblem's argument or as an env keyword")
            kwargs["task_file"] = task_file
        train_size, validation_size = _task_sizes(kwargs.get("task_file"), train_size, validation_size)
        if kwargs.get("mode", "tuning") != "tuning":
            raise ValueError("env: TuningProblem scores whole episodes; mode must be 'tuning'")
        for key in ("scenario_set", "set_size"):
            if key in kwargs:
                raise ValueError(f"env: {key} is TuningProblem's own argument, not an env keyword here")
        if scenario_set not in ("train", None):
            raise ValueError(f"scenario_set: expected 'train' or None, got {scenario_set!r}")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed: expected a non-negative integer, got {seed!r}")
        kwargs["normalize_actions"] = False
        self.env_kwargs = kwargs
        self.seed = int(seed)
        self.scenario_set = scenario_set
        self.train_size = 1 if scenario_set is None else set_size("train", train_size)
        self.validation_size = set_size("validation", validation_size)
        if batch_size is None:
            batch_size = max(1, EPISODES_PER_CALL // self.train_size)
        if isinstance(batch_size, bool) or not isinstance(batch_size, (int, np.integer)) or batch_size < 1:
            raise ValueError(f"batch_size: expected a positive integer, got {batch_size!r}")
        self.batch_size = int(batch_size)
        self.validation_evaluations = 0
        self._vector_envs: dict = {}
        self._env_infos: dict[bytes, dict] = {}
        self._validated: dict[bytes, tuple[np.ndarray, dict]] = {}
        # Configuration errors surface here: building each env and drawing its scenario (the first
        # half of a reset, without the no-PID baseline's simulation) checks every scenario of its set.
        probe = gym.make(self.env_id, **self._set_kwargs(scenario_set, self.train_size)).unwrapped
        probe.begin_reset(self.seed, None if scenario_set is None else {"draw": 0})
        bounds = np.column_stack([probe.gain_low, probe.gain_high])
        probe.close()
        held_out = gym.make(self.env_id, **self._set_kwargs("validation", self.validation_size)).unwrapped
        held_out.begin_reset(self.seed, {"draw": 0})
        held_out.close()
        super().__init__(self._simulate, bounds, budget)

    def evaluate(self, X):
        costs, infos = super().evaluate(X)
        for row, key in enumerate(point_keys(as_batch(X, self.dim))):
            infos[row].update(self._env_infos.get(key, {}))
        return costs, infos

    def validate(self, X) -> Validation:
        """Mean J and its standard error over the held-out validation set; never charged.

        X: (n, d) or (d,) gains inside the bounds. Repeated points are answered from a cache.
        """
        X = as_points_in_box(X, self.bounds)
        keys = point_keys(X)
        new = [row for row, key in enumerate(keys) if key not in self._validated and key not in keys[:row]]
        if new:
            costs, infos = self._run_draws(X[new], "validation", self.validation_size)
            self.validation_evaluations += len(new) * self.validation_size
            for row, draw_costs, info in zip(new, costs, infos):
                self._validated[keys[row]] = (draw_costs, info)
        costs = np.stack([self._validated[key][0] for key in keys])
        size = costs.shape[1]
        se = costs.std(axis=1, ddof=1) / np.sqrt(size) if size > 1 else np.zeros(len(keys))
        return Validation(mean=costs.mean(axis=1), se=se, costs=costs,
                          infos=[dict(self._validated[key][1]) for key in keys])

    def close(self) -> None:
        for env in self._vector_envs.values():
            env.close()
        self._vector_envs.clear()

    # ----------------------------------------------------------------------
    def _set_kwargs(self, name, size) -> dict:
        kwargs = dict(self.env_kwargs)
        if name is not None:
            kwargs.update(scenario_set=name, set_size=size)
        return kwargs

    def _vector_env(self, name, size, n: int):
        """A vector env of n sub-envs on set `name`; a few are kept (tuners repeat their batch sizes)."""
        key = (name, n)
        if key in self._vector_envs:
            self._vector_envs[key] = self._vector_envs.pop(key)  # most recently used last
        else:
            while len(self._vector_envs) >= KEPT_VECTOR_ENVS:
                self._vector_envs.pop(next(iter(self._vector_envs))).close()
            self._vector_envs[key] = gym.make_vec(self.env_id, num_envs=n, vectorization_mode="vector_entry_point",
                                                  **self._set_kwargs(name, size))
        return self._vector_envs[key]

    def _run_draws(self, X: np.ndarray, name, size: int) -> tuple[np.ndarray, list]:
        """J per (candidate, draw) (n, size) and the draw-averaged infos of X's rows on set `name`."""
        costs = np.empty((X.shape[0], size))
        infos = []
        chunk_rows = self.batch_size if name == self.scenario_set else max(1, EPISODES_PER_CALL // size)
        for start in range(0, X.shape[0], chunk_rows):
            chunk = X[start:start + chunk_rows]
            n = chunk.shape[0] * size
            env = self._vector_env(name, size, n)
            options = None if name is None else {"draw": np.tile(np.arange(size), chunk.shape[0])}
            env.reset(seed=[self.seed] * n, options=options)
            _, rewards, _, _, batch_infos = env.step(np.repeat(chunk, size, axis=0))
            costs[start:start + chunk.shape[0]] = (-rewards).reshape(chunk.shape[0], size)
            for row in range(chunk.shape[0]):
                episodes = [unbatch_info(batch_infos, row * size + k) for k in range(size)]
                infos.append(average_infos(episodes, costs[start + row]))
        return costs, infos

    def _simulate(self, X: np.ndarray) -> np.ndarray:
        costs, infos = self._run_draws(X, self.scenario_set, self.train_size)
        for key, info in zip(point_keys(X), infos):
            self._env_infos[key] = info
        return costs.mean(axis=1)


def _task_sizes(task_file, train_size, validation_size) -> tuple:
    """(train_size, validation_size): the arguments, or else the task file's set sizes."""
    if task_file is None:
        return train_size, validation_size
    try:
        sets = load_task(task_file).sets
    except ValueError as error:
        raise ValueError(f"task_file: {error}") from None
    return (sets["train"].size if train_size is None else train_size,
            sets["validation"].size if validation_size is None else validation_size)


def average_infos(episodes: list, draw_costs: np.ndarray) -> dict:
    """One candidate's info from its per-draw episode infos: AVERAGED_METRICS averaged over the draws
    (+inf where a draw diverged), draw_costs, cost (their mean), diverged (any), diverged_fraction,
    integrator_failures (the draws whose run ended as one: a numerical failure, not the
    controller's), never_settled_fraction (6,), and the (shared) applied gains."""
    out = {}
    for name in AVERAGED_METRICS:
        values = [np.asarray(info[name], dtype=float) for info in episodes if name in info]
        if values:
            out[name] = np.mean(values, axis=0)
    diverged = np.array([bool(info.get("diverged", False)) for info in episodes])
    out["draw_costs"] = np.asarray(draw_costs, dtype=float).copy()
    out["cost"] = float(np.mean(out["draw_costs"]))
    out["diverged"] = bool(diverged.any())
    out["diverged_fraction"] = float(diverged.mean())
    out["integrator_failures"] = sum(is_integrator_failure(str(info.get("diverged_reason", ""))) for info in episodes)
    if all("never_settled" in info for info in episodes):
        out["never_settled_fraction"] = np.mean([np.asarray(info["never_settled"], dtype=float)
                                                 for info in episodes], axis=0)
    if episodes and "gains" in episodes[0]:
        out["gains"] = np.asarray(episodes[0]["gains"], dtype=float).copy()
    return out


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
