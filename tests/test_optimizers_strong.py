"""The strong tuners beside the paper's: `bo-gp` (BoTorch) and `ngopt` (Nevergrad), the `strong` extra.

The registry tests (tests/test_optimizers_registry.py) run both through bounds, budget,
seeding, failures and quality like every tuner; here: the budget rules, the noise-aware
recommendation, determinism of everything a run reports, bad settings, and a bench cell.
"""

import sys
import threading

import numpy as np
import pytest

import optimizers
from optimizers import FunctionProblem, make, minimize_problem

pytest.importorskip("botorch", reason="the strong extra: pip install botorch nevergrad")
pytest.importorskip("nevergrad", reason="the strong extra: pip install botorch nevergrad")

from baselines.bo_gp import initial_design_size  # noqa: E402
from fj_gym.bench.toy import ToyProblem  # noqa: E402

STRONG = ("bo-gp", "ngopt")
BUDGET = 10  # small: a BoTorch iteration takes a few tenths of a second here


def _run_on_toy(name, seed, budget=BUDGET, **settings):
    problem = ToyProblem(budget, seed)
    tuner = make(name, bounds=problem.bounds, seed=seed, budget=budget, **settings)
    return tuner, problem, minimize_problem(tuner, problem)


def test_both_are_registered_through_the_entry_points():
    from optimizers.registry import tuner_modules

    assert {"baselines.bo_gp", "baselines.ngopt"} <= set(tuner_modules())
    assert set(STRONG) <= set(optimizers.available())


@pytest.mark.parametrize("dim, budget, expected", [(3, 25, 5), (3, 10, 2), (3, 200, 7), (18, 200, 37),
                                                   (18, 100, 20), (3, 1, 1), (3, None, 7)])
def test_bo_initial_design_follows_the_budget(dim, budget, expected):
    assert initial_design_size(dim, budget) == expected
    tuner = make("bo-gp", bounds=[[0.0, 1.0]] * dim, seed=0, budget=budget)
    assert tuner.n_initial == expected and len(tuner.ask()) == expected  # the design is the first batch


@pytest.mark.parametrize("name", STRONG)
def test_toy_run_stays_in_budget_and_improves_on_its_start(name):
    tuner, problem, result = _run_on_toy(name, seed=0)
    assert result.evaluations == problem.evaluations == BUDGET and result.stop == {"budget": BUDGET}
    start = 4 if name == "ngopt" else tuner.n_initial  # the Sobol design; NGOpt's first points
    best_at_start = dict(result.history)[start]
    assert result.best_cost < best_at_start, (best_at_start, result.best_cost)


@pytest.mark.parametrize("name", STRONG)
def test_a_seed_gives_the_same_reported_points(name):
    """test_optimizers_registry.py::test_seedable checks the history and best_x; here the recommendation."""
    def recommended(seed):
        tuner, _, _ = _run_on_toy(name, seed, budget=8)
        return tuner.reported_points()["recommended"]

    np.testing.assert_array_equal(recommended(3), recommended(3))


def test_bo_leaves_torch_random_state_and_threads_as_they_were():
    import torch

    threads = torch.get_num_threads()
    torch.manual_seed(123)
    expected = torch.rand(3)
    torch.manual_seed(123)
    _run_on_toy("bo-gp", seed=0, budget=8)
    assert torch.equal(torch.rand(3), expected)
    assert torch.get_num_threads() == threads


def test_bo_recommends_by_posterior_mean_not_the_lucky_observation():
    """A smooth 1-D cost with a little noise, and one far point told a lucky, much lower cost:
    the best observation is that point; the GP (inferred noise) recommends a point near the optimum."""
    tuner = make("bo-gp", bounds=[[0.0, 1.0]], seed=0, budget=40, n_initial=24)
    X = tuner.ask()
    noise = np.random.default_rng(0).normal(0.0, 0.01, len(X))
    costs = (X[:, 0] - 0.3) ** 2 + noise
    lucky = int(np.argmin(np.abs(X[:, 0] - 0.9)))
    costs[lucky] = costs.min() - 0.1
    tuner.tell(X, costs)
    assert tuner.result.best_x[0] == X[lucky, 0]
    recommended = tuner.reported_points()["recommended"]
    assert any(np.array_equal(recommended, x) for x in X), "the recommendation is an evaluated point"
    assert abs(recommended[0] - 0.3) < 0.1, recommended


def test_ngopt_reports_its_pick_and_leaves_no_thread_behind():
    before = threading.active_count()
    tuner, _, _ = _run_on_toy("ngopt", seed=0)
    assert tuner.selected == "Cobyla"  # NGOpt's choice at budget 10 in 3-D (nevergrad 1.0)
    assert threading.active_count() <= before
    low, high = tuner.bounds.T
    assert np.all((tuner.reported_points()["recommended"] >= low) & (tuner.reported_points()["recommended"] <= high))


def test_ngopt_meta_model_runs_under_this_numpy():
    """NGOpt's pick from budget 200 in 3-D calls nevergrad's meta-model (see baselines.ngopt)."""
    tuner = make("ngopt", bounds=[[-5.0, 5.0]] * 3, seed=0, budget=200)
    assert "MetaModel" in tuner.selected
    result = minimize_problem(tuner, FunctionProblem(lambda X: np.sum((X - 1.0) ** 2, axis=1), tuner.bounds, 200))
    assert result.evaluations == 200 and result.best_cost < 1e-6


@pytest.mark.parametrize(
    "name, settings, message",
    [
        ("bo-gp", dict(batch_size=0), r"batch_size must be an integer >= 1, got 0"),
        ("bo-gp", dict(n_initial=0), r"n_initial must be an integer >= 1, got 0"),
        ("bo-gp", dict(num_restarts=0), r"num_restarts must be an integer >= 1, got 0"),
        ("bo-gp", dict(raw_samples=-3), r"raw_samples must be an integer >= 1, got -3"),
        ("bo-gp", dict(mc_samples=2.5), r"mc_samples must be an integer >= 1, got 2.5"),
        ("bo-gp", dict(cost_transform="log"), r"cost_transform must be one of \['bilog', 'none'\], got 'log'"),
        ("ngopt", dict(batch_size=0), r"batch_size must be an integer >= 1, got 0"),
        ("ngopt", dict(budget=None), r"budget must be a positive integer for 'ngopt'.*got None"),
    ],
)
def test_bad_settings_name_the_setting(name, settings, message):
    settings = {"budget": 10, **settings}
    with pytest.raises(ValueError, match=message):
        make(name, bounds=[[0.0, 1.0]] * 2, seed=0, **settings)


def test_unknown_setting_is_a_type_error():
    with pytest.raises(TypeError):
        make("bo-gp", bounds=[[0.0, 1.0]], seed=0, budget=5, acquisition="ucb")


@pytest.mark.parametrize("name, package", [("bo-gp", "botorch"), ("ngopt", "nevergrad")])
def test_missing_library_is_named_when_the_tuner_is_built(name, package, monkeypatch):
    monkeypatch.setitem(sys.modules, package, None)  # makes `import package` raise ImportError
    assert name in optimizers.available(), "registering does not need the library"
    with pytest.raises(ImportError, match=f"the {name!r} tuner needs the package {package!r}: pip install {package}"):
        make(name, bounds=[[0.0, 1.0]], seed=0, budget=10)


@pytest.mark.parametrize("name", STRONG)
def test_fj_bench_cell_validates_the_recommendation_beside_the_incumbent(name):
    from fj_gym.bench import plans, runner

    row = runner.run_cell(runner.Cell("toy", "tuner", name, "toy", 0, BUDGET), runner.provenance())
    assert row["error"] is None and row["evaluations"] == BUDGET
    assert row["reported_points"] == ["recommended"]
    problem = plans.PROBLEM_FACTORIES["toy"].make_problem(BUDGET, 0)
    validation = problem.validate(np.array([row["recommended_gains"]]))
    assert row["recommended_val_cost"] == float(validation.mean[0])
    assert row["recommended_val_se"] == float(validation.se[0])
