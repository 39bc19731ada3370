"""Which held-out "divergences" of an fj-bench run are step-control failures, not the controller's.

    python scripts/integrator_failures.py [--bench results/bench/paper] [--max-draws 13]

For every row of the bench's runs.jsonl whose incumbent hits the divergence penalty (J = 1000)
on at least one and at most `--max-draws` of its held-out draws (an isolated failure, not a
gain vector that diverges everywhere), reruns each such draw three ways: with today's default
step control (the report counts the draws where it still gives the 1000, and the steps its
failure path `rescue_step` finished), with two more halvings of the step allowed (`max_level`
6 → 8) and with 40 Newton iterations instead of 20. A draw that finishes under either is a
failure of the step control at its limits, not the controller's. Writes `--out` (default
results/integrator_failures.md). Nothing here changes a bench figure: the "mean with the
finished reruns" column is an estimate of what the row would score if those draws finished,
labelled as such.
"""
from __future__ import annotations

import argparse
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fj_gym.bench.runner import provenance  # noqa: E402
from fj_gym.bench.storage import read_runs  # noqa: E402
from fj_gym.envs.options import resolve_scenario  # noqa: E402
from fj_gym.sim.stepping import StepControl  # noqa: E402
from fj_gym.task.episode import evaluate  # noqa: E402
from fj_gym.task.metrics import is_divergence_cost  # noqa: E402
from fj_gym.task.scenario_sets import scenario_set  # noqa: E402

FINER_LEVELS = StepControl(max_level=8)
MORE_NEWTON = StepControl(max_newton=40)


def penalised_draws(row: dict) -> tuple[np.ndarray, np.ndarray]:
    """(indices of the held-out draws at the divergence penalty, every draw's cost) of a bench row."""
    costs = row.get("val_costs") or []
    costs = np.asarray(costs[0] if costs and isinstance(costs[0], list) else costs, dtype=float)
    return np.flatnonzero([is_divergence_cost(c) for c in costs]), costs


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bench", default=str(ROOT / "results" / "bench" / "paper"))
    parser.add_argument("--max-draws", type=int, default=13, help="at most this many penalised draws per row")
    parser.add_argument("--out", default=str(ROOT / "results" / "integrator_failures.md"))
    args = parser.parse_args(argv)
    if args.max_draws < 1:
        parser.error(f"--max-draws: expected a positive integer, got {args.max_draws}")
    bench = Path(args.bench)
    if not (bench / "runs.jsonl").is_file():
        parser.error(f"--bench: no runs.jsonl in {bench}")
    started = time.perf_counter()
    source = provenance()
    rows = [row for row in read_runs(bench / "runs.jsonl") if row.get("kind") == "tuner" and not row.get("error")]
    if not rows:
        parser.error(f"--bench: no tuner rows in {bench / 'runs.jsonl'}")
    scenarios = {row["scenario"] for row in rows}
    if len(scenarios) != 1:
        parser.error(f"--bench: expected rows of one scenario, got {sorted(scenarios)}")
    draws = scenario_set(resolve_scenario(scenarios.pop()), "validation", None)
    reruns, estimates, whole = [], [], 0
    for row in rows:
        indices, costs = penalised_draws(row)
        if len(indices) > args.max_draws:
            whole += 1
        if not 0 < len(indices) <= args.max_draws:
            continue
        gains = np.asarray(row["best_gains"], dtype=float)
        finished_costs = costs.copy()
        for index in indices:
            default, default_traj = evaluate(draws[index], gains)
            finer, _ = evaluate(draws[index], gains, step=FINER_LEVELS)
            newton, _ = evaluate(draws[index], gains, step=MORE_NEWTON)
            reruns.append({"tuner": row["tuner"], "seed": row["seed"], "draw": int(index), "default": default,
                           "rescued": default_traj.rescued_steps, "finer": finer, "newton": newton})
            if not finer.diverged:
                finished_costs[index] = finer.cost
        estimates.append((row, len(indices), float(costs.mean()), float(finished_costs.mean())))
    wall = time.perf_counter() - started

    finished = [r for r in reruns if not (r["finer"].diverged and r["newton"].diverged)]
    reproduced = sum(is_divergence_cost(r["default"].cost) for r in reruns)
    named = sum("integrator failure" in r["default"].diverged_reason for r in reruns)
    lines = ["# Held-out divergences that are step-control failures", "",
             f"Rebuilt by `python scripts/integrator_failures.py --bench {bench.relative_to(ROOT) if bench.is_relative_to(ROOT) else bench}` "
             f"({wall:.0f} s on 2 cores), commit {source.git_commit} (dirty tree: {source.git_dirty}).", "",
             f"Of the bench's {len(rows)} tuner rows, {len(estimates)} have an incumbent that hits the divergence "
             f"penalty on 1 to {args.max_draws} of its {len(draws)} held-out draws ({whole} more diverge on more "
             f"draws than that and are not rerun). Their {len(reruns)} penalised draws, rerun: today's default step "
             f"control reproduces the penalty on {reproduced} (the loop names {named} of them an integrator "
             f"failure; its failure path finished {sum(r['rescued'] > 0 for r in reruns)} of them); "
             f"**{len(finished)} of {len(reruns)} finish** with two "
             "more step halvings allowed (max_level 8) or 40 Newton iterations, so they are failures of the "
             "integrator's step control at its limits (max_level 6, 20 Newton iterations), not of the "
             "controller.", "",
             "Draws involved (index: count): " + ", ".join(f"{draw}: {count}" for draw, count in
                                                          sorted(Counter(r['draw'] for r in reruns).items())) + ".",
             "", "| tuner | seed | draw | default: J, reason (rescued steps) | max_level 8: J | 40 Newton: J |",
             "|---|---|---|---|---|---|"]
    for r in reruns:
        lines.append(f"| {r['tuner']} | {r['seed']} | {r['draw']} | {r['default'].cost:.4g}, "
                     f"{r['default'].diverged_reason or 'finished'} ({r['rescued']}) | {r['finer'].cost:.4g} | {r['newton'].cost:.4g} |")
    lines += ["", "What each row would score if its failing draws finished (max_level 8 reruns in place of the "
              "penalty; an estimate, not a bench figure):", "",
              "| tuner | seed | penalised draws | validated J (bench) | with the finished reruns |", "|---|---|---|---|---|"]
    for row, count, bench_mean, finished_mean in estimates:
        lines.append(f"| {row['tuner']} | {row['seed']} | {count} | {bench_mean:.4g} | {finished_mean:.4g} |")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines) + "\n")
    print(f"wrote {out}: {len(finished)} of {len(reruns)} penalised draws finish with finer step control")
    return 0


if __name__ == "__main__":
    sys.exit(main())
