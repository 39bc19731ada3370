"""Tuner settings follow the budget (optimizers.budget, fj_gym.bench.plans.min_budget): at every
budget a plan lists, every listed tuner completes MIN_GENERATIONS generations on the cheap toy
problem, and ppo-tuner makes its first PPO update by budget / 4 evaluations."""
from __future__ import annotations

import numpy as np
import pytest

import optimizers
from fj_gym.bench import plans, runner
from fj_gym.bench.problem_adapter import UnitBoxProblem
from fj_gym.bench.toy import ToyProblem
from optimizers.budget import MIN_GENERATIONS, budget_size

#: tuners whose every ask() is one whole generation (population tuners) or one iteration; random
#: search's and TPE's iterations are single points (random's batch only groups them)
ONE_GENERATION_PER_ASK = ("pso", "cmaes", "de", "nelder-mead")
POINT_TUNERS = ("random", "tpe")
#: TPE's trials grow slowly past a few hundred (optuna); its rule is checked on its settings there
SLOW_ABOVE = {"tpe": 100}


def listed_cells():
    """(tuner, dim, budget) of every registered plan of every registered tuner, as plan_cells lists
    them (a plan that names its tuners, such as the tests' `toy`, gets them as asked)."""
    cells = set()
    for plan in plans.PLANS.values():
        if plan.tuners is not None:
            continue
        for cell in runner.plan_cells(plan):
            if cell.kind == "tuner" and cell.tuner in (*ONE_GENERATION_PER_ASK, *POINT_TUNERS, "afsa",
                                                       "afsa-adaptive"):
                cells.add((cell.tuner, plans.scenario_dim(cell.scenario), cell.budget))
    return sorted(cells)


def run_on_toy(name, dim, budget, **settings):
    problem = ToyProblem(budget, 0, per_joint=dim == 18)
    unit_problem = UnitBoxProblem(problem, native=name in plans.NATIVE_COORDINATE_TUNERS)
    tuner = optimizers.make(name, bounds=unit_problem.bounds, seed=0, budget=budget, **settings)
    asks = []
    ask = tuner.ask

    def counting_ask(*args, **kwargs):
        points = ask(*args, **kwargs)
        if len(points):
            asks.append(len(points))
        return points

    tuner.ask = counting_ask
    optimizers.minimize_problem(tuner, unit_problem)
    return tuner, asks, problem.evaluations


def test_budget_size_rule():
    assert budget_size(13, None, 2) == 13 and budget_size(13, 1000, 2) == 13
    assert budget_size(13, 25, 2) == 5 and budget_size(13, 4, 2) == 2
    assert budget_size(5, 100, 2, evaluations_per_member=5) == 4


@pytest.mark.parametrize("tuner, dim, budget", listed_cells())
def test_every_listed_tuner_completes_five_generations_within_its_budget(tuner, dim, budget):
    assert budget >= plans.min_budget(tuner, dim)
    if budget > SLOW_ABOVE.get(tuner, np.inf):
        made = optimizers.make(tuner, bounds=np.array([[0.0, 1.0]] * dim), seed=0, budget=budget)
        assert made.study.sampler._n_startup_trials <= budget / MIN_GENERATIONS
        return
    made, asks, evaluations = run_on_toy(tuner, dim, budget)
    assert evaluations == budget
    if tuner == "afsa":  # the paper's 50 fish, kept: listed where the school is evaluated and swims
        assert made.n_fish == plans.PAPER_AFSA_FISH and made.generation >= 1
    elif tuner == "afsa-adaptive":
        assert made.generation - 1 >= MIN_GENERATIONS  # generations finished (the last one may be cut)
    elif tuner == "tpe":
        assert made.study.sampler._n_startup_trials <= budget / MIN_GENERATIONS
    elif tuner == "random":
        assert evaluations >= MIN_GENERATIONS  # one point an iteration
    else:
        assert len(asks) >= MIN_GENERATIONS


def test_a_tuner_below_its_min_budget_is_left_out_and_the_plan_says_so():
    plan = plans.Plan("t", "", scenarios=("toy",), seeds=(0,), budgets=(25, 250))
    left_out = plans.unlisted(plan)
    assert ("afsa", "toy", 25) in left_out and ("afsa", "toy", 250) not in left_out
    assert ("afsa-adaptive", "toy", 25) in left_out and ("pso", "toy", 25) not in left_out
    tuners_at = {(c.tuner, c.budget) for c in runner.plan_cells(plan) if c.kind == "tuner"}
    assert ("afsa", 25) not in tuners_at and ("afsa", 250) in tuners_at and ("pso", 25) in tuners_at
    # a plan or a --tuners list that names a tuner gets a row at every budget, as asked (afsa: one anytime run)
    assert ("afsa", 25) in {(c.tuner, b) for c in runner.plan_cells(plan, tuners=["afsa"]) for b in c.reports}
    # and below the rule's reach, a tuner run without a plan still takes its smallest population
    made, _, _ = run_on_toy("pso", 3, 8)
    assert made.swarm_size == 2


@pytest.mark.rl
@pytest.mark.parametrize("budget", sorted({c.budget for p in plans.PLANS.values()
                                           for c in runner.plan_cells(p) if c.tuner == "ppo-tuner"}))
def test_ppo_tuner_updates_by_a_quarter_of_every_listed_budget(budget):
    pytest.importorskip("stable_baselines3")
    updates_at = []
    made = optimizers.make("ppo-tuner", bounds=np.array([[0.0, 1.0]] * 3), seed=0, budget=budget)
    train = made.model.train

    def counting_train():
        updates_at.append(made.asked)
        train()

    made.model.train = counting_train
    problem = ToyProblem(budget, 0)
    optimizers.minimize_problem(made, UnitBoxProblem(problem))
    assert updates_at and updates_at[0] <= budget / 4
    assert made.model._n_updates >= 1


def test_the_report_names_the_tuners_a_plan_leaves_out():
    from fj_gym.bench.report import _unlisted_lines

    rows = [{"plan": "quick", "scenario": "paper", "kind": "tuner", "tuner": "pso", "budget": 10}]
    text = " ".join(_unlisted_lines(rows, "paper", 10))
    for tuner in ("afsa", "afsa-adaptive", "de", "nelder-mead"):
        assert f"{tuner} (from {plans.min_budget(tuner, 3)})" in text
    assert "pso" not in text and _unlisted_lines(rows, "paper", 1000) == []
