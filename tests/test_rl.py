"""RL on the env (baselines/rl): training in both modes, save/load, the rl-zoo3 line, the budgeted tuner.

Short on purpose (the whole file under 90 s on two cores): the training runs use the 0.3 s
`tiny` cut of `short` (tests/conftest.py) on the 8 fixed training draws, whose no-PID baselines
are simulated once; the rl-zoo3 line runs `short` itself (it takes registered names only).
"""
from __future__ import annotations

import csv
import importlib.util
import json
import shlex
import subprocess
import sys
from pathlib import Path

import gymnasium
import numpy as np
import pytest

import fj_gym
import optimizers
from fj_gym.task.scenario import make_scenario

pytestmark = pytest.mark.rl

ROOT = Path(__file__).resolve().parents[1]

TINY = make_scenario("short").replace(name="tiny", duration_s=0.3, impact_time_s=0.2, ramp_s=0.1)
#: small updates so that a few hundred steps hold several of them
TEST_HYPERPARAMS = {
    "ppo": {"n_steps": 12, "batch_size": 24, "n_epochs": 2},
    "sac": {"learning_starts": 32, "batch_size": 32, "gradient_steps": 1},
    "td3": {"learning_starts": 32, "batch_size": 32, "gradient_steps": 1},
}
MODE_ENV = {
    "tuning": {"scenario": TINY, "scenario_set": "train"},
    "scheduling": {"scenario": TINY, "scenario_set": "train", "segment_s": 0.05},
}
#: steps per training test: a tuning step is a whole episode, a scheduling step a 50 ms segment
STEPS = {"tuning": 96, "scheduling": 240}


def config(tmp_path, algo="ppo", mode="tuning", seed=0, timesteps=None, **changes):
    from baselines.rl.train import TrainConfig

    timesteps = timesteps or STEPS[mode]
    values = dict(algo=algo, mode=mode, out=str(tmp_path / f"{algo}-{mode}-{seed}"), seed=seed, timesteps=timesteps,
                  n_envs=4, env_kwargs=dict(MODE_ENV[mode]), hyperparams_overrides=TEST_HYPERPARAMS[algo],
                  eval_draws=2, progress=False)
    values.update(changes)
    return TrainConfig(**values)


@pytest.fixture(autouse=True)
def _sb3_logs_in_tmp(tmp_path, monkeypatch):
    monkeypatch.setenv("SB3_LOGDIR", str(tmp_path))  # SB3 otherwise leaves an empty log folder in /tmp


@pytest.mark.parametrize("mode", ["tuning", "scheduling"])
@pytest.mark.parametrize("algo", ["ppo", "sac", "td3"])
def test_each_algorithm_trains_in_each_mode(tmp_path, capsys, algo, mode):
    from baselines.rl.train import train

    # 8 sub-envs, more than SB3's off-policy log_interval of 4 episodes: one step used to dump twice
    summary = train(config(tmp_path, algo, mode, n_envs=8))
    out = tmp_path / f"{algo}-{mode}-0"
    assert summary["timesteps"] >= STEPS[mode]
    for name in ("model.zip", "vecnormalize.pkl", "summary.json", "progress.csv", "eval_rows.jsonl"):
        assert (out / name).is_file(), name
    with open(out / "progress.csv") as handle:
        logged = [row["time/total_timesteps"] for row in csv.DictReader(handle)]
    assert logged and len(logged) == len(set(logged)), logged  # one row per logged timestep
    throughput = json.loads((out / "summary.json").read_text())["throughput"]
    assert throughput["env_steps"] == summary["timesteps"] and throughput["episodes"] >= 8
    assert throughput["env_steps_per_s"] == pytest.approx(throughput["env_steps"] / throughput["wall_s"])
    assert throughput["episodes_per_s"] == pytest.approx(throughput["episodes"] / throughput["wall_s"])
    if mode == "tuning":  # one step is one episode
        assert throughput["episodes"] == throughput["env_steps"]
    if importlib.util.find_spec("tensorboard") is not None:  # the optional `rl` extra
        assert any(path.name.startswith("events.out.tfevents") for path in out.iterdir())
    else:
        assert "tensorboard is not installed, logging to CSV only" in capsys.readouterr().err
    assert json.loads((out / "summary.json").read_text())["config"]["algo"] == algo
    policy, paper = summary["evaluation"]
    assert policy["error"] is None and paper["tuner"] == "paper-gains"
    assert np.isfinite(policy["val_cost"]) and policy["val_n_draws"] == 2
    gains = np.array(policy["best_gains"])
    assert gains.shape == (3,) and np.all(np.abs(gains) <= [20, 30, 30])


def test_save_and_load_give_the_same_actions_and_scores(tmp_path):
    from baselines.rl.evaluate import NormalizedPolicy, evaluate_predictor
    from baselines.rl.train import train

    cfg = config(tmp_path, "ppo", "tuning", timesteps=64)
    train(cfg)
    saved = [json.loads(line) for line in open(f"{cfg.out}/eval_rows.jsonl")][0]
    policy = NormalizedPolicy.load(cfg.out)
    again = evaluate_predictor(policy, [dict(MODE_ENV["tuning"], mode="tuning")], seeds=(0,), draws=range(2))[0]
    del again["wall_s"], saved["wall_s"]
    assert again["gains_per_draw"] == saved["gains_per_draw"]
    assert again["val_costs"] == saved["val_costs"]


def test_same_seed_same_first_actions(tmp_path):
    from baselines.rl.train import train

    def run(seed, name):
        # Two PPO updates (n_steps 4 x 4 sub-envs) inside the 32 recorded steps, so the later
        # actions depend on the training as well as on the seed.
        return train(config(tmp_path, "ppo", "tuning", seed=seed, timesteps=32, out=str(tmp_path / name),
                            eval_draws=0, hyperparams_overrides={"n_steps": 4, "batch_size": 8, "n_epochs": 1}))

    first, second, other = run(3, "a"), run(3, "b"), run(4, "c")
    assert len(first["first_gains"]) == 32
    assert first["first_gains"] == second["first_gains"]
    assert first["first_gains"] != other["first_gains"]


@pytest.mark.parametrize("override, expected", [
    ({}, {"randomize": {"clearance_mm": (0.0, 0.5), "payload_kg": (0.0, 5.0)}, "scenario_set": "train",
          "set_size": 256}),
    ({"scenario_set": "train"}, {"scenario_set": "train"}),  # the plain set: no YAML ranges or size
    ({"randomize": {"payload_kg": (1.0, 2.0)}}, {"randomize": {"payload_kg": (1.0, 2.0)}}),  # at every reset
    ({"scenario_set": None, "randomize": None}, {}),  # the scenario itself
])
def test_the_training_distribution_is_replaced_as_a_whole(override, expected):
    from baselines.rl.train import DISTRIBUTION_KEYS, TrainConfig, load_hyperparams, resolved_env_kwargs

    kwargs = resolved_env_kwargs(TrainConfig(algo="ppo", mode="tuning", out="x", env_kwargs=override),
                                 load_hyperparams("ppo", "tuning"))
    assert {key: kwargs[key] for key in DISTRIBUTION_KEYS if key in kwargs} == expected
    assert kwargs["scenario"] == "paper"


def test_a_bad_hyperparameter_is_found_before_the_output_folder_exists(tmp_path):
    from baselines.rl.train import UsageError, train

    with pytest.raises(UsageError, match="hyperparams"):
        train(config(tmp_path, "ppo", "tuning", out=str(tmp_path / "run"),
                     hyperparams_overrides={"no_such_keyword": 1}))
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("algo, n_envs, expected", [("ppo", 8, 1), ("sac", 1, 4), ("sac", 4, 4), ("td3", 8, 8),
                                                     ("sac", 3, 6)])
def test_off_policy_logs_at_a_multiple_of_the_sub_envs(algo, n_envs, expected):
    from baselines.rl.train import log_interval

    assert log_interval(algo, n_envs) == expected


def test_the_cli_sets_a_randomized_training_set():
    from baselines.rl.train import build_parser, config_from_args

    args = build_parser().parse_args(["--out", "x", "--randomize", "payload_kg=0:5", "--scenario-set", "train",
                                      "--set-size", "32"])
    assert config_from_args(args).env_kwargs == {"randomize": {"payload_kg": (0.0, 5.0)}, "scenario_set": "train",
                                                 "set_size": 32}


def documented_zoo_run_argv(log_folder) -> list[str]:
    """The reduced rl-zoo3 run of docs/rl.md as written, as rl_zoo3.train's sys.argv, its `-f` set to log_folder."""
    text = (ROOT / "docs" / "rl.md").read_text()
    block = text.split("<!-- zoo-reduced-run -->", 1)[1].split("```bash", 1)[1].split("```", 1)[0]
    words = shlex.split(block.replace("\\\n", " "))
    assert words[:3] == ["python", "-m", "rl_zoo3.train"], words[:3]
    argv = ["rl_zoo3.train"] + words[3:]
    argv[argv.index("-f") + 1] = str(log_folder)
    return argv


def test_the_documented_rl_zoo3_run_keeps_the_randomisation_and_evaluates_held_out(tmp_path, monkeypatch):
    pytest.importorskip("rl_zoo3")
    from rl_zoo3.train import train as zoo_train
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from baselines.rl.evaluate import NormalizedPolicy, evaluate_predictor, read_zoo_yaml

    monkeypatch.setattr(sys, "argv", documented_zoo_run_argv(tmp_path / "logs"))
    monkeypatch.chdir(ROOT)
    zoo_train()
    run = tmp_path / "logs" / "ppo" / f"{fj_gym.ENV_ID}_1"
    trained_on = read_zoo_yaml(run / fj_gym.ENV_ID / "config.yml")["env_kwargs"]
    evaluated_on = read_zoo_yaml(run / fj_gym.ENV_ID / "args.yml")["eval_env_kwargs"]
    assert trained_on["randomize"] == evaluated_on["randomize"] == {"clearance_mm": (0.0, 0.5), "payload_kg": (0.0, 5.0)}
    assert (trained_on["scenario_set"], evaluated_on["scenario_set"]) == ("train", "validation")
    evaluations = np.load(run / "evaluations.npz")
    assert evaluations["timesteps"].tolist() == [8] and np.all(evaluations["results"] <= -0.0)

    # the project's loader reads the zoo's layout and gives the actions of SB3's own loaders
    policy = NormalizedPolicy.load(run)
    observations = np.random.default_rng(0).normal(size=(4,) + policy.model.observation_space.shape)
    env_kwargs = dict(evaluated_on)
    stats = VecNormalize.load(str(run / fj_gym.ENV_ID / "vecnormalize.pkl"),
                              DummyVecEnv([lambda: gymnasium.make(fj_gym.ENV_ID, **env_kwargs)]))
    plain = PPO.load(run / f"{fj_gym.ENV_ID}.zip", device="cpu")
    expected, _ = plain.predict(stats.normalize_obs(observations.astype(np.float32)), deterministic=True)
    assert np.array_equal(policy.predict(observations)[0], expected)
    held_out = {"scenario": "short", "randomize": evaluated_on["randomize"]}
    row = evaluate_predictor(policy, [held_out], draws=range(2))[0]
    assert row["error"] is None and row["val_n_draws"] == 2 and np.isfinite(row["val_cost"])


def test_a_folder_of_neither_layout_is_a_clear_error(tmp_path):
    from baselines.rl.evaluate import NormalizedPolicy

    with pytest.raises(FileNotFoundError, match="neither an fj-train folder"):
        NormalizedPolicy.load(tmp_path)


@pytest.mark.parametrize("budget", [1, 2, 7, 8, 9, 30])
@pytest.mark.parametrize("final_policy_evaluation", [True, False])
def test_the_budgeted_tuner_never_exceeds_its_budget(budget, final_policy_evaluation):
    asked_rows = []

    def sphere(X):
        asked_rows.append(len(X))
        return np.sum((X - 0.3) ** 2, axis=1)

    bounds = np.array([[0.0, 1.0]] * 3)
    problem = optimizers.FunctionProblem(sphere, bounds, budget)
    tuner = optimizers.make("ppo-tuner", bounds=bounds, seed=0, budget=budget,
                            final_policy_evaluation=final_policy_evaluation)
    result = optimizers.minimize_problem(tuner, problem)
    assert sum(asked_rows) <= budget and problem.evaluations <= budget and tuner.asked <= budget
    assert result.evaluations == budget  # continuous actions: every point is new, the whole budget is used
    if final_policy_evaluation:
        assert tuner.policy_x is not None and result.best_cost <= tuner.policy_cost
        assert result.stop.get("policy_evaluated")
    assert tuner._thread is None  # closed: the learner thread has left SB3


@pytest.mark.parametrize("name", ["sac-tuner", "td3-tuner"])
def test_off_policy_tuners_register_as_a_plugin(name):
    import baselines.rl.offpolicy_tuners  # noqa: F401 - registers them

    bounds = np.array([[0.0, 1.0]] * 2)
    problem = optimizers.FunctionProblem(lambda X: np.sum(X ** 2, axis=1), bounds, 40)
    tuner = optimizers.make(name, bounds=bounds, seed=1, budget=40)
    assert optimizers.minimize_problem(tuner, problem).evaluations == 40


def test_the_tuner_runs_on_the_tuning_problem():
    problem = fj_gym.TuningProblem({"scenario": TINY}, budget=5, train_size=1, validation_size=2)
    tuner = optimizers.make("ppo-tuner", bounds=problem.bounds, seed=0, budget=5, n_envs=2,
                            hyperparams={"batch_size": 8})
    result = optimizers.minimize_problem(tuner, problem)
    assert problem.evaluations == 5 and np.isfinite(result.best_cost)
    assert np.all((tuner.policy_x >= problem.bounds[:, 0]) & (tuner.policy_x <= problem.bounds[:, 1]))


def test_registering_the_rl_tuner_does_not_import_torch():
    code = ("import sys, optimizers; names = optimizers.available(); "
            "print('ppo-tuner' in names, 'torch' in sys.modules, 'stable_baselines3' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["True", "False", "False"]


def test_constant_gains_score_as_the_tuning_problem_validates():
    from baselines.rl.evaluate import ConstantGains, evaluate_predictor

    gains = (10.0, 15.0, -15.0)  # exact in [-1, 1] coordinates, so both paths run the same gains
    row = evaluate_predictor(ConstantGains(gains), [{"scenario": TINY}], draws=range(2), kind="reference")[0]
    problem = fj_gym.TuningProblem({"scenario": TINY}, budget=1, train_size=1, validation_size=2)
    validation = problem.validate(np.array(gains))
    assert row["error"] is None and row["val_costs"] == validation.costs[0].tolist()
    assert row["val_cost"] == pytest.approx(validation.mean[0]) and row["val_se"] == pytest.approx(validation.se[0])
    for key in ("plan", "kind", "tuner", "scenario", "seed", "budget", "evaluations", "val_n_draws", "ripple_Nm",
                "settling_s", "tracking_rms_rad", "diverged_fraction", "best_gains", "wall_s", "git_commit", "host_cpu"):
        assert key in row, key


@pytest.mark.parametrize("argv, message", [
    (["--algo", "dqn", "--out", "x"], "invalid choice"),
    (["--out", "x", "--randomize", "clearance_mm=0"], "KEY=LO:HI"),
    (["--out", "x", "--timesteps", "0"], "positive"),
    (["--out", "x", "--scenario", "no-such-task"], "scenario"),
    (["--algo", "ppo"], "--out"),
    (["--out", "x", "--eval-scenario", "scenario=short,clearance_mm=9"], "clearance_mm"),
    (["--out", "x", "--hyperparams", "no-such-file.yml"], "cannot read"),
    (["--out", "x", "--set-size", "16"], "--set-size"),
    (["--out", "x", "--scenario-set", "train", "--set-size", "0"], "--set-size"),
    (["--out", "/proc/fj-train-out"], "--out /proc/fj-train-out: cannot create it"),
    (["--out", "x", "--n-envs", "0"], "positive"),
    (["--out", "x", "--randomize", "no_such_field=0:1"], "env:"),
    (["--out", "x", "--seed", "-1"], "--seed"),
])
def test_bad_cli_input_is_one_line_and_exit_2(tmp_path, capsys, argv, message):
    from baselines.rl.train import main

    argv = [str(tmp_path / "out" / a) if a == "x" else a for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("fj-train: error:") and message in err
    assert not (tmp_path / "out").exists()  # checked before --out (and its parents) are created


def scripted_venv(script):
    """An SB3 VecEnv of two sub-envs stepping through `script`: [((reward, done), (reward, done)), ...]."""
    import gymnasium as gym
    from stable_baselines3.common.vec_env import VecEnv

    class Scripted(VecEnv):
        def __init__(self):
            box = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
            super().__init__(2, box, box)
            self.t = 0

        def reset(self):
            return np.zeros((2, 1), np.float32)

        def step_async(self, actions):
            pass

        def step_wait(self):
            step = script[self.t]
            self.t += 1
            return (np.zeros((2, 1), np.float32), np.array([r for r, _ in step]),
                    np.array([d for _, d in step]), [{}, {}])

        def close(self): pass
        def get_attr(self, *args, **kwargs): return [None, None]
        def set_attr(self, *args, **kwargs): pass
        def env_method(self, *args, **kwargs): return [None, None]
        def env_is_wrapped(self, *args, **kwargs): return [False, False]

    return Scripted()


def rewards_through(wrapper, steps):
    wrapper.reset()
    out = []
    for _ in range(steps):
        wrapper.step_async(np.zeros((2, 1)))
        out.append(wrapper.step_wait()[1].tolist())
    return out


def test_the_reward_floor_floors_each_episode_return():
    from baselines.rl.vec_env import RewardFloor

    script = [((-3.0, False), (-4.0, False)), ((-6.0, True), (-1000.0, True)), ((-20.0, True), (-0.5, False))]
    # env 0: -3 then -6 (return -9, above the floor); a new episode of -20 floors at -10.
    # env 1: -4 then a divergence floored so that the episode returns -10; then a fresh -0.5.
    assert rewards_through(RewardFloor(scripted_venv(script), floor=-10.0), 3) == [
        [-3.0, -4.0], [-6.0, -6.0], [-10.0, -0.5]]
    with pytest.raises(ValueError, match="floor"):
        RewardFloor(scripted_venv(script), floor=0.0)


def test_the_log_cost_reward_is_monotone_and_bounded():
    from baselines.rl.vec_env import LogCostReward

    script = [((-1.0, True), (-1000.0, True)), ((-0.5, True), (-23.0, True)), ((0.0, True), (-9.0, True))]
    got = np.array(rewards_through(LogCostReward(scripted_venv(script)), 3))
    assert got[0].tolist() == pytest.approx([0.0, -np.log(1000.0)], rel=1e-6)
    assert got[1].tolist() == pytest.approx([np.log(2.0), -np.log(23.0)], rel=1e-6)
    assert got[2, 0] == pytest.approx(-np.log(1e-3), rel=1e-6) and got[2, 1] > got[1, 1]  # J = 0 clamps
    with pytest.raises(ValueError, match="min_cost"):
        LogCostReward(scripted_venv(script), min_cost=0.0)


def test_the_shipped_amortized_policy_loads_and_proposes_gains_in_the_box():
    from baselines.rl.evaluate import SHIPPED_AMORTIZED_POLICY, NormalizedPolicy

    shipped = {path.name: path.stat().st_size for path in SHIPPED_AMORTIZED_POLICY.iterdir()}
    assert {"model.zip", "vecnormalize.pkl", "summary.json", "README.md"} <= set(shipped)
    assert sum(shipped.values()) < 4 * 2**20  # "a few MB at most"
    policy = NormalizedPolicy.load(SHIPPED_AMORTIZED_POLICY)
    import gymnasium as gym

    env = gym.make(fj_gym.ENV_ID, scenario="paper", normalize_actions=True)
    observation, _ = env.reset(seed=0)
    action, _ = policy.predict(observation[None], deterministic=True)
    assert action.shape == (1, 3) and np.all(np.abs(action) <= 1.0)


def test_fj_bench_validates_the_final_policy_beside_the_incumbent(tmp_path):
    from fj_gym.bench import plans, runner
    from fj_gym.bench.report import build_report
    from fj_gym.bench.storage import RunStore

    row = runner.run_cell(runner.Cell("toy", "tuner", "ppo-tuner", "toy", 0, 20), runner.provenance())
    assert row["error"] is None and row["reported_points"] == ["policy"]
    problem = plans.PROBLEM_FACTORIES["toy"].make_problem(20, 0)
    validation = problem.validate(np.array([row["policy_gains"]]))
    assert row["policy_val_cost"] == float(validation.mean[0]) and row["policy_val_se"] == float(validation.se[0])
    RunStore(tmp_path).append(row)
    build_report(tmp_path)
    assert "| ppo-tuner | policy | 1 |" in (tmp_path / "summary.md").read_text()


def test_a_reported_point_named_like_a_row_field_is_an_error_row(monkeypatch):
    from baselines.rl.tuner import RLTuner
    from fj_gym.bench import runner

    monkeypatch.setattr(RLTuner, "reported_points", lambda self: {"best": self.policy_x})
    row = runner.run_cell(runner.Cell("toy", "tuner", "ppo-tuner", "toy", 0, 10), runner.provenance())
    assert "collides with a row field" in row["error"]
