"""Harness overhead of fj-bench: wall time it adds over the evaluations it runs.

Runs a small plan on `toy-slow` (the analytic toy with 0.02 s of sleep per
charged evaluation and per validated point, a stand-in for the simulator)
through `fj_gym.bench.runner.run_plan` with one process worker, at two
budgets, and compares the plan's wall time with the time spent inside
``problem.evaluate`` and ``problem.validate`` (summed from the rows):

    overhead = (plan wall - sum(evaluate + validate wall)) / sum(evaluate + validate wall)

The two budgets separate a fixed cost per plan and per cell (pool start,
worker imports, problem and tuner construction, JSON append + fsync) from a
cost per evaluation (tuner ask/tell, adapter bookkeeping); the fit is then
extrapolated to the real problem's measured costs (`plans.EVALUATION_WALL_S`,
`plans.VALIDATION_DRAW_WALL_S`). With
``--problem-construction`` it also times one `fj_gym.TuningProblem`
construction on `paper` (no simulation), a per-cell cost the toy lacks.

    python scripts/bench_overhead.py [--seeds 3] [--problem-construction]
"""
from __future__ import annotations

import argparse
import tempfile
import time

import numpy as np

from fj_gym.bench import plans, runner
from fj_gym.bench.storage import RUNS_FILE, read_runs

SECONDS_PER_EVALUATION_REAL = plans.EVALUATION_WALL_S  # K = 8 training draws, one of two workers


def measure(budget: int, seeds: int, tuners) -> dict:
    plan = plans.Plan("overhead", "", scenarios=("toy-slow",), seeds=tuple(range(seeds)), budgets=(budget,),
                      tuners=tuple(tuners), references=())
    cells = runner.plan_cells(plan)
    with tempfile.TemporaryDirectory() as folder:
        started = time.perf_counter()
        runner.run_plan(cells, folder, workers=1, progress=False)
        wall = time.perf_counter() - started
        rows = read_runs(f"{folder}/{RUNS_FILE}")
    inside = sum(r["evaluate_wall_s"] + r["validate_wall_s"] for r in rows)
    return {"budget": budget, "cells": len(rows), "evaluations": sum(r["evaluations"] for r in rows),
            "wall_s": wall, "inside_s": inside, "overhead_s": wall - inside, "fraction": (wall - inside) / inside}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--tuners", default="random,cmaes")
    parser.add_argument("--problem-construction", action="store_true")
    args = parser.parse_args()
    tuners = args.tuners.split(",")
    results = [measure(budget, seeds, tuners) for budget, seeds in ((50, args.seeds), (200, args.seeds),
                                                                     (50, 2 * args.seeds))]
    for r in results:
        print(f"budget {r['budget']:4d}: {r['cells']} cells, {r['evaluations']} evaluations, plan wall {r['wall_s']:.2f} s, "
              f"inside evaluate/validate {r['inside_s']:.2f} s, overhead {r['overhead_s']:.2f} s "
              f"= {100 * r['fraction']:.1f}%")
    # overhead = per_plan + per_cell * cells + per_evaluation * evaluations, three runs, three unknowns.
    design = np.array([[1.0, r["cells"], r["evaluations"]] for r in results])
    per_plan, per_cell, per_evaluation = np.linalg.solve(design, [r["overhead_s"] for r in results])
    # A negative coefficient is below the timing noise of a shared machine: count it as zero.
    per_cell, per_evaluation = max(per_cell, 0.0), max(per_evaluation, 0.0)
    print(f"fit: {per_plan:.2f} s per plan (pool start, worker imports) + {per_cell:.3f} s per cell "
          f"+ {1e3 * per_evaluation:.3f} ms per evaluation")
    construction = 0.0
    if args.problem_construction:
        from fj_gym import TuningProblem

        started = time.perf_counter()
        TuningProblem({"scenario": "paper"}, budget=10, seed=0).close()
        construction = time.perf_counter() - started
        print(f"TuningProblem construction on paper: {construction:.2f} s per cell")
    for name in ("quick", "paper"):
        plan = plans.PLANS[name]
        budget, cells = plan.budgets[0], len(plan.tuner_names()) * len(plan.seeds)
        evaluations = cells * budget
        point_s = (plan.validation_size or plans.DEFAULT_VALIDATION_SIZE) * plans.VALIDATION_DRAW_WALL_S
        inside = SECONDS_PER_EVALUATION_REAL * evaluations + point_s * cells * len(plans.checkpoints(budget))
        added = per_plan + (per_cell + construction) * cells + per_evaluation * evaluations
        print(f"extrapolated to plan {name} ({cells} cells at budget {budget}, {SECONDS_PER_EVALUATION_REAL} s per "
              f"evaluation, {point_s:.1f} s per validated point): "
              f"{added:.1f} s over {inside:.0f} s = {100 * added / inside:.2f}%")


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
