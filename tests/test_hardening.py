"""Hardening matrix: every bad input on a public surface is answered by our own error naming it.

Surfaces: the env and the vector env, `TuningProblem`, `optimizers.minimize` for every
registered tuner, the model, the open-loop simulator, and every CLI through a subprocess.
Each bad input must raise the documented error type (ValueError), with a message that names
the argument, from a frame inside this project (not numpy's or gymnasium's words).

Also here: every tuner on a degenerate box (1e-12 wide), a box near 1e300 and a box holding
only two floats whose points are all evaluated already finishes its budget or stops with a
reason within a time limit; the run loop's stall guard on a problem without a cache; and the
two small env fixes (the scheduling mode's time_s, whole randomize ranges).

Nothing here runs a simulation except the scheduling-mode test (one 0.3 s episode).
"""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import optimizers
from fj_gym.envs.flex_joint_clearance import FlexJointClearanceEnv
from fj_gym.envs.options import apply_options, check_options
from fj_gym.envs.vector import FlexJointClearanceVectorEnv
from fj_gym.presets import paper_arm
from fj_gym.sim.openloop import simulate_open_loop
from fj_gym.task.scenario import make_scenario
from optimizers import FunctionProblem
from optimizers.interfaces import AskTellTuner

from conftest import CountingOnlyProblem

REPO = Path(__file__).resolve().parents[1]
OUR_PACKAGES = ("fj_gym", "optimizers", "baselines")
TUNERS = optimizers.available()
TINY = make_scenario("short").replace(name="tiny", duration_s=0.3, impact_time_s=0.2, ramp_s=0.1)


def raised_by_us(excinfo) -> bool:
    """Whether the innermost frame of the exception lies in one of this project's packages."""
    path = Path(str(excinfo.traceback[-1].path)).resolve()
    try:
        parts = path.relative_to(REPO).parts
    except ValueError:
        return False
    return bool(parts) and parts[0] in OUR_PACKAGES


def assert_names_argument(call, name_pattern: str, error=ValueError):
    """call() raises `error`, from our code, with a message matching `name_pattern`."""
    with pytest.raises(error) as excinfo:
        call()
    message = str(excinfo.value)
    assert re.search(name_pattern, message), f"message does not name {name_pattern!r}: {message}"
    assert raised_by_us(excinfo), f"raised outside the project: {excinfo.traceback[-1].path}: {message}"
    return excinfo


# ------------------------------------------------------------------ fixtures shared by the matrix
_shared: dict = {}


def env():
    if "env" not in _shared:
        _shared["env"] = FlexJointClearanceEnv(scenario="short")
    return _shared["env"]


def vector_env():
    if "vector_env" not in _shared:
        _shared["vector_env"] = FlexJointClearanceVectorEnv(num_envs=2, scenario="short")
    return _shared["vector_env"]


def arm():
    if "arm" not in _shared:
        _shared["arm"] = paper_arm()
    return _shared["arm"]


def tuning_problem():
    if "tuning_problem" not in _shared:
        from fj_gym.tuning.problem import TuningProblem

        _shared["tuning_problem"] = TuningProblem(env={"scenario": "short"}, budget=5)
    return _shared["tuning_problem"]


def short_env(**kwargs):
    return lambda: FlexJointClearanceEnv(scenario="short", **kwargs)


def open_loop(**kwargs):
    kwargs.setdefault("arm", None)
    target = kwargs.pop("arm") or arm()
    return lambda: simulate_open_loop(target, kwargs.pop("duration", 0.01), **kwargs)


def none_objective(X):
    return None  # the forgotten `return` of a real objective


def string_objective(X):
    return ["cheap"] * len(X)


def constant(X):
    return np.ones(len(X))


BOX2 = [[-1.0, 1.0], [-2.0, 2.0]]
DIRECTION = (1.0, 0.0, 0.0)

# (case id, call, pattern the message must match)
ENV_CASES = [
    ("action-ragged", lambda: env().check_action([1.0, [2.0, 3.0], 4.0]), r"^action"),
    ("action-string", lambda: env().check_action("abc"), r"^action"),
    ("action-none", lambda: env().check_action(None), r"^action"),
    ("action-with-none", lambda: env().check_action([1.0, None, 3.0]), r"^action"),
    ("action-dict", lambda: env().check_action({"kp": 1.0}), r"^action"),
    ("action-short", lambda: env().check_action([1.0, 2.0]), r"^action"),
    ("action-nan", lambda: env().check_action([np.nan, 1.0, 1.0]), r"^action"),
    ("impact-before-ramp", short_env(impact_time_s=0.1), r"^impact_time_s: must be >= ramp_s"),
    ("impact-at-end", short_env(impact_time_s=0.995), r"^impact_time_s"),
    ("randomize-impact-before-ramp", short_env(randomize={"impact_time_s": (0.2, 0.9)}),
     r"^randomize\['impact_time_s'\]"),
    ("randomize-pulse-past-end", short_env(randomize={"impact_time_s": (0.45, 0.999)}),
     r"^randomize\['impact_time_s'\]"),
    ("randomize-duration-past-end", short_env(impact_time_s=0.95, randomize={"impact_duration_s": (0.01, 0.1)}),
     r"^impact_time_s and randomize\['impact_duration_s'\]"),
    ("fixed-duration-randomized-time", short_env(impact_duration_s=0.1, randomize={"impact_time_s": (0.45, 0.95)}),
     r"^randomize\['impact_time_s'\] and impact_duration_s"),
    ("randomize-out-of-limits", short_env(randomize={"payload_kg": (0.0, 100.0)}),
     r"^randomize\['payload_kg'\]: must lie in \[0.0, 10.0\]"),
    ("randomize-not-a-pair", short_env(randomize={"payload_kg": 3.0}), r"^randomize\['payload_kg'\]"),
    ("randomize-string-end", short_env(randomize={"impact_peak_N": ("a", 10.0)}),
     r"^randomize\['impact_peak_N'\]"),
    ("clearance-true", short_env(clearance_mm=True), r"^clearance_mm"),
    ("clearance-string", short_env(clearance_mm="0.5"), r"^clearance_mm"),
    ("clearance-ragged", short_env(clearance_mm=[1.0, [2.0]]), r"^clearance_mm"),
    ("payload-true", short_env(payload_kg=True), r"^payload_kg"),
    ("payload-string", short_env(payload_kg="heavy"), r"^payload_kg"),
    ("scenario-with-invalid-arm", lambda: FlexJointClearanceEnv(scenario=make_scenario("short", clearance_mm=25.0)),
     r"^scenario 'short'.*clearance_mm"),
    ("scenario-unknown", lambda: FlexJointClearanceEnv(scenario="nope"), r"^scenario"),
    ("scenario-int", lambda: FlexJointClearanceEnv(scenario=3), r"^scenario"),
    ("scenario-function", lambda: FlexJointClearanceEnv(scenario=make_scenario), r"^scenario"),
    ("segment-string", short_env(segment_s="long"), r"^segment_s"),
    ("reset-impact-before-ramp", lambda: env().reset(options={"impact_time_s": 0.1}), r"^impact_time_s"),
    ("reset-randomize-past-end", lambda: env().reset(options={"randomize": {"impact_time_s": (0.5, 0.999)}}),
     r"^randomize\['impact_time_s'\]"),
    ("reset-options-list", lambda: env().reset(options=[("payload_kg", 1.0)]), r"^options"),
]

VECTOR_CASES = [
    ("actions-ragged", lambda: vector_env().step([[1.0, 2.0, 3.0], [1.0, 2.0]]), r"^actions"),
    ("actions-string", lambda: vector_env().step("abc"), r"^actions"),
    ("actions-shape", lambda: vector_env().step(np.zeros(3)), r"^actions"),
    ("seed-float", lambda: vector_env().reset(seed=1.5), r"^seed"),
    ("seed-string", lambda: vector_env().reset(seed="abc"), r"^seed"),
    ("seed-list-of-floats", lambda: vector_env().reset(seed=[1.5, 2.0]), r"^seed"),
    ("seed-negative", lambda: vector_env().reset(seed=-1), r"^seed"),
    ("seed-negative-in-list", lambda: vector_env().reset(seed=[0, -1]), r"^seed"),
    ("seed-bool", lambda: vector_env().reset(seed=True), r"^seed"),
    ("seed-wrong-count", lambda: vector_env().reset(seed=[1, 2, 3]), r"^seed"),
    ("num-envs-zero", lambda: FlexJointClearanceVectorEnv(num_envs=0, scenario="short"), r"^num_envs"),
    ("reset-mask-length", lambda: vector_env().reset(options={"reset_mask": [True, False, True]}), r"^reset_mask"),
]

MODEL_CASES = [
    ("clearance-true", lambda: paper_arm(clearance_mm=True), r"^clearance_mm"),
    ("clearance-string", lambda: paper_arm(clearance_mm="0.5"), r"^clearance_mm"),
    ("clearance-none", lambda: paper_arm(clearance_mm=None), r"^clearance_mm"),
    ("clearance-ragged", lambda: paper_arm(clearance_mm=[[1.0, 2.0], [3.0]]), r"^clearance_mm"),
    ("clearance-beyond-bearing", lambda: paper_arm(clearance_mm=25.0), r"^clearance_mm: joint 1"),
    ("clearance-negative", lambda: paper_arm(clearance_mm=-0.1), r"^clearance_mm: joint 1"),
    ("payload-true", lambda: paper_arm(payload_kg=True), r"^payload_kg"),
    ("payload-string", lambda: paper_arm(payload_kg="1"), r"^payload_kg"),
    ("payload-none", lambda: paper_arm(payload_kg=None), r"^payload_kg"),
    ("damping-ratio-string", lambda: paper_arm(damping_ratio="x"), r"^damping_ratio"),
    ("arm-field-string", lambda: arm().replace(mu_static="x"), r"^mu_static"),
    ("arm-vector-string", lambda: arm().replace(stiffness="stiff"), r"^stiffness"),
]

SIMULATOR_CASES = [
    ("arm-is-the-function", open_loop(arm=paper_arm), r"^arm: .*paper_arm\(\)"),
    ("arm-none", lambda: simulate_open_loop(None, 0.01), r"^arm"),
    ("impact-time-string", open_loop(impact=("0.1", 0.01, 200.0, DIRECTION)), r"^impact: t_start"),
    ("impact-time-bool", open_loop(impact=(True, 0.01, 200.0, DIRECTION)), r"^impact: t_start"),
    ("impact-peak-none", open_loop(impact=(0.1, 0.01, None, DIRECTION)), r"^impact: peak"),
    ("impact-string", open_loop(impact="big"), r"^impact"),
    ("impact-direction-string", open_loop(impact=(0.1, 0.01, 200.0, "up")), r"^impact"),
    ("impact-negative-start", open_loop(impact=(-1.0, 0.01, 200.0, DIRECTION)), r"^impact"),
    ("voltage-ragged", open_loop(voltage=[1.0, [2.0]]), r"^voltage"),
    ("voltage-string", open_loop(voltage="abc"), r"^voltage"),
    ("voltage-shape", open_loop(voltage=np.zeros(5)), r"^voltage"),
    ("torque-strings", open_loop(torque=["a"] * 6), r"^torque"),
    ("q0-string", open_loop(q0="home"), r"^q0"),
    ("step-string", open_loop(step="fast"), r"^step"),
    ("duration-string", open_loop(duration="0.01"), r"^duration"),
    ("output-period-string", open_loop(output_period="a"), r"^output_period"),
    ("both-inputs", open_loop(voltage=np.zeros(6), torque=np.zeros(6)), r"voltage or torque"),
]

TUNING_PROBLEM_CASES = [
    ("points-string", lambda: tuning_problem().evaluate("abc"), r"^points"),
    ("points-ragged", lambda: tuning_problem().evaluate([[1.0, 2.0, 3.0], [1.0, 2.0]]), r"^points"),
    ("points-none", lambda: tuning_problem().evaluate([[1.0, None, 3.0]]), r"^points"),
    ("points-shape", lambda: tuning_problem().evaluate(np.zeros((2, 4))), r"^points"),
]

MINIMIZE_CASES = [
    (f"{name}-{case}", (lambda name=name, objective=objective, bounds=bounds:
                        optimizers.minimize(name, objective, bounds, 10, seed=0)), pattern)
    for name in TUNERS
    for case, objective, bounds, pattern in [
        ("bounds-width-overflows", lambda X: np.zeros(len(X)), [[-1e308, 1e308], [0.0, 1.0]],
         r"^bounds must have a finite width"),
        ("bounds-strings", lambda X: np.zeros(len(X)), [["a", "b"]], r"^bounds"),
        ("objective-returns-none", none_objective, BOX2, r"^objective 'none_objective' returned None"),
    ]
] + [
    ("random-objective-returns-strings", lambda: optimizers.minimize("random", string_objective, BOX2, 10, seed=0),
     r"^objective 'string_objective'"),
    ("random-bounds-complex", lambda: optimizers.minimize("random", constant, [[0.0, 1j]], 10, seed=0), r"^bounds"),
    ("random-bounds-booleans", lambda: optimizers.minimize("random", constant, [[False, True]], 10, seed=0),
     r"^bounds"),
    ("afsa-idle-generations-zero", lambda: optimizers.make("afsa", bounds=BOX2, seed=0, idle_generations=0),
     r"^idle_generations"),
    ("function-problem-points-strings", lambda: FunctionProblem(lambda X: np.zeros(len(X)), BOX2, 5).evaluate("ab"),
     r"^points"),
]

MATRIX = [pytest.param(call, pattern, id=f"{surface}:{case}")
          for surface, cases in (("env", ENV_CASES), ("vector", VECTOR_CASES), ("model", MODEL_CASES),
                                 ("simulator", SIMULATOR_CASES), ("tuning-problem", TUNING_PROBLEM_CASES),
                                 ("minimize", MINIMIZE_CASES))
          for case, call, pattern in cases]


@pytest.mark.parametrize("call, pattern", MATRIX)
def test_bad_input_raises_our_value_error_naming_the_argument(call, pattern):
    assert_names_argument(call, pattern)


def test_the_matrix_covers_at_least_sixty_inputs():
    assert len(MATRIX) >= 60


# -------------------------------------------------------- configuration errors spend nothing
def test_an_objective_returning_none_is_charged_nothing():
    problem = FunctionProblem(none_objective, BOX2, 5)
    assert_names_argument(lambda: problem.evaluate([[0.0, 0.0], [0.5, 0.5]]), r"^objective")
    assert problem.evaluations == 0 and problem.failed_evaluations == 0


def test_an_always_invalid_scenario_fails_when_the_tuning_problem_is_built():
    from fj_gym.tuning.problem import TuningProblem

    for env_kwargs, pattern in [({"scenario": "short", "impact_time_s": 0.1}, r"^impact_time_s"),
                                ({"scenario": "short", "randomize": {"impact_time_s": (0.45, 0.999)}},
                                 r"^randomize\['impact_time_s'\]"),
                                ({"scenario": make_scenario("short", clearance_mm=25.0)}, r"^scenario")]:
        assert_names_argument(lambda: TuningProblem(env=env_kwargs, budget=5), pattern)


# ------------------------------------------------------------------------------ no hang
TIME_LIMIT_S = 30.0
TWO_FLOATS = [[1.0, np.nextafter(1.0, 2.0)]]


class _TimeLimit:
    """Raise TimeoutError in the main thread after `seconds` (SIGALRM), so a hang fails, not blocks."""

    def __init__(self, seconds: float):
        self.seconds = seconds

    def __enter__(self):
        def expire(signum, frame):
            raise TimeoutError(f"no result within {self.seconds} s")

        self.previous = signal.signal(signal.SIGALRM, expire)
        signal.setitimer(signal.ITIMER_REAL, self.seconds)
        return self

    def __exit__(self, *exc):
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, self.previous)
        return False


@pytest.mark.parametrize("name", TUNERS)
@pytest.mark.parametrize("case", ["box-1e-12-wide", "box-near-1e300", "two-floats-all-evaluated"])
def test_every_tuner_finishes_or_stops_with_a_reason(name, case):
    budget = 60
    if case == "box-1e-12-wide":
        bounds = [[0.0, 1e-12], [5.0, 5.0 + 1e-12]]
    elif case == "box-near-1e300":
        bounds = [[1e300, 1.000000001e300], [-1.000000001e300, -1e300]]
    else:
        bounds = TWO_FLOATS
    problem = FunctionProblem(constant, bounds, budget)
    if case == "two-floats-all-evaluated":
        problem.evaluate(np.array(bounds).T)  # both points of the box: nothing new is left
    tuner = optimizers.make(name, bounds=problem.bounds, seed=0, budget=budget)
    started = time.perf_counter()
    with _TimeLimit(TIME_LIMIT_S):
        result = optimizers.minimize_problem(tuner, problem)
    assert time.perf_counter() - started < TIME_LIMIT_S
    assert result.stop, "a run must end with a reason"
    assert result.evaluations <= budget
    if case == "two-floats-all-evaluated":
        assert result.evaluations == 2  # nothing charged for points already evaluated


class _RepeatingTuner(AskTellTuner):
    """Asks the same point forever."""

    def _ask(self):
        return self.lower[None, :].copy()

    def _tell(self, X, costs):
        pass


def test_stall_guard_stops_a_tuner_that_repeats_points_on_a_problem_without_a_cache():
    # no cache: every repeat is charged
    problem = CountingOnlyProblem(BOX2, budget=10**6, objective=lambda X: np.ones(len(X)))
    tuner = _RepeatingTuner(BOX2, seed=0, budget=None)
    with _TimeLimit(TIME_LIMIT_S):
        result = optimizers.minimize_problem(tuner, problem, max_stalled_batches=5)
    assert result.stop == {"stalled": 5}
    assert problem.evaluations == 6  # the first evaluation, then five repeats


def test_afsa_reports_why_it_stopped_when_the_school_cannot_move():
    result = optimizers.minimize("afsa", constant, [[1e300, 1.000000001e300]], 500, seed=0)
    assert set(result.stop) == {"no_new_points"} and result.evaluations < 500


# ----------------------------------------------------------------------- small env fixes
def test_accepted_randomize_ranges_give_a_valid_scenario_at_every_draw():
    base = make_scenario("short")
    ranges = {"impact_time_s": (base.ramp_s, 0.99), "impact_duration_s": (1e-3, 0.01)}
    options = check_options({"randomize": ranges}, base)
    rng = np.random.default_rng(0)
    for _ in range(200):
        scenario = apply_options(base, options, rng)
        assert base.ramp_s <= scenario.impact_time_s
        assert scenario.impact_time_s + scenario.impact_duration_s <= base.duration_s + 1e-12


def test_clearance_scale_draws_one_factor_for_every_joint_of_a_set_draw():
    from fj_gym.task.scenario_sets import scenario_set

    base = make_scenario("paper", clearance_mm=0.25)
    plain = scenario_set(base, "train", 4)
    scaled = scenario_set(base, "train", 4, ranges={"clearance_scale": (0.0, 2.0)})
    for one, other in zip(plain, scaled):
        factors = other.clearance_mm / one.clearance_mm  # the set's per-joint jitter is kept
        assert np.allclose(factors, factors[0]) and 0.0 <= factors[0] <= 2.0
    # the other keys' draws keep their bits (the new key comes last in RANDOMIZABLE)
    payload = scenario_set(base, "train", 4, ranges={"payload_kg": (0.0, 5.0)})
    both = scenario_set(base, "train", 4, ranges={"payload_kg": (0.0, 5.0), "clearance_scale": (0.0, 2.0)})
    assert [d.payload_kg for d in payload] == [d.payload_kg for d in both]


@pytest.mark.parametrize("ranges, message", [
    ({"clearance_scale": (0.0, 5.0)}, r"^randomize\['clearance_scale'\]: must lie in \[0.0, 4.0\]"),
    ({"clearance_scale": (0.5, 0.2)}, r"^randomize\['clearance_scale'\]: need lo <= hi"),
    ({"clearance_scale": (0.0, 2.0), "clearance_mm": (0.0, 0.5)}, r"give one of them"),
])
def test_bad_clearance_scale_ranges_name_the_key(ranges, message):
    with pytest.raises(ValueError, match=message):
        check_options({"randomize": ranges}, make_scenario("short"))


def test_a_clearance_scale_past_the_clearance_limit_names_the_key():
    base = make_scenario("short", clearance_mm=2.0)
    options = check_options({"randomize": {"clearance_scale": (0.0, 3.0)}}, base)
    with pytest.raises(ValueError, match=r"^randomize\['clearance_scale'\]: its upper end makes a clearance of 6 mm"):
        apply_options(base, options, np.random.default_rng(0))


def test_scheduling_time_never_passes_the_episode_end():
    env = FlexJointClearanceEnv(scenario=TINY, mode="scheduling", segment_s=0.2)
    env.reset(seed=0)
    times, terminated = [], False
    while not terminated:
        _, _, terminated, _, info = env.step([0.0, 0.0, 0.0])
        times.append(info["time_s"])
    assert times[-1] == pytest.approx(TINY.duration_s) and max(times) <= TINY.duration_s
    assert times == sorted(times)


# ---------------------------------------------------------------------------------- CLIs
def _file_in_the_way(tmp: Path) -> str:
    blocker = tmp / "not-a-folder"
    blocker.write_text("")
    return str(blocker)


CLI_CASES = [
    # (id, module, argv (with {tmp} and {file} placeholders), pattern the one line must match)
    ("sim-clearance-beyond-bearing", "fj_gym.cli.sim", ["--clearance-mm", "25"], r"--clearance-mm: clearance_mm"),
    ("sim-clearance-nan", "fj_gym.cli.sim", ["--clearance-mm", "nan"], r"--clearance-mm"),
    ("sim-clearance-word", "fj_gym.cli.sim", ["--clearance-mm", "wide"], r"--clearance-mm"),
    ("sim-scenario-unknown", "fj_gym.cli.sim", ["--scenario", "nope"], r"--scenario"),
    ("sim-gains-words", "fj_gym.cli.sim", ["--gains", "a,b,c"], r"--gains"),
    ("sim-gains-count", "fj_gym.cli.sim", ["--gains", "1,2"], r"--gains"),
    ("sim-no-pid-and-gains", "fj_gym.cli.sim", ["--no-pid", "--gains", "1,2,3"], r"--no-pid and --gains"),
    ("sim-unknown-option", "fj_gym.cli.sim", ["--fast"], r"--fast"),
    ("sim-plot-under-a-file", "fj_gym.cli.sim", ["--plot", "{file}/fig.png"], r"--plot: .* is a file"),
    ("sim-plot-into-a-folder", "fj_gym.cli.sim", ["--plot", "{tmp}"], r"--plot: .* is a folder"),
    ("sim-plot-unknown-format", "fj_gym.cli.sim", ["--plot", "{tmp}/fig.xyz"], r"--plot: .* must end in"),
    ("perf-episode-inf", "fj_gym.cli.perf", ["--episode", "inf"], r"--episode"),
    ("perf-episode-off-grid", "fj_gym.cli.perf", ["--episode", "0.0005"], r"--episode"),
    ("perf-naive-window-zero", "fj_gym.cli.perf", ["--naive-window", "0"], r"--naive-window"),
    ("perf-vector-negative", "fj_gym.cli.perf", ["--vector", "-1"], r"--vector"),
    ("perf-write-under-a-file", "fj_gym.cli.perf", ["--write", "{file}/perf.md"], r"--write: .* is a file"),
    ("perf-write-into-a-folder", "fj_gym.cli.perf", ["--write", "{tmp}"], r"--write: .* is a folder"),
    ("demo-duration-negative", "fj_gym.cli.demo", ["--duration", "-1"], r"--duration"),
    ("demo-duration-word", "fj_gym.cli.demo", ["--duration", "long"], r"--duration"),
]
#: fj_gym/cli/demo.py still prints argparse's usage line before the error (it has not moved to
#: fj_gym.cli.args.OneLineArgumentParser); its exit status and the absence of a traceback are checked.
MULTI_LINE_CLIS: set = set()
PROGRAMS = {"fj_gym.cli.sim": "fj-sim", "fj_gym.cli.perf": "fj-perf", "fj_gym.cli.demo": "fj-demo"}


#: run in their own interpreter, as a user runs them (the rest run in-process through main(argv),
#: where a traceback would be an error of the test itself): a few per CLI keep the test fast
SUBPROCESS_CASES = {"sim-clearance-beyond-bearing", "sim-plot-under-a-file", "perf-episode-inf",
                    "perf-write-under-a-file", "demo-duration-negative"}


@pytest.fixture(scope="module")
def cli_tmp(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("cli")
    return tmp, _file_in_the_way(tmp)


@pytest.fixture(scope="module")
def subprocess_runs(cli_tmp):
    """The subprocess cases, started together, each in its own interpreter."""
    tmp, blocker = cli_tmp
    quiet = dict(os.environ, PYTHONWARNINGS="ignore")  # a library's warning is not the CLI's answer
    processes = {}
    for case, module, argv, _ in CLI_CASES:
        if case in SUBPROCESS_CASES:
            args = [part.format(tmp=tmp, file=blocker) for part in argv]
            processes[case] = subprocess.Popen([sys.executable, "-m", module, *args], cwd=REPO, text=True,
                                               env=quiet, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    runs = {}
    for case, process in processes.items():
        stdout, stderr = process.communicate(timeout=120)
        runs[case] = (process.returncode, stdout, stderr)
    return runs


def _run_in_process(module: str, args: list, capsys):
    import importlib

    main = importlib.import_module(module).main
    with pytest.raises(SystemExit) as exit_info:
        main(args)
    captured = capsys.readouterr()
    return exit_info.value.code, captured.out, captured.err


@pytest.mark.parametrize("case, module, argv, pattern", CLI_CASES, ids=[c[0] for c in CLI_CASES])
def test_every_cli_answers_a_bad_argument_with_one_line_and_exit_2(subprocess_runs, cli_tmp, capsys, case, module,
                                                                  argv, pattern):
    tmp, blocker = cli_tmp
    if case in SUBPROCESS_CASES:
        returncode, stdout, stderr = subprocess_runs[case]
    else:
        returncode, stdout, stderr = _run_in_process(module, [a.format(tmp=tmp, file=blocker) for a in argv], capsys)
    assert returncode == 2, (returncode, stderr)
    assert "Traceback" not in stderr and stdout == ""
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert lines[-1].startswith(f"{PROGRAMS[module]}: error: "), lines
    assert re.search(pattern, lines[-1]), lines
    if module not in MULTI_LINE_CLIS:
        assert len(lines) == 1, lines


def test_every_cli_has_a_subprocess_case():
    modules = {module for case, module, _, _ in CLI_CASES if case in SUBPROCESS_CASES}
    assert modules == set(PROGRAMS)
