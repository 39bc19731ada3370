"""Score any predictor with `predict(obs)` on held-out scenarios, one fj-bench-style row per run.

A *predictor* maps a batch of observations (n, obs_dim) to actions in [-1, 1] (the env with
`normalize_actions=True`), SB3 style: `predict(obs, deterministic=True)` returning the actions
or an `(actions, state)` pair. Three kinds ship here or in SB3:

* an SB3 model (`PPO.load(...)`), wrapped in `NormalizedPolicy` when it was trained under
  `VecNormalize` (the saved observation statistics go with it);
* `ConstantGains`: a fixed-gain PID, e.g. the paper's (10, 23, 25) or a tuner's `result.best_x`;
* anything else with that method (a gain schedule, a lookup table).

A *run* is one (predictor, scenario, seed): every draw of the scenario's held-out validation
set (`fj_gym.task.scenario_sets`, the draws `TuningProblem.validate` uses) runs one whole
episode, in tuning mode one step with the proposed gains, in scheduling mode step after step
until the episode ends; the row's `val_cost` is the mean J over the draws and `val_se` its
standard error, the same fields `fj-bench` writes (fj_gym/bench/runner.py), so RL rows and
tuner rows go into one table.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np

from fj_gym.bench.runner import provenance, provenance_fields
from fj_gym.envs import ENV_ID
from fj_gym.constants import PID_HIGH, PID_LOW
from fj_gym.task.scenario_sets import set_size
from fj_gym.tuning.problem import unbatch_info

from .algorithms import ALGORITHMS

#: most episodes simulated in one vector-env call (each holds ~2.5 MB of buffers on `paper`)
EPISODES_PER_CALL = 64


@dataclass(frozen=True)
class EvalScenario:
    """A held-out scenario: a label for the row and the env keywords that make it.

    `env_kwargs` are `FlexJointClearance-v0` keywords (`scenario`, `clearance_mm`, `payload_kg`,
    `mode`, `segment_s`, ...); `normalize_actions` and `scenario_set` are set by the evaluator.
    """

    label: str
    env_kwargs: dict = field(default_factory=dict)

    @classmethod
    def from_kwargs(cls, env_kwargs: dict) -> "EvalScenario":
        """Label "short" or "short clearance_mm=0.4 payload_kg=2" from the keywords that set it."""
        kwargs = dict(env_kwargs)
        scenario = kwargs.get("scenario", "paper")
        parts = [str(getattr(scenario, "name", scenario))]
        parts += [f"{key}={value}" for key, value in sorted(kwargs.items())
                  if key not in ("scenario", "mode", "segment_s", "per_joint")]
        return cls(" ".join(parts), kwargs)


@dataclass(frozen=True)
class ConstantGains:
    """A fixed-gain PID as a predictor: the same gains for every observation.

    gains: (3,) shared [Kp, Ki, Kd] or (18,) per joint, in the paper's gain box (Kp ∈ [−20, 20],
    Ki, Kd ∈ [−30, 30]); `predict` returns them mapped onto [−1, 1].
    """

    gains: tuple
    name: str = "constant-gains"

    def normalized(self) -> np.ndarray:
        gains = np.asarray(self.gains, dtype=float)
        low, high = np.tile(PID_LOW, gains.size // 3), np.tile(PID_HIGH, gains.size // 3)
        return 2.0 * (gains - low) / (high - low) - 1.0

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        batch = np.atleast_2d(observation).shape[0]
        return np.tile(self.normalized(), (batch, 1)).astype(np.float32), state


#: the amortized PPO policy shipped with the package (training seed 0 of `scripts/rl_study.py`)
SHIPPED_AMORTIZED_POLICY = Path(__file__).resolve().parent / "policies" / "ppo-amortized"


class NormalizedPolicy:
    """An SB3 model with the observation statistics of the `VecNormalize` it was trained under.

    `predict` normalizes the raw observations as training did, then asks the model.
    `vec_normalize` may be None (a model trained without normalization).
    """

    def __init__(self, model, vec_normalize=None, name: str = "policy"):
        self.model = model
        self.vec_normalize = vec_normalize
        self.name = name

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        if self.vec_normalize is not None:
            observation = self.vec_normalize.normalize_obs(np.asarray(observation, dtype=np.float32))
        return self.model.predict(observation, state=state, episode_start=episode_start,
                                  deterministic=deterministic)

    @classmethod
    def load(cls, run_dir, algo: str | None = None, name: str | None = None,
             which: str = "final") -> "NormalizedPolicy":
        """Load a trained policy and its observation statistics (CPU) from either layout:

        * `fj-train --out run_dir`: `model.zip`, `vecnormalize.pkl`, the algorithm from `summary.json`;
        * an rl-zoo3 run folder (`logs/<algo>/FlexJointClearance-v0_<n>/`): `FlexJointClearance-v0.zip`
          (the final model), `FlexJointClearance-v0/vecnormalize.pkl`, the algorithm from
          `FlexJointClearance-v0/args.yml` (`zoo_run_files`).

        algo: "ppo", "sac" or "td3", if the folder does not say. which: "final" (the model at the end of
        training) or "best" (an fj-train folder only: `best_model.zip` and `best_vecnormalize.pkl`, the
        learning curve's best point, `TrainConfig.keep_best`).
        """
        from stable_baselines3.common.vec_env import VecNormalize

        from .algorithms import algorithm_class

        if which not in ("final", "best"):
            raise ValueError(f"which: expected 'final' or 'best', got {which!r}")
        model_path, stats_path, saved_algo = run_files(Path(run_dir))
        if which == "best":
            if model_path.name != FJ_TRAIN_MODEL:
                raise ValueError(f"which='best': {run_dir} is an rl-zoo3 folder; its best model has no statistics "
                                 "of its own (load the final one)")
            model_path, stats_path = (path.with_name(f"best_{path.name}") for path in (model_path, stats_path))
        algo = algo or saved_algo
        if algo is None:
            raise ValueError(f"run_dir {run_dir}: no summary.json or args.yml names the algorithm; pass algo=")
        model = algorithm_class(algo).load(model_path, device="cpu")
        vec_normalize = None
        if stats_path.exists():
            import pickle

            with open(stats_path, "rb") as handle:
                vec_normalize = pickle.load(handle)  # VecNormalize pickles its statistics without the venv
            if not isinstance(vec_normalize, VecNormalize):
                raise TypeError(f"{stats_path}: expected VecNormalize statistics, got {type(vec_normalize).__name__}")
            vec_normalize.training = False
        return cls(model, vec_normalize, name or f"{algo}-policy")


#: what `fj-train --out DIR` writes: the model and the observation statistics
FJ_TRAIN_MODEL, FJ_TRAIN_STATS = "model.zip", "vecnormalize.pkl"


def run_files(run_dir: Path) -> tuple[Path, Path, str | None]:
    """(model zip, VecNormalize pickle (may be absent), algorithm or None) of an fj-train or rl-zoo3 run folder."""
    import json

    if (run_dir / FJ_TRAIN_MODEL).is_file():
        summary = run_dir / "summary.json"
        algo = json.loads(summary.read_text())["config"]["algo"] if summary.is_file() else None
        return run_dir / FJ_TRAIN_MODEL, run_dir / FJ_TRAIN_STATS, algo
    if (run_dir / f"{ENV_ID}.zip").is_file():
        return zoo_run_files(run_dir)
    raise FileNotFoundError(f"run_dir {run_dir}: neither an fj-train folder ({FJ_TRAIN_MODEL}) nor an rl-zoo3 "
                            f"run folder ({ENV_ID}.zip, e.g. logs/ppo/{ENV_ID}_1)")


def zoo_run_files(run_dir: Path) -> tuple[Path, Path, str | None]:
    """rl-zoo3's layout (`ExperimentManager.save_trained_model`): the final model `<env id>.zip` in the
    run folder, `<env id>/vecnormalize.pkl` and `<env id>/args.yml` (the command line) beside it."""
    params = run_dir / ENV_ID
    algo = None
    args_path = params / "args.yml"
    if args_path.is_file():
        algo = read_zoo_yaml(args_path).get("algo")
    elif run_dir.parent.name in ALGORITHMS:  # logs/<algo>/<env id>_<n>
        algo = run_dir.parent.name
    return run_dir / f"{ENV_ID}.zip", params / FJ_TRAIN_STATS, algo


def read_zoo_yaml(path: Path) -> dict:
    """An rl-zoo3 args.yml or config.yml, read safely as a dict (rl-zoo3 dumps an OrderedDict, with tuples)."""
    import yaml

    class ZooArgsLoader(yaml.SafeLoader):
        pass

    def ordered_dict(loader, node):
        (pairs,) = loader.construct_sequence(node, deep=True)
        return dict(pairs)

    ZooArgsLoader.add_constructor("tag:yaml.org,2002:python/object/apply:collections.OrderedDict", ordered_dict)
    ZooArgsLoader.add_constructor("tag:yaml.org,2002:python/tuple",
                                  lambda loader, node: tuple(loader.construct_sequence(node, deep=True)))
    loaded = yaml.load(path.read_text(), Loader=ZooArgsLoader)  # noqa: S506 - a SafeLoader subclass
    return loaded if isinstance(loaded, dict) else {}


def _actions(predictor, observations) -> np.ndarray:
    answer = predictor.predict(observations, deterministic=True)
    actions = answer[0] if isinstance(answer, tuple) else answer
    return np.asarray(actions, dtype=np.float64).reshape(observations.shape[0], -1)


def run_episodes(predictor, env_kwargs: dict, draws, seed: int, scenario_set: str | None = "validation",
                 size: int | None = None) -> list[dict]:
    """One whole episode per draw; returns per draw {cost, ripple_Nm, settling_s, tracking_rms_rad,
    diverged, gains} (gains: the mean over the episode's steps of the applied gains).

    draws: indices into the scenario set (or, with `scenario_set=None`, a count of episodes of
    the env's own, possibly randomized, scenario; sub-env i is reset with seed + i).
    """
    draws = list(draws)
    kwargs = dict(env_kwargs, normalize_actions=True)
    if scenario_set is not None:
        kwargs.update(scenario_set=scenario_set, set_size=size)
    results: list[dict] = []
    for start in range(0, len(draws), EPISODES_PER_CALL):
        chunk = draws[start:start + EPISODES_PER_CALL]
        envs = gym.make_vec(ENV_ID, num_envs=len(chunk), vectorization_mode="vector_entry_point", **kwargs)
        try:
            options = None if scenario_set is None else {"draw": chunk}
            observations, _ = envs.reset(seed=seed + start, options=options)
            finished: dict[int, dict] = {}
            gain_sums = np.zeros((len(chunk), envs.envs[0].gain_dim))
            steps = np.zeros(len(chunk))
            while len(finished) < len(chunk):
                actions = _actions(predictor, observations)
                observations, _, terminated, truncated, infos = envs.step(actions.astype(np.float32))
                for i in range(len(chunk)):
                    if i in finished:
                        continue
                    info = unbatch_info(infos, i)
                    gain_sums[i] += info["gains"]
                    steps[i] += 1
                    if terminated[i] or truncated[i]:
                        metrics = info.get("episode_metrics", info)
                        finished[i] = {
                            "cost": float(metrics["cost"]),
                            "ripple_Nm": np.asarray(metrics["ripple_Nm"], dtype=float),
                            "settling_s": np.asarray(metrics["settling_s"], dtype=float),
                            "tracking_rms_rad": np.asarray(metrics["tracking_rms_rad"], dtype=float),
                            "diverged": bool(metrics["diverged"]),
                            "gains": gain_sums[i] / steps[i], "steps": int(steps[i]),
                        }
            results += [finished[i] for i in range(len(chunk))]
        finally:
            envs.close()
    return results


def evaluate_predictor(predictor, scenarios, seeds=(0,), *, name: str | None = None, draws=None,
                       plan: str = "rl", kind: str = "policy", budget: int = 0, evaluations: int | None = None,
                       scenario_set: str | None = "validation", extra: dict | None = None) -> list[dict]:
    """Score `predictor` on each scenario and seed; one row per (scenario, seed), fj-bench fields.

    scenarios: `EvalScenario`s, env-keyword dicts or registered scenario names. draws: indices of
    the validation set (default all 64; with `scenario_set=None` the number of episodes).
    evaluations: the row's charged-evaluation count (default the episodes per draw: 1, a policy that
    proposes gains in one evaluation); budget: the row's budget field. `extra` is merged into
    every row (e.g. training wall time, timesteps). An exception in one run becomes that row's
    `error`; the others go on.
    """
    fields = provenance_fields(provenance())
    label = name or getattr(predictor, "name", type(predictor).__name__)
    if draws is None:
        draws = range(set_size("validation")) if scenario_set is not None else range(8)
    draws = list(draws)
    rows = []
    for scenario in scenarios:
        if isinstance(scenario, str):
            scenario = EvalScenario(scenario, {"scenario": scenario})
        elif isinstance(scenario, dict):
            scenario = EvalScenario.from_kwargs(scenario)
        for seed in seeds:
            started = time.perf_counter()
            row = {"plan": plan, "kind": kind, "tuner": label, "scenario": scenario.label, "seed": int(seed),
                   "budget": int(budget), "error": None,
                   "mode": scenario.env_kwargs.get("mode", "tuning"), "coordinates": "gains"}
            try:
                episodes = run_episodes(predictor, scenario.env_kwargs, draws, int(seed), scenario_set)
                costs = np.array([episode["cost"] for episode in episodes])
                gains = np.array([episode["gains"] for episode in episodes])
                row.update(
                    dim=int(gains.shape[1]),
                    evaluations=int(evaluations if evaluations is not None else 1),
                    val_cost=float(costs.mean()),
                    val_se=float(costs.std(ddof=1) / np.sqrt(costs.size)) if costs.size > 1 else 0.0,
                    val_n_draws=int(costs.size), val_costs=costs.tolist(),
                    ripple_Nm=np.mean([e["ripple_Nm"] for e in episodes], axis=0).tolist(),
                    settling_s=np.mean([e["settling_s"] for e in episodes], axis=0).tolist(),
                    tracking_rms_rad=np.mean([e["tracking_rms_rad"] for e in episodes], axis=0).tolist(),
                    diverged_fraction=float(np.mean([e["diverged"] for e in episodes])),
                    best_gains=gains.mean(axis=0).tolist(), gains_per_draw=gains.tolist(),
                    steps_per_episode=int(episodes[0]["steps"]))
            except Exception as exc:  # noqa: BLE001 - a failing run is a row, the others go on
                row["error"] = f"{type(exc).__name__}: {exc}"
            row["wall_s"] = time.perf_counter() - started
            row.update(extra or {})
            row.update(fields)
            rows.append(row)
    return rows
