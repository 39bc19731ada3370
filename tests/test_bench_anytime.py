"""Anytime runs: one run to a plan's largest budget answers the smaller budgets from a tuner's
``anytime_from`` on, bit for bit as runs of their own would (`fj_gym.bench.plans.tuner_runs`)."""
import numpy as np
import pytest

import optimizers
from fj_gym.bench import plans, runner
from fj_gym.bench.storage import read_runs

#: fields that describe the run rather than the incumbent at a budget, or measure the machine
RUN_FIELDS = {"anytime_run", "stop", "failed_evaluations", "tuner_wall_s", "validate_wall_s", "evaluate_wall_s",
              "wall_s", "cpu_s", "episodes", "validation_evaluations", "reported_points"}


#: cheaper settings that leave the tuner's use of the budget as it is (bo-gp's initial design)
CHEAP = {"bo-gp": {"num_restarts": 1, "raw_samples": 16, "mc_samples": 16}}


def _declared():
    return [name for name in plans.available_tuners() if plans.anytime_from(name, 3) is not None]


def _incumbent_fields(row, reported=()):
    """The row less the run's own fields and the points a tuner reports at the end of its run."""
    return {key: value for key, value in row.items()
            if key not in RUN_FIELDS and not any(key.startswith(f"{name}_") for name in reported)}


@pytest.mark.parametrize("name", _declared())
def test_an_anytime_run_passes_through_the_run_at_a_smaller_budget(name):
    small = max(plans.anytime_from(name, 3), plans.min_budget(name, 3), 10)
    settings = CHEAP.get(name, {})
    anytime = runner.Cell("toy", "tuner", name, "toy", 3, small + 4, settings, reported_budgets=(small, small + 4),
                          checkpoints=(small, small + 4))
    alone = runner.Cell("toy", "tuner", name, "toy", 3, small, settings, checkpoints=(small,))
    source = runner.provenance()
    early, _ = runner.run_cell_rows(anytime, source)
    own = runner.run_cell(alone, source)
    assert early["error"] is None and own["error"] is None
    assert early["budget"] == own["budget"] == small and early["anytime_run"] == small + 4
    reported = own.get("reported_points") or []
    assert _incumbent_fields(early, reported) == _incumbent_fields(own, reported)


def test_below_anytime_from_the_budget_changes_the_run():
    """The check above can fail: DE's population follows the budget below its anytime_from."""
    free = plans.anytime_from("de", 3)
    small = plans.min_budget("de", 3)
    assert small < free
    source = runner.provenance()
    early, _ = runner.run_cell_rows(runner.Cell("toy", "tuner", "de", "toy", 3, 2 * small,
                                                reported_budgets=(small, 2 * small)), source)
    own = runner.run_cell(runner.Cell("toy", "tuner", "de", "toy", 3, small), source)
    assert early["improvements"] != own["improvements"]


def test_tuner_runs_split_horizon_budgets_from_the_anytime_run():
    free = plans.anytime_from("cmaes", 3)
    runs = plans.tuner_runs([free - 10, free, 2 * free], "cmaes", 3)
    assert [(r.budget, r.reported, r.checkpoints) for r in runs] == [
        (free - 10, (free - 10,), (free - 10,)), (2 * free, (free, 2 * free), (free, 2 * free))]
    assert [r.budget for r in plans.tuner_runs([25, 50], "ngopt", 3)] == [25, 50]  # a horizon tuner
    single = plans.tuner_runs([200], "random", 3)
    assert single[0].checkpoints == tuple(plans.checkpoints(200))  # one budget: its anytime curve


def test_a_plan_of_several_budgets_gives_each_listed_row_once_and_resumes(tmp_path):
    plan = plans.Plan("t", "t", scenarios=("toy",), seeds=(0,), budgets=(12, 24), tuners=("random", "pso"),
                      references=())
    cells = runner.plan_cells(plan)
    assert [(c.tuner, c.budget, c.reports) for c in cells] == [("random", 24, (12, 24)), ("pso", 12, (12,)),
                                                                ("pso", 24, (24,))]
    summary = runner.run_plan(cells, tmp_path, workers=1, progress=False)
    rows = read_runs(tmp_path / "runs.jsonl")
    assert summary.finished == 3
    assert sorted((r["tuner"], r["budget"]) for r in rows) == [("pso", 12), ("pso", 24), ("random", 12),
                                                               ("random", 24)]
    again = runner.run_plan(cells, tmp_path, workers=1, progress=False)
    assert again.already_done == 3 and again.finished == 0
    early = next(r for r in rows if r["tuner"] == "random" and r["budget"] == 12)
    assert early["evaluations"] == 12 and early["anytime_run"] == 24 and early["cpu_s"] >= 0
    assert all(pair[0] <= 12 for pair in early["improvements"])


def test_the_paper_afsa_runs_at_its_own_budgets_in_the_paper_plan():
    plan = plans.PLANS["paper"]
    cells = [c for c in runner.plan_cells(plan, seeds=[0]) if c.tuner == "afsa"]
    assert [c.budget for c in cells] == list(plan.tuner_budgets["afsa"])
    assert min(plan.tuner_budgets["afsa"]) >= plans.min_budget("afsa", 3)


def test_the_last_row_of_an_anytime_run_costs_what_a_run_of_its_own_would():
    anytime = runner.Cell("toy", "tuner", "random", "toy", 3, 40, reported_budgets=(10, 20, 40),
                          checkpoints=(10, 20, 40))
    rows = runner.run_cell_rows(anytime, runner.provenance())
    last = rows[-1]
    assert last["error"] is None and len({tuple(r["best_gains"]) for r in rows}) > 1  # several points validated
    assert last["validation_evaluations"] == last["val_n_draws"]  # its own incumbent only
    assert last["run_cpu_s"] >= last["cpu_s"] > 0 and last["run_wall_s"] >= last["wall_s"] > 0
    assert all("run_cpu_s" not in row for row in rows[:-1])
