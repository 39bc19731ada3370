"""`fj-train`: SB3 PPO, SAC or TD3 on `FlexJointClearance-v0`, in one file (CleanRL style).

Modes (the env's `mode`):

* **tuning** (a contextual bandit: one step = one whole closed-loop episode, reward −J). Over
  `randomize` ranges (the default of the YAML: clearance 0–0.5 mm, payload 0–5 kg, as a fixed
  sample of 256 draws of the training scenario set) this trains the **amortized tuner**: a
  policy that reads the scenario's descriptor and no-PID response and proposes gains in one
  evaluation. Over one scenario it is RL as a plain tuner.
* **scheduling** (the gain-scheduling MDP): the gains change every `segment_s`; each step
  pays its segment's share of J's ripple term, the last the rest: the return is −J. Trained on the draws of the training scenario set.

What a run does, and writes to `--out DIR` (a new or empty folder):

1. builds the native vector env (`gym.make_vec(..., vectorization_mode="vector_entry_point")`,
   one compiled call per step for all sub-envs) as an SB3 VecEnv (`baselines.rl.vec_env`),
   then VecMonitor → RewardFloor → VecNormalize as the hyperparameters say;
2. seeds Python, NumPy, torch, the action space and sub-env i (seed + i) from `--seed`;
3. trains with a tqdm progress bar, logging to `progress.csv` and TensorBoard (events in DIR), and every
   `--eval-every` timesteps scores the deterministic policy on `--eval-draws` held-out draws
   (`learning_curve.csv`: timesteps, mean J, its SE);
4. saves `model.zip` and `vecnormalize.pkl` (the observation statistics the policy needs), and
   `summary.json`: the configuration, hyperparameters, wall time, the training throughput
   (`throughput`: env steps/s and episodes/s over the training time less the learning curve's
   scoring), and the final evaluation of the policy and of the paper's gains on the held-out
   draws of each evaluation scenario.

Every argument is checked before `--out` is created: bad input leaves no folder behind.

Examples::

    fj-train --algo ppo --mode tuning --scenario short --timesteps 2000 --out runs/ppo-amortized
    fj-train --algo sac --mode scheduling --scenario short --segment-s 0.1 --timesteps 2000 --out runs/sac-sched
    python -m baselines.rl.train --algo td3 --scenario-set train --scenario short --timesteps 500 --out runs/td3

Load a trained policy and propose gains::

    from baselines.rl.evaluate import NormalizedPolicy, evaluate_predictor
    policy = NormalizedPolicy.load("runs/ppo-amortized")
    rows = evaluate_predictor(policy, [{"scenario": "short", "clearance_mm": 0.4}], draws=range(8))

Bad command-line input prints one line on stderr and exits with status 2.
"""
from __future__ import annotations

import argparse
import ast
import importlib
import json
import os
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from fj_gym.constants import PAPER_GAINS
from fj_gym.envs import ENV_ID
from fj_gym.task.warmup import warm_up

from .algorithms import ALGORITHMS, ON_POLICY_ALGORITHMS, UsageError, algorithm_class

MODES = ("tuning", "scheduling")
HYPERPARAMS_DIR = Path(__file__).resolve().parent / "hyperparams"
#: keys of an rl-zoo3 hyperparameter entry that are not algorithm keywords
ZOO_KEYS = ("env_kwargs", "vec_env_wrapper", "normalize", "n_envs", "n_timesteps", "policy", "noise_type",
            "noise_std", "env_wrapper", "frame_stack", "callback")
#: applied gain vectors of the first steps kept in the summary (same seed, same list)
FIRST_GAINS_KEPT = 32


def hyperparams_key(mode: str) -> str:
    """The YAML key of a mode: the env id (what rl_zoo3 reads) for tuning, `<id>/scheduling` otherwise."""
    return ENV_ID if mode == "tuning" else f"{ENV_ID}/scheduling"


def load_hyperparams(algo: str, mode: str, path=None) -> dict:
    """The rl-zoo3 entry of `algo` and `mode` from `path` (default baselines/rl/hyperparams/<algo>.yml)."""
    import yaml

    path = Path(path) if path is not None else HYPERPARAMS_DIR / f"{algo}.yml"
    try:
        entries = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise UsageError(f"hyperparams: cannot read {path}: {exc.strerror}") from None
    key = hyperparams_key(mode)
    if not isinstance(entries, dict) or key not in entries:
        raise UsageError(f"hyperparams: {path} has no entry {key!r}")
    return dict(entries[key])


def algorithm_kwargs(algo: str, hyperparams: dict, n_actions: int) -> dict:
    """Keyword arguments of the SB3 constructor from an rl-zoo3 entry (policy_kwargs and noise resolved)."""
    kwargs = {key: value for key, value in hyperparams.items() if key not in ZOO_KEYS}
    if isinstance(kwargs.get("policy_kwargs"), str):
        # rl-zoo3 writes policy_kwargs as a Python expression such as "dict(net_arch=[64, 64])".
        kwargs["policy_kwargs"] = eval(kwargs["policy_kwargs"], {"__builtins__": {}, "dict": dict})  # noqa: S307
    noise_type = hyperparams.get("noise_type")
    if noise_type is not None:
        from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

        sigma = float(hyperparams.get("noise_std", 0.1)) * np.ones(n_actions)
        noise = {"normal": NormalActionNoise, "ornstein-uhlenbeck": OrnsteinUhlenbeckActionNoise}.get(noise_type)
        if noise is None:
            raise UsageError(f"noise_type: expected 'normal' or 'ornstein-uhlenbeck', got {noise_type!r}")
        kwargs["action_noise"] = noise(mean=np.zeros(n_actions), sigma=sigma)
    if algo == "ppo":
        kwargs.pop("learning_starts", None)
    return kwargs


def normalize_kwargs(hyperparams: dict) -> dict | None:
    """VecNormalize keywords from the entry's `normalize` (a bool or a dict written as a string); None: off."""
    value = hyperparams.get("normalize", False)
    if isinstance(value, str):
        value = ast.literal_eval(value)
    if value is True:
        return {}
    if not value:
        return None
    return dict(value)


def wrap_vec_env(venv, hyperparams: dict):
    """Apply the entry's `vec_env_wrapper` list ([{"module.Class": {kwargs}}, ...] or names), in order."""
    wrappers = hyperparams.get("vec_env_wrapper") or []
    for spec in wrappers if isinstance(wrappers, list) else [wrappers]:
        name, kwargs = (next(iter(spec.items())) if isinstance(spec, dict) else (spec, {}))
        module, _, class_name = name.rpartition(".")
        venv = getattr(importlib.import_module(module), class_name)(venv, **(kwargs or {}))
    return venv


# ----------------------------------------------------------------- config
@dataclass
class TrainConfig:
    """One training run. env_kwargs override the YAML entry's env_kwargs key by key (the training
    distribution, `DISTRIBUTION_KEYS`, as a whole: see `resolved_env_kwargs`).

    timesteps / n_envs None: the YAML's n_timesteps / n_envs. eval_every 0: no learning curve.
    eval_scenarios: env-keyword dicts of the held-out scenarios (each scored on its validation
    draws); empty: the training env's own base scenario (randomize and scenario_set removed).
    eval_draws: validation draws per held-out scenario for the learning curve and the final
    evaluation (0: no final evaluation), from draw ``eval_first_draw`` on (a study that scores on
    draws 0..n-1 selects on later ones). start_gains: the gains the policy starts at for every
    observation (`initial_policy.start_at_action`; None: SB3's fresh policy), start_sigma its
    exploration scale (PPO, SAC). keep_best: save the model of the learning curve's best point
    (t = 0 included: the start) as best_model.zip (and best_vecnormalize.pkl).
    """

    algo: str = "ppo"
    mode: str = "tuning"
    out: str = "fj-train-output"
    seed: int = 0
    timesteps: int | None = None
    n_envs: int | None = None
    env_kwargs: dict = field(default_factory=dict)
    hyperparams_path: str | None = None
    hyperparams_overrides: dict = field(default_factory=dict)
    eval_scenarios: list = field(default_factory=list)
    eval_draws: int = 16
    eval_every: int = 0
    progress: bool = True
    device: str = "cpu"
    eval_first_draw: int = 0
    start_gains: tuple | None = None
    start_sigma: float | None = None
    keep_best: bool = False


#: the env keywords that make the training distribution (replaced together, see resolved_env_kwargs)
DISTRIBUTION_KEYS = ("randomize", "scenario_set", "set_size")


def resolved_env_kwargs(config: TrainConfig, hyperparams: dict) -> dict:
    """The training env's keywords: YAML env_kwargs, then the config's.

    The training distribution is `randomize`, `scenario_set` and `set_size` together: a config
    naming any of them replaces all three of the YAML's (a plain `scenario_set="train"` is the
    set's 8 draws, not the YAML's randomized sample). A config's `task_file` replaces the YAML's
    scenario and distribution: the training env draws the file's `[train]` set.
    """
    kwargs = dict(hyperparams.get("env_kwargs") or {})
    override = dict(config.env_kwargs)
    if override.get("task_file") is not None:
        # the task file is the scenario and the training distribution (its [train] set), unless the
        # config names a distribution key itself
        kwargs.pop("scenario", None)
        override.setdefault("scenario_set", "train")
    if any(key in override for key in DISTRIBUTION_KEYS):
        for key in DISTRIBUTION_KEYS:
            kwargs.pop(key, None)
    kwargs.update(override)
    kwargs = {key: value for key, value in kwargs.items() if value is not None}
    kwargs["mode"] = config.mode
    kwargs.pop("normalize_actions", None)  # make_native_vec_env forces it on
    if isinstance(kwargs.get("randomize"), dict):
        kwargs["randomize"] = {key: tuple(value) for key, value in kwargs["randomize"].items()}
    return kwargs


def default_eval_scenarios(env_kwargs: dict) -> list[dict]:
    """The training base scenario, as one held-out scenario (its validation draws)."""
    base = {key: value for key, value in env_kwargs.items() if key not in DISTRIBUTION_KEYS}
    return [base]


# --------------------------------------------------------------- callbacks
def _callbacks(config: TrainConfig, eval_scenarios: list, out: Path):
    from stable_baselines3.common.callbacks import BaseCallback

    class TqdmCallback(BaseCallback):
        """A tqdm bar over the training timesteps (plain tqdm: no `rich` needed)."""

        def __init__(self, total: int):
            super().__init__()
            self.total = total
            self.bar = None

        def _on_training_start(self) -> None:
            from tqdm import tqdm

            self.bar = tqdm(total=self.total, unit="step", desc=f"{config.algo} {config.mode}", dynamic_ncols=True,
                            disable=not config.progress)

        def _on_step(self) -> bool:
            self.bar.update(self.training_env.num_envs)
            return True

        def _on_training_end(self) -> None:
            self.bar.close()

    class LearningCurveCallback(BaseCallback):
        """At t = 0 and every `eval_every` timesteps: mean J of the deterministic policy on the held-out
        draws; with `keep_best`, the model of the best point so far is saved."""

        def __init__(self):
            super().__init__()
            self.next_eval = config.eval_every
            self.rows: list[dict] = []
            self.first_gains: list[list] = []  # the first applied gains, for reproducibility checks
            self.wall_s = 0.0  # spent scoring the curve's points (inside learn's wall time)
            self.best: dict | None = None

        def _on_training_start(self) -> None:
            if config.eval_every:
                self.record()  # t = 0: where training starts

        def _on_step(self) -> bool:
            for info in self.locals.get("infos", []):
                if len(self.first_gains) < FIRST_GAINS_KEPT and "gains" in info:
                    self.first_gains.append(np.asarray(info["gains"], dtype=float).tolist())
            if config.eval_every and self.num_timesteps >= self.next_eval:
                self.next_eval += config.eval_every
                self.record()
            return True

        def record(self) -> None:
            from .evaluate import NormalizedPolicy, evaluate_predictor

            started = time.perf_counter()
            vec_normalize = self.model.get_vec_normalize_env()
            policy = NormalizedPolicy(self.model, vec_normalize, f"{config.algo}-policy")
            draws = range(config.eval_first_draw, config.eval_first_draw + config.eval_draws)
            rows = evaluate_predictor(policy, eval_scenarios, seeds=(config.seed,), draws=draws)
            costs = np.concatenate([row["val_costs"] for row in rows if row["error"] is None] or [[np.inf]])
            self.rows.append({"timesteps": int(self.num_timesteps), "val_cost": float(costs.mean()),
                              "val_se": float(costs.std(ddof=1) / np.sqrt(costs.size)) if costs.size > 1 else 0.0})
            if config.keep_best and (self.best is None or self.rows[-1]["val_cost"] < self.best["val_cost"]):
                self.best = dict(self.rows[-1])
                self.model.save(out / "best_model.zip")
                if vec_normalize is not None:
                    vec_normalize.save(str(out / "best_vecnormalize.pkl"))
            self.logger.record("eval/val_cost", self.rows[-1]["val_cost"])
            with open(out / "learning_curve.csv", "w") as handle:
                handle.write("timesteps,val_cost,val_se\n")
                for row in self.rows:
                    handle.write(f"{row['timesteps']},{row['val_cost']:.6g},{row['val_se']:.6g}\n")
            self.wall_s += time.perf_counter() - started

    class ThroughputCallback(BaseCallback):
        """Counts the finished training episodes, for the env steps/s and episodes/s of the summary."""

        def __init__(self):
            super().__init__()
            self.episodes = 0

        def _on_step(self) -> bool:
            self.episodes += int(np.sum(self.locals.get("dones", 0)))
            return True

        def report(self, env_steps: int, wall_s: float) -> dict:
            """env_steps and episodes over wall_s [s], the training time less the learning curve's scoring."""
            seconds = max(wall_s, 1e-9)
            rate = (lambda count: count / seconds)
            return {"env_steps": env_steps, "episodes": self.episodes, "wall_s": wall_s,
                    "env_steps_per_s": rate(env_steps), "episodes_per_s": rate(self.episodes)}

    return TqdmCallback, LearningCurveCallback, ThroughputCallback


# -------------------------------------------------------------------- train
@dataclass(frozen=True)
class RunPlan:
    """What a validated `TrainConfig` resolves to, before anything is written to disk.

    hyperparams: the YAML entry with the config's overrides; env_kwargs: the training env's
    keywords (`resolved_env_kwargs`); eval_scenarios: env-keyword dicts of the held-out scenarios;
    log_interval: SB3's `learn(log_interval=...)` (`log_interval`).
    """

    hyperparams: dict
    n_envs: int
    timesteps: int
    env_kwargs: dict
    eval_scenarios: list
    log_interval: int


#: SB3's default `log_interval` of SAC and TD3 [episodes], rounded up to a multiple of n_envs
OFF_POLICY_LOG_EPISODES = 4


def log_interval(algo: str, n_envs: int) -> int:
    """SB3's `log_interval`: PPO logs every rollout; SAC and TD3 every n_envs·⌈4 / n_envs⌉ episodes.

    An off-policy algorithm dumps its log when its episode count reaches a multiple of
    `log_interval`, checked once per finished sub-env inside one step: with SB3's default of 4
    episodes and 8 sub-envs finishing together, one step dumps twice and `progress.csv` gets
    two rows of the same timestep. A multiple of n_envs is crossed at most once per step.
    """
    if algo in ON_POLICY_ALGORITHMS:
        return 1
    return n_envs * -(-OFF_POLICY_LOG_EPISODES // n_envs)


def make_training_env(config: TrainConfig, hyperparams: dict, env_kwargs: dict, n_envs: int):
    """NativeVecEnv → VecMonitor → the YAML's vec_env_wrapper → VecNormalize (if asked)."""
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from .vec_env import make_native_vec_env

    try:
        venv = make_native_vec_env(env_kwargs, n_envs)
    except (ValueError, TypeError) as exc:
        raise UsageError(f"env: {exc}") from None
    try:
        venv = wrap_vec_env(VecMonitor(venv), hyperparams)
        normalization = normalize_kwargs(hyperparams)
    except (ImportError, AttributeError, ValueError, TypeError, SyntaxError) as exc:
        venv.close()
        raise UsageError(f"hyperparams: vec_env_wrapper or normalize: {exc}") from None
    if normalization is not None:
        normalization.setdefault("gamma", hyperparams.get("gamma", 0.99))
        venv = VecNormalize(venv, **normalization)
    return venv


def start_policy(model, config: TrainConfig, env_kwargs: dict) -> None:
    """Start ``model`` at ``config.start_gains`` (UsageError for gains of the wrong size or outside the
    training env's box), with exploration ``config.start_sigma``."""
    import gymnasium as gym

    from .initial_policy import action_for_gains, start_at_action

    env = gym.make(ENV_ID, **dict(env_kwargs, normalize_actions=True)).unwrapped
    low, high = env.gain_low, env.gain_high
    env.close()
    gains = np.asarray(config.start_gains, dtype=float)
    if gains.shape != low.shape or np.any(gains < low) or np.any(gains > high):
        raise UsageError(f"start_gains: expected {low.size} gains inside the box [{low.tolist()}, {high.tolist()}], "
                         f"got {gains.tolist()}")
    try:
        start_at_action(model, action_for_gains(gains, low, high), config.start_sigma)
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def check_eval_scenarios(eval_scenarios: list) -> None:
    """UsageError naming the first held-out scenario whose env keywords the env refuses (before training)."""
    import gymnasium as gym

    for kwargs in eval_scenarios:
        try:
            gym.make(ENV_ID, **dict(kwargs, normalize_actions=True)).close()
        except (ValueError, TypeError) as exc:
            raise UsageError(f"eval scenario {kwargs}: {exc}") from None


def plan_run(config: TrainConfig) -> RunPlan:
    """Validate `config` (UsageError naming the bad field) and resolve it; writes nothing."""
    if config.algo not in ALGORITHMS:
        raise UsageError(f"algo: expected one of {ALGORITHMS}, got {config.algo!r}")
    if config.mode not in MODES:
        raise UsageError(f"mode: expected one of {MODES}, got {config.mode!r}")
    out = Path(config.out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise UsageError(f"out: {out} exists and is not an empty folder")
    hyperparams = load_hyperparams(config.algo, config.mode, config.hyperparams_path)
    hyperparams.update(config.hyperparams_overrides)
    try:
        n_envs = int(hyperparams.get("n_envs", 1) if config.n_envs is None else config.n_envs)
        timesteps = int(float(hyperparams.get("n_timesteps", 1000)) if config.timesteps is None else config.timesteps)
    except (TypeError, ValueError) as exc:
        raise UsageError(f"hyperparams: n_envs and n_timesteps must be numbers ({exc})") from None
    if n_envs < 1 or timesteps < 1:
        raise UsageError(f"n_envs and timesteps must be positive, got {n_envs} and {timesteps}")
    env_kwargs = resolved_env_kwargs(config, hyperparams)
    eval_scenarios = [dict(s, mode=config.mode) for s in (config.eval_scenarios or default_eval_scenarios(env_kwargs))]
    for scenario in eval_scenarios:
        if config.mode == "scheduling" and "segment_s" in env_kwargs:
            scenario.setdefault("segment_s", env_kwargs["segment_s"])
    check_eval_scenarios(eval_scenarios)
    return RunPlan(hyperparams=hyperparams, n_envs=n_envs, timesteps=timesteps, env_kwargs=env_kwargs,
                   eval_scenarios=eval_scenarios, log_interval=log_interval(config.algo, n_envs))


def build_model(config: TrainConfig, plan: RunPlan):
    """The training env and the SB3 model on it; a bad env keyword or hyperparameter is a UsageError."""
    venv = make_training_env(config, plan.hyperparams, plan.env_kwargs, plan.n_envs)
    try:
        kwargs = algorithm_kwargs(config.algo, plan.hyperparams, venv.action_space.shape[0])
        model = algorithm_class(config.algo)(plan.hyperparams.get("policy", "MlpPolicy"), venv, seed=config.seed,
                                             device=config.device, verbose=0, **kwargs)
    except (TypeError, ValueError, SyntaxError, NameError, KeyError) as exc:
        venv.close()
        raise UsageError(f"hyperparams: {exc}") from None
    if config.start_gains is not None:
        try:
            start_policy(model, config, plan.env_kwargs)
        except UsageError:
            venv.close()
            raise
    return venv, model


def create_output_folder(path: Path) -> None:
    """Create `path` (or find it empty) and check it is writable: the last step before training."""
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"--out {path}: cannot create it ({exc.strerror or exc})") from None
    if not path.is_dir() or not os.access(path, os.W_OK):
        raise UsageError(f"--out {path}: not a writable folder")


def _log_formats() -> list[str]:
    formats = ["csv"]
    try:
        from torch.utils.tensorboard import SummaryWriter  # noqa: F401 - SB3's tensorboard format needs it

        formats.append("tensorboard")
    except ImportError:
        print("fj-train: tensorboard is not installed, logging to CSV only (pip install tensorboard)", file=sys.stderr)
    return formats


def train(config: TrainConfig, plan: RunPlan | None = None) -> dict:
    """Train, save and evaluate one run (see the module docstring); returns the summary dict.

    Every argument is checked (`plan_run`, the env and the model built) before `config.out`
    is created, so bad input leaves no folder behind.
    """
    from stable_baselines3.common.logger import configure

    plan = plan_run(config) if plan is None else plan
    venv, model = build_model(config, plan)
    out = Path(config.out)
    try:
        create_output_folder(out)
    except UsageError:
        venv.close()
        raise
    formats = _log_formats()
    model.set_logger(configure(str(out), formats))  # progress.csv and the TensorBoard events in out
    tqdm_callback, curve_callback, throughput_callback = _callbacks(config, plan.eval_scenarios, out)
    curve, throughput = curve_callback(), throughput_callback()
    started = time.perf_counter()
    model.learn(total_timesteps=plan.timesteps, callback=[tqdm_callback(plan.timesteps), curve, throughput],
                log_interval=plan.log_interval)
    train_wall_s = time.perf_counter() - started
    if config.eval_every and (not curve.rows or curve.rows[-1]["timesteps"] != model.num_timesteps):
        curve.record()
    model.save(out / "model.zip")
    vec_normalize = model.get_vec_normalize_env()
    if vec_normalize is not None:
        vec_normalize.save(str(out / "vecnormalize.pkl"))
    venv.close()
    started = time.perf_counter()
    rows = final_evaluation(config, plan, model, vec_normalize, train_wall_s)
    with open(out / "eval_rows.jsonl", "w") as handle:
        for row in rows:
            handle.write(json.dumps(row) + "\n")
    summary = {
        "config": _jsonable(asdict(config)), "env_id": ENV_ID, "env_kwargs": _jsonable(plan.env_kwargs),
        "hyperparams": _jsonable(plan.hyperparams), "n_envs": plan.n_envs, "timesteps": int(model.num_timesteps),
        "train_wall_s": train_wall_s, "learning_curve_wall_s": curve.wall_s,
        "throughput": throughput.report(int(model.num_timesteps), train_wall_s - curve.wall_s),
        "eval_wall_s": time.perf_counter() - started,
        "learning_curve": curve.rows, "first_gains": curve.first_gains, "log_formats": formats,
        "best_selection_cost": None if curve.best is None else curve.best["val_cost"],
        "best_timesteps": None if curve.best is None else curve.best["timesteps"],
        "evaluation": [{key: row.get(key) for key in ("tuner", "kind", "scenario", "val_cost", "val_se",
                                                       "val_n_draws", "diverged_fraction", "best_gains", "error")}
                       for row in rows],
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def final_evaluation(config: TrainConfig, plan: RunPlan, model, vec_normalize, train_wall_s: float) -> list[dict]:
    """Rows of the trained policy and of the paper's gains on the evaluation draws (eval_draws of them
    from eval_first_draw on; none if eval_draws is 0)."""
    from .evaluate import ConstantGains, NormalizedPolicy, evaluate_predictor

    if not config.eval_draws:
        return []
    policy = NormalizedPolicy(model, vec_normalize, f"{config.algo}-{config.mode}-policy")
    draws = range(config.eval_first_draw, config.eval_first_draw + config.eval_draws)
    rows = evaluate_predictor(policy, plan.eval_scenarios, seeds=(config.seed,), draws=draws,
                              extra={"train_timesteps": int(model.num_timesteps), "train_wall_s": train_wall_s})
    dim = model.action_space.shape[0]
    paper = ConstantGains(tuple(np.tile(PAPER_GAINS, dim // 3)), "paper-gains")
    return rows + evaluate_predictor(paper, plan.eval_scenarios, seeds=(config.seed,), draws=draws, kind="reference")


def _jsonable(value):
    return json.loads(json.dumps(value, default=lambda v: v.tolist() if hasattr(v, "tolist") else repr(v)))


# ---------------------------------------------------------------------- CLI
class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line on stderr, exit 2 (argparse would print the usage too)
        raise UsageError(message)


def _range(text: str) -> tuple[str, tuple[float, float]]:
    """KEY=LO:HI → (key, (lo, hi))."""
    key, _, span = text.partition("=")
    low, _, high = span.partition(":")
    try:
        return key.strip(), (float(low), float(high))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected KEY=LO:HI, got {text!r}") from None


def _eval_scenario(text: str) -> dict:
    """KEY=VALUE,KEY=VALUE → env keywords (numbers where they parse)."""
    kwargs = {}
    for part in filter(None, text.split(",")):
        key, sep, value = part.partition("=")
        if not sep:
            raise argparse.ArgumentTypeError(f"expected KEY=VALUE[,KEY=VALUE...], got {text!r}")
        try:
            kwargs[key.strip()] = float(value)
        except ValueError:
            kwargs[key.strip()] = value.strip()
    return kwargs


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="fj-train", description="Train SB3 PPO/SAC/TD3 on FlexJointClearance-v0 "
                                                  "(baselines/rl/train.py has the details).")
    parser.add_argument("--algo", choices=ALGORITHMS, default="ppo")
    parser.add_argument("--mode", choices=MODES, default="tuning")
    parser.add_argument("--out", required=True, help="new or empty folder for the model, logs and summary")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--timesteps", type=int, help="env steps (default: the YAML's n_timesteps)")
    parser.add_argument("--n-envs", type=int, help="sub-envs of the vector env (default: the YAML's n_envs)")
    parser.add_argument("--hyperparams", help="rl-zoo3 YAML (default baselines/rl/hyperparams/<algo>.yml)")
    parser.add_argument("--scenario", help="registered scenario name (paper, short, clearance-0.5, ...)")
    parser.add_argument("--task-file", metavar="TASK.toml",
                        help="a task file (docs/task-file.md): arm, scenario, gain box and the [train] set to "
                             "train on (excludes --scenario)")
    parser.add_argument("--clearance-mm", type=float, help="radial clearance of every joint [mm]")
    parser.add_argument("--payload-kg", type=float, help="payload [kg]")
    parser.add_argument("--segment-s", type=float, help="scheduling segment [s]")
    parser.add_argument("--randomize", type=_range, action="append", metavar="KEY=LO:HI",
                        help="draw KEY uniformly from [LO, HI] (amortized training): at each reset, or with "
                             "--scenario-set train once per draw of the set; repeatable")
    parser.add_argument("--scenario-set", choices=("train", "none"),
                        help="train on the training scenario set's draws, or 'none' (the scenario itself)")
    parser.add_argument("--set-size", type=int, help="draws of the training scenario set (default 8)")
    parser.add_argument("--eval-scenario", type=_eval_scenario, action="append", metavar="KEY=VALUE,...",
                        help="a held-out scenario (env keywords), scored on its validation draws; repeatable")
    parser.add_argument("--eval-draws", type=int, default=16, help="validation draws per held-out scenario (0: no final evaluation)")
    parser.add_argument("--eval-every", type=int, default=0, help="timesteps between learning-curve points")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def _task_file(path: str) -> str:
    """The task file's absolute path, after loading it: a bad file is a UsageError (one line)."""
    from fj_gym.task.task_file import load_task

    try:
        return load_task(path).path
    except ValueError as exc:
        raise UsageError(f"--task-file: {exc}") from None


def config_from_args(args) -> TrainConfig:
    env_kwargs = {}
    for option, key in (("scenario", "scenario"), ("clearance_mm", "clearance_mm"), ("payload_kg", "payload_kg"),
                        ("segment_s", "segment_s")):
        if getattr(args, option) is not None:
            env_kwargs[key] = getattr(args, option)
    if args.task_file is not None:
        if args.scenario is not None:
            raise UsageError("--task-file and --scenario exclude each other (the task file sets the scenario)")
        env_kwargs["task_file"] = _task_file(args.task_file)
    if args.set_size is not None and (args.set_size < 1 or args.scenario_set != "train"):
        raise UsageError(f"--set-size: expected a positive size with --scenario-set train, got {args.set_size}")
    if args.randomize:
        env_kwargs["randomize"] = dict(args.randomize)
    if args.scenario_set is not None:
        env_kwargs["scenario_set"] = None if args.scenario_set == "none" else args.scenario_set
        if args.scenario_set == "none":
            env_kwargs["randomize"] = None
    if args.set_size is not None:
        env_kwargs["set_size"] = args.set_size
    if args.eval_draws < 0 or args.eval_every < 0 or (args.eval_every and not args.eval_draws):
        raise UsageError("--eval-draws and --eval-every must be non-negative (and --eval-draws positive with --eval-every)")
    return TrainConfig(algo=args.algo, mode=args.mode, out=args.out, seed=args.seed, timesteps=args.timesteps,
                       n_envs=args.n_envs, env_kwargs=env_kwargs, hyperparams_path=args.hyperparams,
                       eval_scenarios=list(args.eval_scenario or []), eval_draws=args.eval_draws,
                       eval_every=args.eval_every, progress=not args.no_progress)


def main(argv=None) -> int:
    """`fj-train`: returns 0, or 2 after one line on stderr for bad input."""
    try:
        config = config_from_args(build_parser().parse_args(argv))
        if config.seed < 0:
            raise UsageError(f"--seed: expected a non-negative integer, got {config.seed}")
        plan = plan_run(config)  # every argument checked before the simulator warms up or --out exists
        warm_up(announce=lambda line: print(f"fj-train: {line}", file=sys.stderr, flush=True))
        summary = train(config, plan)
    except UsageError as exc:
        print(f"fj-train: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    for row in summary["evaluation"]:
        status = row["error"] or f"J = {row['val_cost']:.4f} ± {row['val_se']:.4f} ({row['val_n_draws']} draws)"
        print(f"{row['tuner']:>28} on {row['scenario']}: {status}")
    rate = summary["throughput"]
    print(f"trained {summary['timesteps']} steps ({rate['episodes']} episodes) in {summary['train_wall_s']:.1f} s; "
          f"{rate['env_steps_per_s']:.3g} env steps/s, {rate['episodes_per_s']:.3g} episodes/s; wrote {config.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
