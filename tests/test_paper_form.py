"""The paper's controller form (`pid_form="raw"`, `pid_reference="pre"`) from every interface (issue 30).

The env, its vector env, `TuningProblem` and `fj-bench paper` each take the form and give,
bitwise, the J of the library path `evaluate(..., gains=ControllerGains(pid_form="raw",
pid_reference="pre"))` on the `short` scenario; bad values raise a clear error; the defaults
stay the default form. Every form of a scenario is normalised by the same no-PID run.
"""
from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import fj_gym
from fj_gym.constants import PAPER_GAINS
from fj_gym.control.backstepping import ControllerGains
from fj_gym.task.episode import (DEFAULT_CONTROLLER_GAINS, baseline, baseline_gains, evaluate, run_scenario,
                                 score)
from fj_gym.task.scenario import make_scenario
from fj_gym.task.scenario_sets import scenario_set

PAPER_FORM = ControllerGains(pid_form="raw", pid_reference="pre")
PAPER_KWARGS = {"pid_form": "raw", "pid_reference": "pre"}
SHORT = make_scenario("short")
OTHER_GAINS = (4.0, -2.0, 6.0)


def library_cost(scenario=SHORT, pid=PAPER_GAINS, gains=PAPER_FORM) -> float:
    return evaluate(scenario, pid, gains=gains)[0].cost


# ------------------------------------------------------------------ normalisation
def test_no_pid_run_does_not_depend_on_the_pid_form():
    """The baseline is the same no-PID run in every form: simulated in the raw form it is bitwise the
    default form's, and the cache hands out the one entry (`baseline_gains`)."""
    raw, default = run_scenario(SHORT, None, PAPER_FORM), run_scenario(SHORT, None, DEFAULT_CONTROLLER_GAINS)
    for name in ("spring_torque", "tau_pre", "q", "tool_position"):
        assert getattr(raw, name).tobytes() == getattr(default, name).tobytes(), name
    assert baseline_gains(PAPER_FORM) == DEFAULT_CONTROLLER_GAINS
    assert baseline(SHORT, PAPER_FORM) is baseline(SHORT, DEFAULT_CONTROLLER_GAINS)
    # the non-PID settings still key the cache
    assert baseline_gains(ControllerGains(c1=9.0, pid_form="raw")) == ControllerGains(c1=9.0)


def test_the_form_changes_the_tuned_run():
    assert library_cost() != library_cost(gains=DEFAULT_CONTROLLER_GAINS)


# ---------------------------------------------------------------------------- env
def test_env_paper_form_gives_the_library_cost():
    env = gym.make(fj_gym.ENV_ID, scenario="short", **PAPER_KWARGS)
    assert env.unwrapped.controller_gains == PAPER_FORM
    obs, info = env.reset(seed=0)
    assert np.array_equal(info["baseline_ripple_Nm"], baseline(SHORT).ripple_Nm)
    _, reward, terminated, _, info = env.step(np.array(PAPER_GAINS))
    assert terminated and -reward == library_cost() and info["cost"] == library_cost()


def test_vector_env_paper_form_gives_the_library_costs():
    envs = gym.make_vec(fj_gym.ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", scenario="short",
                        **PAPER_KWARGS)
    envs.reset(seed=0)
    _, rewards, _, _, _ = envs.step(np.array([PAPER_GAINS, OTHER_GAINS]))
    envs.close()
    assert (-rewards).tolist() == [library_cost(), library_cost(pid=OTHER_GAINS)]


def test_scheduling_mode_runs_the_paper_form():
    """Constant gains over every segment: the whole episode's J is the library's."""
    env = gym.make(fj_gym.ENV_ID, scenario="short", mode="scheduling", segment_s=0.25, **PAPER_KWARGS)
    env.reset(seed=0)
    terminated = False
    while not terminated:
        _, _, terminated, _, info = env.step(np.array(PAPER_GAINS))
    assert info["episode_metrics"]["cost"] == library_cost()


def test_env_default_form_is_unchanged():
    env = gym.make(fj_gym.ENV_ID, scenario="short").unwrapped
    assert env.controller_gains is DEFAULT_CONTROLLER_GAINS
    assert (env.controller_gains.pid_form, env.controller_gains.pid_reference) == ("scaled", "demand")
    explicit = gym.make(fj_gym.ENV_ID, scenario="short", pid_form="scaled", pid_reference="demand").unwrapped
    assert explicit.controller_gains is DEFAULT_CONTROLLER_GAINS


@pytest.mark.parametrize("kwargs, needle", [
    ({"pid_form": "paper"}, "pid_form: expected one of 'raw', 'scaled', got 'paper'"),
    ({"pid_form": ""}, "pid_form: expected one of 'raw', 'scaled', got ''"),
    ({"pid_form": 1}, "pid_form: expected one of 'raw', 'scaled', got 1"),
    ({"pid_form": ["raw"]}, "pid_form: expected one of 'raw', 'scaled'"),
    ({"pid_reference": "demmand"}, "pid_reference: expected one of 'pre', 'demand', got 'demmand'"),
    ({"pid_form": "raw", "pid_reference": "RAW"}, "pid_reference: expected one of 'pre', 'demand'"),
])
def test_env_bad_form_names_the_keyword_and_the_values(kwargs, needle):
    # (None is no bad value: it means the controller's own form, the default's or a task file's)
    with pytest.raises(ValueError) as caught:
        gym.make(fj_gym.ENV_ID, scenario="short", **kwargs)
    assert needle in str(caught.value)


def test_form_is_no_reset_option():
    env = gym.make(fj_gym.ENV_ID, scenario="short")
    with pytest.raises(ValueError, match="pid_form: unknown scenario option"):
        env.reset(seed=0, options={"pid_form": "raw"})


# ------------------------------------------------------------------ TuningProblem
def test_tuning_problem_single_scenario_paper_form():
    problem = fj_gym.TuningProblem({"scenario": "short", **PAPER_KWARGS}, budget=2, scenario_set=None)
    costs, infos = problem.evaluate(np.array([PAPER_GAINS]))
    problem.close()
    assert costs.tolist() == [library_cost()] and infos[0]["draw_costs"].tolist() == [library_cost()]


def test_tuning_problem_training_draws_paper_form():
    """Each training draw's J is the library's on that draw: normalised by that draw's no-PID run."""
    problem = fj_gym.TuningProblem({"scenario": "short", **PAPER_KWARGS}, budget=2, train_size=2, validation_size=2)
    costs, infos = problem.evaluate(np.array([PAPER_GAINS]))
    problem.close()
    expected = [library_cost(draw) for draw in scenario_set(SHORT, "train", 2)]
    assert infos[0]["draw_costs"].tolist() == expected
    assert costs[0] == np.mean(expected)


def test_tuning_problem_bad_form_raises_in_the_constructor():
    with pytest.raises(ValueError, match="pid_reference: expected one of 'pre', 'demand'"):
        fj_gym.TuningProblem({"scenario": "short", "pid_reference": "tau_pre"}, budget=2, scenario_set=None)


# ---------------------------------------------------------------- fj-bench paper
def test_paper_runs_are_the_library_runs_in_the_paper_form():
    from fj_gym.bench.paper_runs import run_recorded

    # the recorded runs go row by row (~8 s for `short`): a 0.2-s cut of it
    tiny = SHORT.replace(name="tiny", duration_s=0.2, impact_time_s=0.15, ramp_s=0.1)
    recorded = run_recorded([("paper form", tiny, PAPER_GAINS)], PAPER_FORM)[0].trajectory
    direct = run_scenario(tiny, PAPER_GAINS, PAPER_FORM)
    for name in ("spring_torque", "tau_pre", "q", "tool_position"):
        assert getattr(recorded, name).tobytes() == getattr(direct, name).tobytes(), name
    assert score(tiny, recorded, baseline(tiny, PAPER_FORM)).cost == library_cost(tiny)


def test_paper_afsa_objective_is_the_library_cost_in_the_paper_form(tmp_path):
    from fj_gym.bench.paper_long import long_run

    afsa = long_run(tmp_path, "afsa", "paper", "short", budget=1, validation_size=2, settings={"try_number": 1},
                    log=lambda text: None)
    assert afsa["paper_gains_cost"] == library_cost()
    assert afsa["zero_gains_cost"] == library_cost(pid=(0.0, 0.0, 0.0))


def _captured_report(monkeypatch, argv, tmp_path):
    from fj_gym.bench import cli, paper

    seen = {}

    def fake_report(out, gains, source, **kwargs):
        seen.update(kwargs, gains=gains, source=source)
        return []

    monkeypatch.setattr(paper, "build_paper_report", fake_report)
    assert cli.main(["paper", "--out", str(tmp_path), *argv]) == 0
    return seen


def test_bench_paper_flags_reach_the_report(monkeypatch, tmp_path):
    seen = _captured_report(monkeypatch, ["--pid-form", "raw", "--pid-reference", "pre"], tmp_path)
    assert (seen["pid_form"], seen["pid_reference"]) == ("raw", "pre")
    assert seen["gains"] == PAPER_GAINS and "default PID form" in seen["source"]  # the study's gains are not this form's
    assert seen["command"].endswith("--pid-form raw --pid-reference pre")
    seen = _captured_report(monkeypatch, ["--pid-form", "raw", "--gains", "1,2,3"], tmp_path)
    assert (seen["pid_form"], seen["pid_reference"], seen["gains"]) == ("raw", "demand", (1.0, 2.0, 3.0))


def test_bench_paper_default_form_is_unchanged(monkeypatch, tmp_path):
    from fj_gym.bench.paper import default_gains

    seen = _captured_report(monkeypatch, [], tmp_path)
    assert (seen["pid_form"], seen["pid_reference"]) == ("scaled", "demand")
    assert (seen["gains"], seen["source"]) == default_gains()
    assert "--pid" not in seen["command"]


@pytest.mark.parametrize("argv, needle", [
    (["paper", "--pid-form", "paper"], "--pid-form 'paper': expected one of raw, scaled"),
    (["paper", "--pid-reference", "tau_pre"], "--pid-reference 'tau_pre': expected one of pre, demand"),
    (["paper", "--pid-form"], "--pid-form"),
])
def test_bench_paper_bad_form_is_one_line_and_exit_2(argv, needle, capsys):
    from fj_gym.bench.cli import main

    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0]


def test_readme_states_the_form():
    from fj_gym.bench.paper import controller_form, form_text

    assert "paper's raw form" in form_text(controller_form("raw", "pre"))
    assert "τ_pre − τ_s" in form_text(controller_form("raw", "pre"))
    assert "not numerically the paper's gains" in form_text(controller_form())
    assert "not the paper's form" in form_text(controller_form("raw", "demand"))
