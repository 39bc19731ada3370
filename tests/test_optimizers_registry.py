"""Every registered tuner: bounds, budget, seeding, failures, and quality on 3-D test functions.

Quality thresholds (shifted sphere and shifted Rastrigin, optimum at
C = (1.3, -0.7, 2.1), box [-5.12, 5.12]^3, default settings of each tuner).
Each threshold is the worst best-cost over seeds 0-9, measured when the tuner
was written, rounded up; the test runs seeds 0 and 1.

=============  ======  =========  ==========  ============================================
tuner          budget  sphere <   rastrigin <  note
=============  ======  =========  ==========  ============================================
afsa           20000   1e-2       6.0         paper units (visual 1, step 0.1) move slowly
afsa-adaptive  3000    1e-5       5.0         5 fish, shrinking visual; Rastrigin: local minima
cmaes          3000    1e-8       3.5         restarts; may end in the 1-2 local minima
de             3000    1e-8       1e-3
nelder-mead    3000    1e-6       5.0         random restarts; a local method on Rastrigin
pso            3000    1e-8       2.0
random         3000    0.5        9.0         the floor
tpe            300     5e-2       12.0        small budget: optuna TPE is slow per trial
ppo-tuner      300     1.5        12.0        PPO on a one-state bandit (baselines.rl.tuner); slow per batch
bo-gp          20      0.3        30.0        BoTorch GP: a model fit per point, so a tiny budget, seed 0 only
ngopt          100     1e-11      35.0        NGOpt picks Cobyla (local) at this budget, from a random start
=============  ======  =========  ==========  ============================================
"""

import sys
import threading

import numpy as np
import pytest

import optimizers
from optimizers import AskTellTuner, FunctionProblem, make, minimize_problem
from optimizers.benchmarks import rastrigin, sphere

REQUIRED = {"afsa", "pso", "de", "cmaes", "nelder-mead", "random", "tpe"}
NAMES = optimizers.available()
CENTRE = np.array([1.3, -0.7, 2.1])
BOX3 = [[-5.12, 5.12]] * 3

QUALITY = {  # name: (budget, sphere threshold, rastrigin threshold)
    "afsa": (20000, 1e-2, 6.0),
    "afsa-adaptive": (3000, 1e-5, 5.0),
    "cmaes": (3000, 1e-8, 3.5),
    "de": (3000, 1e-8, 1e-3),
    "nelder-mead": (3000, 1e-6, 5.0),
    "pso": (3000, 1e-8, 2.0),
    "random": (3000, 0.5, 9.0),
    "tpe": (300, 5e-2, 12.0),
    "ppo-tuner": (300, 1.5, 12.0),
    "bo-gp": (20, 0.3, 30.0),
    "ngopt": (100, 1e-11, 35.0),
}
#: seeds of the quality test where the default (0, 1) would take too long
QUALITY_SEEDS = {"bo-gp": (0,)}
#: tuners whose quality test takes more than a few seconds (bo-gp: 20 GP fits, 5-10 s on 2 shared cores)
SLOW_QUALITY = {"bo-gp"}


def small_budget(name, budget=300):
    # TPE and the RL tuner are slow per batch; a sixth of the budget still spans several batches.
    # bo-gp fits a GP per point (a few tenths of a second): 8-12 points, a Sobol design and a model.
    # ngopt: NGOpt's meta-model (its pick from budget 200 in 3-D) is slow per ask; a fifth keeps Cobyla.
    if name == "bo-gp":
        return max(8, budget // 40)
    if name == "ngopt":
        return budget // 5
    return max(40, budget // 6) if name in ("tpe", "ppo-tuner") else budget


class Recorder:
    """Wraps an objective; remembers every row evaluated and checks it is in the box."""

    def __init__(self, objective, bounds):
        self.objective = objective
        self.bounds = np.asarray(bounds, dtype=float)
        self.rows = []

    def __call__(self, X):
        assert np.all(X >= self.bounds[:, 0]) and np.all(X <= self.bounds[:, 1]), "point outside the box"
        self.rows.extend(map(tuple, X))
        return self.objective(X)


def test_required_tuners_are_registered():
    assert REQUIRED <= set(NAMES)
    assert set(QUALITY) == set(NAMES), "every registered tuner needs a stated quality threshold"


@pytest.mark.parametrize("name", NAMES)
def test_respects_bounds_and_budget(name):
    # Unequal widths, and an optimum outside the box so the search presses on the walls.
    bounds = [[-20.0, 20.0], [-30.0, 30.0], [0.0, 1.0]]
    objective = Recorder(lambda X: sphere(X, np.array([25.0, -40.0, 3.0])), bounds)
    budget = small_budget(name, 500)
    problem = FunctionProblem(objective, bounds, budget)
    tuner = make(name, bounds=bounds, seed=3, budget=budget)
    asked = []
    original_ask = tuner.ask

    def recording_ask():
        batch = original_ask()
        asked.append(batch)
        return batch

    tuner.ask = recording_ask
    result = minimize_problem(tuner, problem)
    every_asked = np.vstack(asked)
    low, high = np.array(bounds).T
    assert np.all((every_asked >= low) & (every_asked <= high)), "an asked point left the box"
    assert result.evaluations == problem.evaluations == len(objective.rows) <= budget
    # A swarm collapsed exactly onto the corner optimum only re-asks known points
    # (free cache hits); the loop then ends the run as stalled.
    assert result.evaluations == budget or "stalled" in result.stop, result.stop
    assert result.history == problem.history


@pytest.mark.parametrize("name", NAMES)
def test_seedable(name):
    def run(seed):
        return optimizers.minimize(name, lambda X: rastrigin(X, CENTRE), BOX3, small_budget(name), seed)

    first, again, other = run(11), run(11), run(12)
    assert first.history == again.history
    np.testing.assert_array_equal(first.best_x, again.best_x)
    assert first.history != other.history


@pytest.mark.parametrize("name", NAMES)
def test_failing_candidates_are_recorded_and_the_run_goes_on(name, monkeypatch):
    """A cost function that raises for one candidate: a failed evaluation, and the run goes on.

    The failure is charged to the budget, listed in ``Result.failures`` with its
    error, told to the tuner as +inf, and the tuner keeps asking.
    """
    def fragile(X):
        if np.any(X[:, 0] > 2.0):  # a "diverging simulation" region
            raise FloatingPointError(f"simulation diverged at Kp = {X[0, 0]:.6f}")
        return sphere(X, CENTRE)

    told = []
    original_tell = AskTellTuner.tell

    def spying_tell(self, X, costs):
        told.append((np.array(X, dtype=float), np.array(costs, dtype=float)))
        return original_tell(self, X, costs)

    monkeypatch.setattr(AskTellTuner, "tell", spying_tell)
    budget = small_budget(name, 240)
    result = optimizers.minimize(name, fragile, BOX3, budget, seed=5)
    assert result.evaluations == budget, "failed evaluations count against the budget, and the run goes on"
    assert 0 < result.failed_evaluations < budget
    assert len(result.failures) == result.failed_evaluations
    for number, x, error in result.failures:
        assert 1 <= number <= budget and x[0] > 2.0
        assert error == f"FloatingPointError: simulation diverged at Kp = {x[0]:.6f}"
    numbers = [number for number, _, _ in result.failures]
    assert numbers == sorted(set(numbers))
    # the tuner was told +inf for every failing point and a finite cost for every other one
    X_told = np.vstack([X for X, _ in told])
    costs_told = np.concatenate([costs for _, costs in told])
    failing = X_told[:, 0] > 2.0
    assert np.all(costs_told[failing] == np.inf) and np.all(np.isfinite(costs_told[~failing]))
    assert len(told) > 1 and failing.any()
    assert np.isfinite(result.best_cost) and result.best_x[0] <= 2.0


@pytest.mark.parametrize("name", [pytest.param(name, marks=pytest.mark.slow) if name in SLOW_QUALITY else name
                                  for name in NAMES])
def test_reaches_a_good_solution_in_3d(name):
    budget, sphere_threshold, rastrigin_threshold = QUALITY[name]
    for seed in QUALITY_SEEDS.get(name, (0, 1)):
        on_sphere = optimizers.minimize(name, lambda X: sphere(X, CENTRE), BOX3, budget, seed)
        on_rastrigin = optimizers.minimize(name, lambda X: rastrigin(X, CENTRE), BOX3, budget, seed)
        assert on_sphere.best_cost < sphere_threshold, (seed, on_sphere.best_cost)
        assert on_rastrigin.best_cost < rastrigin_threshold, (seed, on_rastrigin.best_cost)
        assert on_sphere.evaluations <= budget and on_rastrigin.evaluations <= budget


@pytest.mark.parametrize("name", NAMES)
def test_no_worker_threads_left_behind(name):
    before = threading.active_count()
    optimizers.minimize(name, lambda X: sphere(X, CENTRE), BOX3, small_budget(name, 120), seed=0)
    assert threading.active_count() <= before


def test_builtin_tuner_modules_come_from_the_entry_point_group():
    from optimizers.registry import tuner_modules

    assert {"optimizers.afsa", "baselines"} <= set(tuner_modules())


@pytest.mark.parametrize("name, package", [("cmaes", "cma"), ("tpe", "optuna")])
def test_missing_tuner_library_is_named_when_the_tuner_is_built(name, package, monkeypatch):
    monkeypatch.setitem(sys.modules, package, None)  # makes `import package` raise ImportError
    assert name in optimizers.available(), "registering does not need the library"
    with pytest.raises(ImportError, match=f"pip install {package}"):
        make(name, bounds=BOX3, seed=0, budget=10)


def test_setting_names_lists_a_tuners_keyword_settings_and_names_an_unknown_tuner():
    from optimizers.registry import setting_names

    assert {"sigma0", "popsize", "x0"} <= set(setting_names("cmaes"))
    assert "x0" not in setting_names("random")
    with pytest.raises(ValueError, match="unknown tuner 'nope'"):
        setting_names("nope")


def test_factory_gives_the_registered_tuner_or_none():
    from optimizers.registry import factory

    tuner = make("cmaes", bounds=BOX3, seed=0, budget=10)
    assert isinstance(tuner, factory("cmaes"))
    assert factory("nope") is None
