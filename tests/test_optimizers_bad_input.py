"""Bad input fails fast with a ValueError that names the setting and the condition.

Every check goes through both doors a caller has: ``optimizers.minimize``
(problem, then tuner) and the tuner constructor (``optimizers.make``), and
through ``FunctionProblem`` alone where it applies. No objective is ever
called when the input is bad.
"""

import numpy as np
import pytest

import optimizers
from optimizers import FunctionProblem
from optimizers.benchmarks import sphere

NAMES = optimizers.available()
BOX2 = [[-1.0, 1.0], [-2.0, 2.0]]

#: the population setting of each tuner that has one, its smallest valid value,
#: and bad values. DE's popsize is scipy's multiplier (population max(5, popsize * d)),
#: so its smallest valid value is 1.
POPULATIONS = {
    "afsa": ("n_fish", 2, [1, 0, -5]),
    "pso": ("swarm_size", 2, [1, 0, -5]),
    "cmaes": ("popsize", 2, [1, 0, -5]),
    "de": ("popsize", 1, [0, -5]),
}


class NeverCalled:
    def __init__(self):
        self.calls = 0

    def __call__(self, X):
        self.calls += 1
        return sphere(X)


def both_doors(name, message, *, bounds=BOX2, budget=10, **settings):
    """Assert ValueError matching ``message`` from minimize and from make; nothing evaluated.

    Without tuner settings, FunctionProblem (minimize's first step) is checked on its own too.
    """
    objective = NeverCalled()
    if not settings:
        with pytest.raises(ValueError, match=message):
            FunctionProblem(objective, bounds, budget)
    with pytest.raises(ValueError, match=message):
        optimizers.minimize(name, objective, bounds, budget, seed=0, **settings)
    with pytest.raises(ValueError, match=message):
        optimizers.make(name, bounds=bounds, seed=0, budget=budget, **settings)
    assert objective.calls == 0


def test_every_tuner_with_a_population_is_listed():
    assert set(POPULATIONS) <= set(NAMES)
    assert {"afsa", "pso", "de", "cmaes"} <= set(POPULATIONS)


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("budget", [0, -1, -100, 2.5, True, "10"])
def test_budget_must_be_a_positive_integer(name, budget):
    both_doors(name, r"budget must be a positive integer, got", budget=budget)


def test_budget_none_is_refused_by_minimize_but_allowed_for_a_bare_tuner():
    with pytest.raises(ValueError, match=r"budget must be a positive integer, got None"):
        optimizers.minimize("random", sphere, BOX2, None, seed=0)
    optimizers.make("random", bounds=BOX2, seed=0, budget=None).close()


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize(
    "bounds, rows",
    [
        ([[1.0, -1.0]], r"\[0\]"),                    # inverted
        ([[0.5, 0.5]], r"\[0\]"),                     # zero width
        ([[-1.0, 1.0], [3.0, 2.0]], r"\[1\]"),        # second row inverted
        ([[-1.0, 1.0], [2.0, 2.0], [5.0, -5.0]], r"\[1, 2\]"),
    ],
)
def test_inverted_or_empty_bounds(name, bounds, rows):
    both_doors(name, rf"bounds must satisfy lower < upper in every row; rows {rows} do not", bounds=bounds)


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize(
    "bounds, rows",
    [
        ([[np.nan, 1.0]], r"\[0\]"),
        ([[-1.0, 1.0], [0.0, np.nan]], r"\[1\]"),
        ([[-np.inf, 1.0]], r"\[0\]"),
        ([[-1.0, 1.0], [0.0, np.inf]], r"\[1\]"),
    ],
)
def test_nan_or_infinite_bounds(name, bounds, rows):
    both_doors(name, rf"bounds must be finite \(no NaN or inf\); rows {rows} are not", bounds=bounds)


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("bounds", [[0.0, 1.0], [[0.0, 1.0, 2.0]], np.zeros((0, 2))])
def test_bounds_of_the_wrong_shape(name, bounds):
    both_doors(name, r"bounds must have shape \(d, 2\) with d >= 1", bounds=bounds)


@pytest.mark.parametrize(
    "name, setting, value, minimum",
    [(name, setting, value, minimum) for name, (setting, minimum, values) in POPULATIONS.items()
     for value in values],
)
def test_population_below_the_minimum(name, setting, value, minimum):
    both_doors(name, rf"{setting} must be an integer >= {minimum}, got {value}", **{setting: value})


@pytest.mark.parametrize("name", sorted(POPULATIONS))
def test_smallest_population_is_accepted(name):
    setting, minimum, _ = POPULATIONS[name]
    result = optimizers.minimize(name, sphere, BOX2, 30, seed=0, **{setting: minimum})
    assert result.evaluations <= 30 and np.isfinite(result.best_cost)


@pytest.mark.parametrize("setting", ["visual", "step"])
@pytest.mark.parametrize("value", [0.0, -1.0, np.nan, np.inf])
def test_afsa_visual_and_step_must_be_positive(setting, value):
    both_doors("afsa", rf"{setting} must be a positive finite number, got", **{setting: value})


@pytest.mark.parametrize("name, setting", [("random", "batch_size"), ("tpe", "batch_size")])
def test_batch_size_below_one(name, setting):
    both_doors(name, rf"{setting} must be an integer >= 1, got 0", **{setting: 0})


@pytest.mark.parametrize(
    "settings, message",
    [
        (dict(strategy="best3bin"), r"strategy must be one of"),
        (dict(init="grid"), r"init must be one of"),
        (dict(mutation=2.0), r"mutation must lie in \[0, 2\)"),
        (dict(mutation=(0.5, 2.5)), r"mutation must lie in \[0, 2\)"),
        (dict(mutation=(1.0, 0.5)), r"mutation range must satisfy min < max"),
        (dict(mutation=(0.1, 0.2, 0.3)), r"mutation must be a number or a \(min, max\) pair"),
        (dict(recombination=1.5), r"recombination must lie in \[0, 1\]"),
        (dict(tol=-0.1), r"tol must lie in"),
    ],
)
def test_de_settings_are_checked_at_construction(settings, message):
    # scipy would only raise in its worker thread, at the first ask(); here it is the constructor.
    both_doors("de", message, **settings)


@pytest.mark.parametrize(
    "name, settings, message",
    [
        ("cmaes", dict(sigma0=0.0), r"sigma0 must be a positive finite number"),
        ("cmaes", dict(x0=[0.0, 99.0]), r"x0 must be one point of the box"),
        ("cmaes", dict(x0=[0.0, 0.0, 0.0]), r"x0 must be one point of the box"),
        ("pso", dict(inertia=-0.5), r"inertia must be a positive finite number"),
        ("pso", dict(max_velocity=0.0), r"max_velocity must be a positive finite number"),
        ("nelder-mead", dict(initial_step=0.0), r"initial_step must be a positive finite number"),
        ("nelder-mead", dict(xatol=-1.0), r"xatol must be a positive finite number"),
    ],
)
def test_other_step_sizes_must_be_positive(name, settings, message):
    both_doors(name, message, **settings)


@pytest.mark.parametrize("seed", [-1, 1.5, None, True])
def test_seed_must_be_a_non_negative_integer(seed):
    with pytest.raises(ValueError, match=r"seed must be a non-negative integer"):
        optimizers.minimize("random", sphere, BOX2, 10, seed=seed)
