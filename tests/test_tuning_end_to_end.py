"""AFSA with the paper's settings tunes the PID through TuningProblem and the vector env (issue 5,
reduced budget; the full run is scripts/afsa_paper.py → results/afsa_paper.md)."""
from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import fj_gym
from fj_gym.task.metrics import CostWeights
from optimizers.problem import BudgetExceededError
from optimizers.registry import available, make
from optimizers.run import minimize_problem

@pytest.mark.slow
def test_afsa_paper_settings_beat_no_pid_through_the_env():
    budget = 100
    # The paper's procedure: one scenario per evaluation (K = 1), then the held-out score.
    # 16 held-out draws resolve the margin asserted below (about 3 SE); 128 would only cost time
    problem = fj_gym.TuningProblem({"scenario": "short"}, budget=budget, seed=0, scenario_set=None,
                                   validation_size=16)
    tuner = make("afsa", bounds=problem.bounds, seed=0, budget=budget)  # 50 fish, visual 1, step 0.1
    result = minimize_problem(tuner, problem)
    untuned = CostWeights().untuned_cost()
    assert result.evaluations == problem.evaluations <= budget
    assert len(result.history) == result.evaluations
    assert np.all((result.best_x >= problem.bounds[:, 0]) & (result.best_x <= problem.bounds[:, 1]))
    assert result.best_cost < untuned
    held_out = problem.validate(result.best_x)
    assert problem.evaluations == result.evaluations  # validation is not charged
    assert held_out.mean[0] < untuned - 2 * held_out.se[0]  # beats untuned on unseen draws too
    # the best point's cost is what a fresh env says it is
    env = gym.make(fj_gym.ENV_ID, scenario="short")
    env.reset(seed=0)
    assert -env.step(result.best_x)[1] == result.best_cost


@pytest.mark.parametrize("name", available())
def test_every_tuner_respects_the_budget_counted_by_tuning_problem(name, tiny_scenario):
    budget = 12
    # one training draw per evaluation: the budget accounting is what is under test
    problem = fj_gym.TuningProblem({"scenario": tiny_scenario}, budget=budget, seed=0, train_size=1,
                                   validation_size=2)
    tuner = make(name, bounds=problem.bounds, seed=1, budget=budget)
    result = minimize_problem(tuner, problem)
    assert result.evaluations == problem.evaluations <= budget
    assert result.best_x is not None and np.isfinite(result.best_cost)
    assert np.all((result.best_x >= problem.bounds[:, 0]) & (result.best_x <= problem.bounds[:, 1]))
    with pytest.raises(BudgetExceededError):
        problem.evaluate(problem.bounds.mean(axis=1)[None] + np.arange(budget + 1)[:, None] * 1e-3)
