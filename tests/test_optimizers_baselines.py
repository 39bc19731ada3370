"""Baseline specifics: batch shapes, settings from their sources, the scipy thread bridge."""

import math
import threading

import numpy as np
import pytest

from baselines.scipy_bridge import ScipyBridge
from optimizers import FunctionProblem, make, minimize_problem
from optimizers.benchmarks import sphere

BOX3 = [[-5.0, 5.0], [-1.0, 1.0], [0.0, 10.0]]


def test_pso_defaults_are_clerc_constriction_and_spso_swarm_size():
    phi = 4.1
    chi = 2.0 / abs(2.0 - phi - math.sqrt(phi * phi - 4.0 * phi))
    tuner = make("pso", bounds=BOX3, seed=0)
    assert tuner.inertia == pytest.approx(chi, abs=1e-4)
    assert tuner.cognitive == tuner.social == pytest.approx(chi * phi / 2.0, abs=1e-4)
    assert tuner.swarm_size == 10 + int(2 * math.sqrt(3)) == len(tuner.ask())


def test_de_asks_one_whole_population_per_batch():
    tuner = make("de", bounds=BOX3, seed=0, budget=1000)
    sizes = []
    for _ in range(4):
        X = tuner.ask()
        sizes.append(len(X))
        tuner.tell(X, sphere(X))
    tuner.close()
    assert sizes == [15 * 3] * 4


def test_nelder_mead_simplex_is_inside_the_box_and_spans_every_axis():
    tuner = make("nelder-mead", bounds=BOX3, seed=0, budget=100)
    x0 = np.array([4.9, -0.95, 10.0])  # near or on the upper walls
    simplex = tuner.initial_simplex(x0)
    tuner.close()
    low, high = np.array(BOX3).T
    assert np.all((simplex >= low) & (simplex <= high))
    edges = simplex[1:] - simplex[0]
    np.testing.assert_allclose(np.abs(np.diag(edges)), 0.1 * (high - low))


def test_cmaes_restarts_after_convergence_and_logs_each_run():
    tuner = make("cmaes", bounds=BOX3, seed=1, budget=3000)
    result = minimize_problem(tuner, FunctionProblem(sphere, BOX3, 3000))
    assert result.evaluations == 3000
    assert len(tuner.run_log) >= 1 and all(run["stop"] for run in tuner.run_log)


def test_cmaes_first_run_starts_at_x0_and_its_restarts_at_random():
    x0 = [1.0, -0.5, 2.0]
    started = make("cmaes", bounds=BOX3, seed=1, budget=1000, x0=x0, sigma0=1e-3)
    X = started.ask()
    np.testing.assert_allclose(X.mean(axis=0), x0, atol=0.05)
    started.tell(X, sphere(X))
    default = make("cmaes", bounds=BOX3, seed=1, budget=1000, sigma0=1e-3)
    assert np.abs(default.ask().mean(axis=0) - x0).max() > 0.5
    started._start_run()  # a restart, as after pycma's stop
    assert np.abs(started.ask().mean(axis=0) - x0).max() > 0.5


@pytest.mark.parametrize("name", ["cmaes", "de", "nelder-mead"])
def test_without_restarts_the_library_stop_ends_the_tuner(name):
    tuner = make(name, bounds=BOX3, seed=1, budget=100000, restarts=False)
    result = minimize_problem(tuner, FunctionProblem(sphere, BOX3, 100000))
    assert result.evaluations < 100000
    assert "budget" not in result.stop and result.stop


def test_bridge_round_trip_and_close_mid_run():
    calls = []

    def run(objective):
        for k in range(1000):
            calls.append(float(objective(np.full((2, 1), k))[0]))
        return "done"

    bridge = ScipyBridge(run)
    for k in range(3):
        X = bridge.request()
        np.testing.assert_array_equal(X, np.full((2, 1), k))
        bridge.reply(X[:, 0] * 10.0)
    bridge.close()
    bridge.close()  # idempotent
    assert calls == [0.0, 10.0, 20.0]
    assert not any(t.is_alive() and t is bridge._thread for t in threading.enumerate())


def test_bridge_reports_the_outcome_and_re_raises_errors():
    finished = ScipyBridge(lambda objective: objective(np.zeros((1, 1)))[0] + 1.0)
    assert finished.request().shape == (1, 1)
    finished.reply(np.array([41.0]))
    assert finished.request() is None and finished.outcome == 42.0

    def broken(objective):
        raise ArithmeticError("scipy failed")

    with pytest.raises(ArithmeticError):
        ScipyBridge(broken).request()
