"""FunctionProblem counting and caching, the run loop, and the ask/tell handshake."""

import numpy as np
import pytest

import optimizers
from optimizers import AskTellTuner, BudgetExceededError, FunctionProblem, minimize_problem
from optimizers.benchmarks import sphere

from conftest import CountingOnlyProblem

BOX = [[-1.0, 1.0], [-2.0, 2.0]]


class CountingObjective:
    """sphere, remembering every row it was called with."""

    def __init__(self):
        self.rows = []

    def __call__(self, X):
        self.rows.extend(map(tuple, X))
        return sphere(X)


class FixedBatchTuner(AskTellTuner):
    """Asks the same-sized batch of fresh random points forever."""

    def __init__(self, bounds, seed, budget=None, batch=7):
        super().__init__(bounds, seed, budget)
        self.batch = batch
        self.told_batches = []

    def _ask(self):
        return self.lower + self.rng.random((self.batch, self.dim)) * self.width

    def _tell(self, X, costs):
        self.told_batches.append(len(X))


# ------------------------------------------------------------ FunctionProblem
def test_counts_every_new_point_once_and_caches_repeats():
    objective = CountingObjective()
    problem = FunctionProblem(objective, BOX, budget=10)
    X = np.array([[0.1, 0.2], [0.3, 0.4], [0.1, 0.2]])  # a duplicate inside the batch
    costs, infos = problem.evaluate(X)
    assert problem.evaluations == 2
    assert [info["cached"] for info in infos] == [False, False, True]
    assert costs[0] == costs[2] == pytest.approx(0.05)
    costs_again, infos_again = problem.evaluate(X[:2])
    assert problem.evaluations == 2, "a cache hit costs no budget"
    assert all(info["cached"] for info in infos_again)
    np.testing.assert_array_equal(costs_again, costs[:2])
    assert len(objective.rows) == 2
    assert problem.history == [(1, pytest.approx(0.05)), (2, pytest.approx(0.05))]


def test_budget_exceeded_raises_before_evaluating_anything():
    objective = CountingObjective()
    problem = FunctionProblem(objective, BOX, budget=3)
    problem.evaluate([[0.0, 0.0], [0.5, 0.5]])
    with pytest.raises(BudgetExceededError, match="needs 2 new evaluations but only 1 of the budget 3"):
        problem.evaluate([[0.1, 0.1], [0.2, 0.2]])
    assert problem.evaluations == 2 and len(objective.rows) == 2
    # cached points are still free once the budget is spent
    problem.evaluate([[0.3, 0.3]])
    costs, infos = problem.evaluate([[0.0, 0.0], [0.3, 0.3]])
    assert problem.evaluations == 3 and all(info["cached"] for info in infos)


def test_candidate_whose_objective_raises_is_a_failed_evaluation():
    def objective(X):
        if np.any(X[:, 0] > 0.5):
            raise ValueError("unstable gains")
        return sphere(X)

    problem = FunctionProblem(objective, BOX, budget=10)
    costs, infos = problem.evaluate([[0.1, 0.0], [0.9, 0.0], [0.2, 0.0]])
    assert problem.evaluations == 3, "each candidate is charged once, retries included"
    assert problem.failed_evaluations == 1
    assert costs[1] == np.inf and infos[1]["failed"] and "unstable gains" in infos[1]["error"]
    assert costs[0] == pytest.approx(0.01) and not infos[0]["failed"]
    assert problem.best_cost == pytest.approx(0.01)


def test_nan_cost_is_stored_as_inf():
    problem = FunctionProblem(lambda X: np.full(len(X), np.nan), BOX, budget=5)
    costs, _ = problem.evaluate([[0.0, 0.0]])
    assert costs[0] == np.inf


def test_points_outside_the_box_are_rejected():
    problem = FunctionProblem(sphere, BOX, budget=5)
    with pytest.raises(ValueError):
        problem.evaluate([[1.5, 0.0]])
    assert problem.evaluations == 0


# Bad budgets and bounds: tests/test_optimizers_bad_input.py (every tuner, every door).


# ------------------------------------------------------------------- run loop
def test_loop_truncates_last_batch_to_the_budget():
    problem = FunctionProblem(sphere, BOX, budget=10)
    tuner = FixedBatchTuner(BOX, seed=0, batch=7)
    result = minimize_problem(tuner, problem)
    assert result.evaluations == problem.evaluations == 10
    assert tuner.told_batches == [7], "the truncated batch is recorded but not handed to the algorithm"
    assert tuner.result.evaluations == 10
    assert result.stop == {"budget": 10}
    assert [e for e, _ in result.history] == list(range(1, 11))
    best_so_far = [c for _, c in result.history]
    assert best_so_far == sorted(best_so_far, reverse=True)
    assert result.best_cost == pytest.approx(min(problem.history, key=lambda h: h[1])[1])
    assert result.wall_s >= 0.0


def test_loop_stops_a_tuner_that_only_repeats_known_points():
    class Repeater(FixedBatchTuner):
        def _ask(self):
            return np.zeros((3, self.dim))

    result = minimize_problem(Repeater(BOX, seed=0), FunctionProblem(sphere, BOX, budget=50))
    assert result.evaluations == 1
    assert "stalled" in result.stop


def test_unknown_tuner_and_unknown_setting():
    with pytest.raises(ValueError, match="unknown tuner"):
        optimizers.make("simulated-annealing", bounds=BOX, seed=0, budget=5)
    with pytest.raises(TypeError):
        optimizers.make("random", bounds=BOX, seed=0, budget=5, no_such_setting=1)


# ---------------------------------------------------------- ask/tell handshake
def test_handshake_rules_and_nan_as_inf():
    tuner = FixedBatchTuner(BOX, seed=1, batch=3)
    with pytest.raises(RuntimeError):
        tuner.tell(np.zeros((3, 2)), np.zeros(3))
    X = tuner.ask()
    with pytest.raises(RuntimeError):
        tuner.ask()
    with pytest.raises(ValueError):
        tuner.tell(X[::-1], np.zeros(3))
    tuner.tell(X, [np.nan, 2.0, np.nan])
    assert tuner.result.best_cost == 2.0
    np.testing.assert_array_equal(tuner.result.best_x, X[1])
    assert tuner.stop() == {}
    X = tuner.ask()
    tuner.tell(X[:1], [np.nan])  # truncated: recorded, algorithm not told
    assert tuner.stop() == {"truncated_batch": 4}
    assert tuner.ask().shape == (0, 2)


def test_stop_reports_budget_from_the_tuners_own_count():
    tuner = FixedBatchTuner(BOX, seed=1, budget=6, batch=3)
    for _ in range(2):
        X = tuner.ask()
        tuner.tell(X, sphere(X))
    assert tuner.stop() == {"budget": 6}


def test_loop_works_with_any_problem_exposing_the_protocol():
    problem = CountingOnlyProblem(BOX, budget=17, objective=sphere)
    result = minimize_problem(make_fixed(batch=5), problem)
    assert result.evaluations == problem.evaluations == 17
    assert [e for e, _ in result.history] == list(range(1, 18))
    assert result.stop == {"budget": 17}


def test_loop_rejects_a_tuner_built_for_other_bounds():
    with pytest.raises(ValueError, match="other bounds"):
        minimize_problem(FixedBatchTuner([[0.0, 1.0], [0.0, 1.0]], seed=0), FunctionProblem(sphere, BOX, 5))


def make_fixed(batch):
    return FixedBatchTuner(BOX, seed=0, batch=batch)
