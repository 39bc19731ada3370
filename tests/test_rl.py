"""RL on the env (baselines/rl): training in both modes, save/load, the rl-zoo3 line, the budgeted tuner.

Short on purpose (the whole file under 90 s on two cores): the training runs use the 0.3 s
`tiny` cut of `short` (tests/conftest.py) on the 8 fixed training draws, whose no-PID baselines
are simulated once; the rl-zoo3 line runs `short` itself (it takes registered names only).
"""
from __future__ import annotations

import importlib.util
import json
import subprocess
import sys

import numpy as np
import pytest

import fj_gym
import optimizers
from fj_gym.task.scenario import make_scenario

pytestmark = pytest.mark.rl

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

    summary = train(config(tmp_path, algo, mode))
    out = tmp_path / f"{algo}-{mode}-0"
    assert summary["timesteps"] >= STEPS[mode]
    for name in ("model.zip", "vecnormalize.pkl", "summary.json", "progress.csv", "eval_rows.jsonl"):
        assert (out / name).is_file(), name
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


def test_the_cli_sets_a_randomized_training_set():
    from baselines.rl.train import build_parser, config_from_args

    args = build_parser().parse_args(["--out", "x", "--randomize", "payload_kg=0:5", "--scenario-set", "train",
                                      "--set-size", "32"])
    assert config_from_args(args).env_kwargs == {"randomize": {"payload_kg": (0.0, 5.0)}, "scenario_set": "train",
                                                 "set_size": 32}


def test_the_rl_zoo3_line_runs(tmp_path, monkeypatch):
    pytest.importorskip("rl_zoo3")
    from rl_zoo3.train import train as zoo_train

    # The documented line (docs/rl.md) at 8 steps on `short`.
    argv = ["rl_zoo3.train", "--algo", "ppo", "--env", fj_gym.ENV_ID, "--gym-packages", "fj_gym",
            "-conf", "baselines/rl/hyperparams/ppo.yml", "--seed", "0", "-f", str(tmp_path / "logs"), "-n", "8",
            "--env-kwargs", "scenario:'short'", "normalize_actions:True",
            "--hyperparams", "n_envs:1", "n_steps:8", "batch_size:8", "n_epochs:1",
            "--eval-freq", "-1", "--no-optim-plots", "--log-interval", "-1"]
    monkeypatch.setattr(sys, "argv", argv)
    monkeypatch.chdir(__import__("pathlib").Path(__file__).resolve().parents[1])
    zoo_train()
    run = tmp_path / "logs" / "ppo" / f"{fj_gym.ENV_ID}_1"
    assert (run / f"{fj_gym.ENV_ID}.zip").is_file()
    assert (run / fj_gym.ENV_ID / "vecnormalize.pkl").is_file()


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
                "settling_s", "tracking_rms_rad", "diverged_fraction", "best_gains", "wall_s", "git_commit"):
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
])
def test_bad_cli_input_is_one_line_and_exit_2(tmp_path, capsys, argv, message):
    from baselines.rl.train import main

    argv = [str(tmp_path / a) if a == "x" else a for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("fj-train: error:") and message in err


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
