"""Task files (issue 32): the schema's one-line errors, paper.toml is the `paper` preset bit for bit, and a
task file runs through the env, TuningProblem, fj-sim, fj-bench and fj-train.

Cheap on purpose: the simulating tests use a 0.3 s cut of paper.toml (impact at 0.2 s) and sets of
one or two draws.
"""
from __future__ import annotations

import dataclasses
import importlib.metadata
import json
import re
from importlib import resources
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import fj_gym
from fj_gym.constants import PAPER_GAINS, PID_HIGH, PID_LOW
from fj_gym.task.metrics import CostWeights
from fj_gym.task.scenario import make_scenario
from fj_gym.task.scenario_sets import DEFAULT_DISTRIBUTION, SET_SIZES
from fj_gym.task.task_file import SCHEMA, load_task

PAPER_TOML = Path(str(resources.files("fj_gym") / "tasks" / "paper.toml"))
#: the 0.3 s cut of `paper` the simulating tests use
TINY_CHANGES = dict(duration_s=0.3, impact_time_s=0.2, ramp_s=0.1)


def _tiny_text(extra: str = "") -> str:
    """paper.toml cut to 0.3 s (the [scenario] duration, the impact time and the ramp), plus `extra`."""
    text = PAPER_TOML.read_text()
    text = re.sub(r"^duration_s = 5\.0", "duration_s = 0.3", text, count=1, flags=re.M)
    text = re.sub(r"^time_s = 3\.0", "time_s = 0.2", text, count=1, flags=re.M)
    text = re.sub(r"^ramp_s = 0\.5", "ramp_s = 0.1", text, count=1, flags=re.M)
    assert text.count("0.3") >= 1 and "time_s = 0.2" in text and "ramp_s = 0.1" in text
    return text + extra


def _write(folder: Path, text: str, name: str = "task.toml") -> Path:
    path = folder / name
    path.write_text(text)
    return path


def _set_sizes(text: str, train: int, validation: int) -> str:
    text = re.sub(r"^size = 8$", f"size = {train}", text, count=1, flags=re.M)
    return re.sub(r"^size = 128$", f"size = {validation}", text, count=1, flags=re.M)


# ------------------------------------------------------------------ the paper task
def test_paper_toml_is_the_paper_preset():
    task = load_task(PAPER_TOML)
    preset = make_scenario("paper")
    for field in dataclasses.fields(preset):
        if field.name != "arm_source":  # the file writes some arm defaults out as overrides
            assert np.array_equal(getattr(task.scenario, field.name), getattr(preset, field.name)), field.name
    assert task.weights == CostWeights() and not task.per_joint
    assert np.array_equal(task.gain_low, PID_LOW) and np.array_equal(task.gain_high, PID_HIGH)
    for name, task_set in task.sets.items():
        assert (task_set.size, task_set.distribution, task_set.ranges) == (SET_SIZES[name], DEFAULT_DISTRIBUTION, None)
    for built, expected in ((task.scenario.arm(), preset.arm()), (task.scenario.nominal_arm(), preset.nominal_arm())):
        for field in dataclasses.fields(expected):
            if field.name != "metadata":
                assert np.array_equal(getattr(built, field.name), getattr(expected, field.name)), field.name


def test_paper_toml_scores_bit_for_bit_like_the_preset(tmp_path):
    from fj_gym.task.episode import evaluate

    task = load_task(_write(tmp_path, _tiny_text()))
    preset = make_scenario("paper").replace(**TINY_CHANGES)
    assert task.scenario.arm_source != preset.arm_source  # two cache entries: both simulated
    ours, our_traj = evaluate(task.scenario, PAPER_GAINS, weights=task.weights)
    theirs, their_traj = evaluate(preset, PAPER_GAINS)
    assert ours.cost == theirs.cost and np.isfinite(ours.cost)
    assert np.array_equal(our_traj.spring_torque, their_traj.spring_torque)


def test_paper_toml_holds_the_default_controller():
    from fj_gym.control.backstepping import ControllerGains

    assert load_task(PAPER_TOML).controller == ControllerGains()
    assert set(SCHEMA["controller"]) == {f.name for f in dataclasses.fields(ControllerGains)}


def test_the_controller_table_reaches_the_env(tmp_path):
    path = _write(tmp_path, '[controller]\nb1 = 0.3\nkappa_p = 0.05\npid_reference = "pre"\n')
    task = load_task(path)
    assert (task.controller.b1, task.controller.kappa_p, task.controller.pid_reference) == (0.3, 0.05, "pre")
    assert task.controller.c1 == 8.0 and task.controller.kappa_i == 3.36
    env = gym.make(fj_gym.ENV_ID, task_file=str(path)).unwrapped
    assert env.controller_gains == task.controller
    keyword = gym.make(fj_gym.ENV_ID, task_file=str(path), pid_reference="demand").unwrapped.controller_gains
    assert (keyword.pid_reference, keyword.b1) == ("demand", 0.3)


def test_a_urdf_inside_an_installed_distribution(tmp_path):
    pytest.importorskip("yourdfpy")
    try:
        importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("example-robot-data is not installed")
    task = load_task(Path(str(resources.files("fj_gym") / "tasks" / "ur5.toml")))
    assert task.scenario.arm_source.urdf.endswith("ur_description/urdf/ur5_robot.urdf")
    assert Path(task.scenario.arm_source.urdf).is_absolute() and task.name == "ur5-worn"
    # the bench's derived-controller UR5 task holds the [controller] table its derivation printed
    root = Path(__file__).resolve().parents[1]
    derived = load_task(root / "results" / "bench" / "ur5-derived" / "ur5-derived.toml")
    report = (root / "results" / "pid_scales" / "ur5-worn.md").read_text()
    table = report.split("```toml\n", 1)[1].split("```", 1)[0]
    assert load_task(_write(tmp_path, table)).controller == derived.controller != task.controller


def test_a_file_with_only_a_preset_is_the_paper_task(tmp_path):
    task = load_task(_write(tmp_path, '[arm]\npreset = "paper"\n'))
    assert task.scenario == make_scenario("paper").replace(name="task")


# ---------------------------------------------------------------- bad files
BAD_FILES = {
    "unknown key": ("[impact]\npeak = 300\n", "[impact] peak: unknown key in [impact]; did you mean 'peak_N'?"),
    "unknown table": ("[arms]\npreset = 'paper'\n", "[arms]: unknown table; did you mean 'arm'?"),
    "unit as text": ('[scenario]\nduration_s = "5 s"\n', "[scenario] duration_s: expected a number [s]"),
    "unit missing from the key": ("[scenario]\nclearance = 0.25\n", "did you mean 'clearance_mm'?"),
    "wrong type": ("[scenario]\nseed = 1.5\n", "[scenario] seed: expected an integer"),
    "wrong length": ("[motion]\nq0_rad = [0.1, 0.2]\n", "[motion] q0_rad: expected 1 or 6 numbers, got 2"),
    "negative clearance": ("[scenario]\nclearance_mm = -0.1\n", "[scenario] clearance_mm: must be >= 0"),
    "clearance beyond the bearing": ("[scenario]\nclearance_mm = 25\n",
                                     "[scenario] clearance_mm: joint 1: clearance (25 mm) must be smaller than "
                                     "the bearing radius (20 mm)"),
    "range beyond the bearing": ("[train.ranges]\nclearance_mm = [0.1, 30]\n", "[train.ranges] clearance_mm:"),
    "jitter beyond the bearing": ("[scenario]\nclearance_mm = 18\n[train]\nclearance_jitter = 0.0\n"
                                  "[validation]\nclearance_jitter = 0.2\n",
                                  "[validation] clearance_jitter:"),
    "impact range before the ramp": ("[train.ranges]\nimpact_time_s = [0.2, 4.0]\n",
                                     "[train.ranges] impact_time_s:"),
    "negative arm value": ("[arm]\nbearing_radius = -0.02\n", "[arm] bearing_radius: must be >= 0 [m]"),
    "impact after the end": ("[impact]\ntime_s = 6.0\n", "[impact] time_s: must lie in (0, duration_s = 5.0)"),
    "missing urdf": ('[arm]\nurdf = "nowhere/arm.urdf"\n', "[arm] urdf: no such file: "),
    "preset and urdf": ('[arm]\npreset = "paper"\nurdf = "task.toml"\n', "[arm] preset, urdf: give one"),
    "unknown preset": ('[arm]\npreset = "ur5"\n', "[arm] preset: unknown arm preset 'ur5'"),
    "empty gain box": ("[gains]\nlow = [30, 0, 0]\n", "[gains] low, high: need low < high"),
    "18 gains, shared": ("[gains]\nlow = " + str([-1.0] * 18) + "\nhigh = " + str([1.0] * 18) + "\n",
                         "[gains] low: 18 values need per_joint = true"),
    "bad weight": ("[cost]\nw_ripple = -1\n", "[cost] w_ripple must be finite and >= 0"),
    "empty set": ("[train]\nsize = 0\n", "[train] size: must be a positive integer"),
    "impact elsewhere": ('[impact]\nlink = "link3"\n', "[impact] link: only 'tool'"),
    "not TOML": ("x = [1\n", "not valid TOML"),
    "unknown controller key": ("[controller]\nc4 = 1.0\n", "[controller] c4: unknown key in [controller]; did you mean"),
    "controller value out of range": ("[controller]\nb1 = 0.0\n", "[controller] b1 must be finite and > 0"),
    "controller flag as a number": ("[controller]\nadapt = 1\n", "[controller] adapt: expected true or false"),
    "controller unit as text": ('[controller]\nv_ref = "1 rad/s"\n', "[controller] v_ref: expected a number [rad/s]"),
    "unknown PID form": ('[controller]\npid_form = "fast"\n', "[controller] pid_form must be one of"),
    "urdf of a distribution not installed": ('[arm]\nurdf = "no-such-distribution-x:arm.urdf"\n',
                                             "[arm] urdf: 'no-such-distribution-x:arm.urdf' names the installed "
                                             "distribution 'no-such-distribution-x', which is not installed"),
}


@pytest.mark.parametrize("case", list(BAD_FILES))
def test_a_bad_file_is_one_line_naming_the_key(tmp_path, case):
    text, expected = BAD_FILES[case]
    path = _write(tmp_path, text)
    with pytest.raises(ValueError) as caught:
        load_task(path)
    message = str(caught.value)
    assert message.startswith(f"{path}: ") and expected in message, message
    assert "\n" not in message


def test_a_missing_task_file_names_itself(tmp_path):
    with pytest.raises(ValueError, match="^no such task file: "):
        load_task(tmp_path / "absent.toml")
    with pytest.raises(ValueError, match="^task_file: no such task file: "):
        gym.make(fj_gym.ENV_ID, task_file=str(tmp_path / "absent.toml"))
    with pytest.raises(ValueError, match="^task_file: expected the path of a task file, got int"):
        gym.make(fj_gym.ENV_ID, task_file=5)


def test_the_schema_is_the_documented_table():
    """Every key of SCHEMA is in docs/task-file.md, in its table's section, and nothing else is."""
    doc = (Path(__file__).resolve().parents[1] / "docs" / "task-file.md").read_text()
    sections = dict(re.findall(r"^### \[?([^\]\n]*)\]?\n(.*?)(?=^### |\Z)", doc, flags=re.M | re.S))
    for table, keys in SCHEMA.items():
        section = sections["top level" if not table else table.replace("train", "<set>").replace("validation", "<set>")]
        documented = set(re.findall(r"^\| `([A-Za-z_0-9]+)` \|", section, flags=re.M))
        assert documented == set(keys), (table, documented ^ set(keys))


# ---------------------------------------------------------------- the callers
def test_the_env_takes_the_file(tmp_path):
    path = _write(tmp_path, _tiny_text())
    ours = gym.make(fj_gym.ENV_ID, task_file=str(path))
    theirs = gym.make(fj_gym.ENV_ID, scenario=make_scenario("paper").replace(**TINY_CHANGES))
    rewards = []
    for env in (ours, theirs):
        env.reset(seed=0)
        rewards.append(env.step(np.array(PAPER_GAINS))[1])
    assert rewards[0] == rewards[1] and np.isfinite(rewards[0])
    with pytest.raises(ValueError, match="^scenario: a task file sets the scenario"):
        gym.make(fj_gym.ENV_ID, task_file=str(path), scenario="short")
    with pytest.raises(ValueError, match=r"^task_file: .*\[impact\] peak: unknown key"):
        gym.make(fj_gym.ENV_ID, task_file=str(_write(tmp_path, "[impact]\npeak = 3\n", "bad.toml")))


def test_the_env_draws_the_files_sets_and_box(tmp_path):
    text = re.sub(r"^\[train\.ranges\].*$", "[train.ranges]\npayload_kg = [1.0, 2.0]", _tiny_text(), count=1,
                  flags=re.M)
    text = _set_sizes(text, 3, 2).replace("per_joint = false", "per_joint = true")
    text = text.replace("low = [-20.0, -30.0, -30.0]", "low = [-2.0, -3.0, -3.0]")
    path = _write(tmp_path, text)
    env = gym.make(fj_gym.ENV_ID, task_file=str(path), scenario_set="train").unwrapped
    assert env.set_size == 3 and env.per_joint and env.gain_dim == 18
    assert np.array_equal(env.gain_low, np.tile([-2.0, -3.0, -3.0], 6))
    payloads = [env.begin_reset(0, {"draw": k}).payload_kg for k in range(3)]
    assert all(1.0 <= p <= 2.0 for p in payloads) and len(set(payloads)) == 3
    held_out = gym.make(fj_gym.ENV_ID, task_file=str(path), scenario_set="validation", per_joint=False).unwrapped
    assert held_out.set_size == 2 and held_out.gain_dim == 3
    assert held_out.begin_reset(0, {"draw": 0}).payload_kg == 0.0  # no ranges in [validation]


def test_tuning_problem_takes_the_file(tmp_path):
    text = _set_sizes(_tiny_text(), 1, 2).replace("high = [20.0, 30.0, 30.0]", "high = [12.0, 30.0, 30.0]")
    path = _write(tmp_path, text)
    problem = fj_gym.TuningProblem(budget=2, task_file=str(path))
    try:
        assert (problem.train_size, problem.validation_size) == (1, 2)
        assert np.array_equal(problem.bounds[:, 1], [12.0, 30.0, 30.0])
        costs, _ = problem.evaluate(np.array([PAPER_GAINS]))
        assert np.isfinite(costs[0])
    finally:
        problem.close()
    with pytest.raises(ValueError, match="^task_file: give it once"):
        fj_gym.TuningProblem({"task_file": str(path)}, budget=2, task_file=str(path))


def test_fj_sim_takes_the_file(tmp_path, capsys):
    from fj_gym.cli.sim import main
    from fj_gym.task.episode import evaluate

    path = _write(tmp_path, _tiny_text())
    assert main(["--task-file", str(path), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    expected, _ = evaluate(make_scenario("paper").replace(**TINY_CHANGES), PAPER_GAINS)
    assert result["cost"] == expected.cost
    bad = _write(tmp_path, "[scenario]\nclearance_mm = 25\n", "bad.toml")
    for argv, message in ((["--task-file", str(bad)], "--task-file: "),
                          (["--task-file", str(path), "--scenario", "short"], "exclude each other")):
        with pytest.raises(SystemExit) as caught:
            main(argv)
        err = capsys.readouterr().err.strip()
        assert caught.value.code == 2 and len(err.splitlines()) == 1 and message in err, err


def test_fj_bench_runs_the_file(tmp_path, monkeypatch, capsys):
    from fj_gym.bench import cli, plans
    from fj_gym.bench.storage import RUNS_FILE, read_runs

    # a private registry: the task's problem must not stay registered for the other tests
    monkeypatch.setattr(plans, "PROBLEM_FACTORIES", plans._ProblemRegistry(plans.PROBLEM_FACTORIES))
    path = _write(tmp_path, _set_sizes(_tiny_text(), 1, 2))
    out = tmp_path / "bench"
    argv = ["run", "toy", "--task-file", str(path), "--tuners", "random", "--seeds", "1", "--budget", "2",
            "--workers", "1", "--out", str(out), "--no-progress", "--no-report"]
    assert cli.main(argv) == 0
    rows = read_runs(out / RUNS_FILE)
    assert {row["scenario"] for row in rows} == {f"task:{path.resolve()}"}
    assert all(row["error"] is None and row["val_n_draws"] == 2 for row in rows), rows
    capsys.readouterr()
    assert cli.main(["run", "toy", "--task-file", str(tmp_path / "absent.toml"), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--task-file: no such task file: " in err, err


def test_fj_train_takes_the_file(tmp_path, capsys):
    from baselines.rl.train import TrainConfig, build_parser, config_from_args, load_hyperparams, main, \
        resolved_env_kwargs

    path = _write(tmp_path, _tiny_text())
    config = config_from_args(build_parser().parse_args(["--out", "x", "--task-file", str(path)]))
    assert config.env_kwargs == {"task_file": str(path.resolve())}
    kwargs = resolved_env_kwargs(config, load_hyperparams("ppo", "tuning"))
    assert kwargs == {"task_file": str(path.resolve()), "scenario_set": "train", "mode": "tuning"}
    assert resolved_env_kwargs(TrainConfig(algo="ppo", mode="tuning", out="x", env_kwargs={}),
                               load_hyperparams("ppo", "tuning"))["scenario"] == "paper"
    bad = _write(tmp_path, '[arm]\nurdf = "arm.urdf"\n', "bad.toml")
    assert main(["--out", str(tmp_path / "never"), "--task-file", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "[arm] urdf: no such file" in err, err


@pytest.mark.rl
def test_fj_train_trains_on_the_files_training_set(tmp_path):
    from baselines.rl.train import TrainConfig, train

    path = _write(tmp_path, _set_sizes(_tiny_text(), 2, 2))
    summary = train(TrainConfig(algo="ppo", mode="tuning", out=str(tmp_path / "ppo"), timesteps=8, n_envs=2,
                                env_kwargs={"task_file": str(path)}, eval_draws=1, progress=False,
                                hyperparams_overrides={"n_steps": 4, "batch_size": 8, "n_epochs": 1}))
    policy, _ = summary["evaluation"]
    assert policy["error"] is None and np.isfinite(policy["val_cost"])
    assert summary["env_kwargs"]["task_file"] == str(path)


def test_a_urdf_arm_goes_through_the_file(tmp_path):
    pytest.importorskip("yourdfpy")
    from fj_gym.model import from_urdf
    from fj_gym.presets import paper_arm

    (tmp_path / "arms").mkdir()
    urdf = tmp_path / "arms" / "paper.urdf"
    paper_arm().to_urdf(urdf)
    clearance = [0.1, 0.2, 0.3, 0.1, 0.2, 0.3]
    path = _write(tmp_path, f'[arm]\nurdf = "arms/paper.urdf"\nstiffness = 2e4\n'
                            f'[scenario]\nclearance_mm = {clearance}\npayload_kg = 1.5\nnominal_payload_kg = 0.5\n')
    scenario = load_task(path).scenario
    assert scenario.arm_source.urdf == str(urdf)
    for built, expected in ((scenario.arm(), from_urdf(urdf, clearance_mm=clearance, payload_kg=1.5, stiffness=2e4)),
                            (scenario.nominal_arm(), from_urdf(urdf, clearance_mm=0.0, payload_kg=0.5, stiffness=2e4))):
        for field in dataclasses.fields(expected):
            if field.name != "metadata":
                assert np.array_equal(getattr(built, field.name), getattr(expected, field.name)), field.name
    # every draw of a set carries the arm: its plant is the URDF's at the draw's clearances
    from fj_gym.task.scenario_sets import scenario_set

    draw = scenario_set(scenario, "train", 1)[0]
    assert draw.arm_source == scenario.arm_source
    assert np.allclose(draw.arm().clearance, draw.clearance_mm * 1e-3, rtol=0, atol=0)


def test_an_unsupported_urdf_is_one_line_led_by_the_urdf_key(tmp_path):
    pytest.importorskip("yourdfpy")
    (tmp_path / "one_link.urdf").write_text('<robot name="r"><link name="a"/></robot>\n')
    path = _write(tmp_path, '[arm]\nurdf = "one_link.urdf"\n')
    with pytest.raises(ValueError, match=r"^\S+task\.toml: \[arm\] urdf: found 0 moving revolute joints") as caught:
        load_task(path)
    assert "\n" not in str(caught.value)


def test_a_waypoint_motion_rests_at_its_poses_and_is_smooth():
    from fj_gym.task.scenario import desired_state

    poses = [[0.5, -1.2, 0.2, -1.5, 0.6, 0.2], [0.3, -1.5, 0.0, -1.55, 0.5, 0.1]]
    scenario = make_scenario("paper").replace(waypoint_times_s=[1.0, 2.5], waypoints_rad=poses)
    x, v, a, jerk = desired_state(scenario, np.array([0.0, 1.0, 2.5, 4.0]))
    assert np.array_equal(x, [scenario.q0, poses[0], poses[1], poses[1]])
    assert not np.any(v) and not np.any(a) and not np.any(jerk)  # at rest at each waypoint and after the last
    t = np.linspace(0.0, 3.0, 30001)
    x, v, a, jerk = desired_state(scenario, t)
    for signal, derivative in ((x, v), (v, a), (a, jerk)):
        scale = np.abs(derivative).max()
        assert scale > 0 and np.abs(np.gradient(signal, t, axis=0) - derivative).max() < 1e-3 * scale


def test_a_task_file_takes_waypoints(tmp_path):
    from fj_gym.task.episode import evaluate

    motion = ("waypoint_times_s = [0.15, 0.3]\n"
              "waypoints_rad = [[0.35, -1.45, 0.05, -1.5, 0.55, 0.15], [0.3, -1.5, 0.0, -1.55, 0.5, 0.1]]\n")
    text = re.sub(r"^amplitudes_rad = .*\n^periods_s = .*\n^phases_rad = .*\n", motion, _tiny_text(), count=1,
                  flags=re.M)
    scenario = load_task(_write(tmp_path, text)).scenario
    assert np.array_equal(scenario.waypoint_times_s, [0.15, 0.3]) and scenario.waypoints_rad.shape == (2, 6)
    metrics, traj = evaluate(scenario, PAPER_GAINS)
    assert np.isfinite(metrics.cost) and not metrics.diverged
    assert np.allclose(traj.x_d[150], scenario.waypoints_rad[0], rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match=r"\[motion\] waypoints_rad, amplitudes_rad: a motion is the sinusoids"):
        load_task(_write(tmp_path, text.replace("[motion]", "[motion]\namplitudes_rad = 0.1"), "both.toml"))


def test_a_urdf_task_scores_like_arm_episode_on_the_same_arms(tmp_path):
    pytest.importorskip("yourdfpy")
    from fj_gym.model import from_urdf
    from fj_gym.presets import paper_arm
    from fj_gym.task.arm_episode import evaluate_arm
    from fj_gym.task.episode import evaluate

    paper_arm().to_urdf(tmp_path / "paper.urdf")
    text = _tiny_text().replace('preset = "paper"', 'urdf = "paper.urdf"')
    scenario = load_task(_write(tmp_path, text)).scenario
    ours, _ = evaluate(scenario, PAPER_GAINS)
    plant = from_urdf(tmp_path / "paper.urdf", clearance_mm=0.25)
    nominal = from_urdf(tmp_path / "paper.urdf", clearance_mm=0.0)
    theirs, _ = evaluate_arm(scenario, plant, nominal, PAPER_GAINS)
    assert ours.cost == theirs.cost and np.isfinite(ours.cost)


def test_a_task_file_under_the_working_directory_is_named_by_its_relative_path(monkeypatch):
    """Rows keyed by the problem name stay the same in another checkout (no absolute path)."""
    from fj_gym.bench import plans

    root = Path(__file__).resolve().parents[1]
    monkeypatch.chdir(root)
    assert plans.register_task_file("fj_gym/tasks/paper.toml") == "task:fj_gym/tasks/paper.toml"
    assert plans.register_task_file(root / "fj_gym" / "tasks" / "paper.toml") == "task:fj_gym/tasks/paper.toml"
