"""AFSA with the paper's settings tuning the PID gains on a scenario, end to end (issue 5).

The fish swarm (50 fish, visual 1, step 0.1, δ = 0.618, try_number = 100) asks for gain batches;
`fj_gym.TuningProblem` scores them through the native vector env and counts every evaluation
against the budget. This is the paper's procedure: one scenario per evaluation
(`scenario_set=None`, K = 1). The best gains and (10, 23, 25) are then scored on the 128 held-out
draws (`validate`, not charged): the in-sample best is not the score.

    python scripts/afsa_paper.py [--scenario paper] [--budget 5000] [--seed 0] [--write results/afsa_paper.md]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

import fj_gym
from fj_gym.constants import PAPER_GAINS
from optimizers import make, minimize_problem


def paper_gains_episode(scenario: str, seed: int) -> tuple[float, float]:
    """(J, wall [s]) of one evaluation of (10, 23, 25): the host's speed just then, on one core."""
    problem = fj_gym.TuningProblem({"scenario": scenario}, budget=1, seed=seed, scenario_set=None)
    started = time.perf_counter()
    cost = float(problem.evaluate(np.array([PAPER_GAINS]))[0][0])
    wall = time.perf_counter() - started
    problem.close()
    return cost, wall


def run(scenario: str, budget: int, seed: int, **settings) -> dict:
    paper_gains_episode(scenario, seed)  # compiles and warms what the timings below use
    _, probe_before = paper_gains_episode(scenario, seed)
    problem = fj_gym.TuningProblem({"scenario": scenario}, budget=budget, seed=seed, scenario_set=None)
    tuner = make("afsa", bounds=problem.bounds, seed=seed, budget=budget, **settings)
    started = time.perf_counter()
    cpu_started = time.process_time()  # all of this process's threads
    result = minimize_problem(tuner, problem)
    wall = time.perf_counter() - started
    cpu = time.process_time() - cpu_started
    held_out = problem.validate(np.vstack([result.best_x, PAPER_GAINS]))
    problem.close()
    paper_cost, probe_after = paper_gains_episode(scenario, seed)
    return {"scenario": scenario, "budget": budget, "seed": seed, "best_cost": result.best_cost,
            "best_gains": result.best_x, "evaluations": result.evaluations, "stop": result.stop,
            "wall_s": wall, "cpu_s": cpu, "evals_per_s": result.evaluations / wall, "paper_gains_cost": paper_cost,
            "probe_s": (probe_before, probe_after), "history": result.history, "failed": result.failed_evaluations,
            "validated": (held_out.mean[0], held_out.se[0]), "paper_validated": (held_out.mean[1], held_out.se[1]),
            "validation_size": problem.validation_size}


def markdown(rows: list[dict]) -> str:
    lines = ["# AFSA (paper settings) through TuningProblem and the vector env", "",
             "| scenario | seed | budget | evaluations | best J (in-sample) | validated J ± SE | best [Kp, Ki, Kd] "
             "| J of (10, 23, 25): in-sample, validated | J of no PID | wall [s] | evals/s | CPU [s] "
             "| one (10, 23, 25) episode before / after [s] | stop |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        gains = ", ".join(f"{g:.2f}" for g in r["best_gains"])
        lines.append(f"| {r['scenario']} | {r['seed']} | {r['budget']} | {r['evaluations']} | {r['best_cost']:.4f} "
                     f"| {r['validated'][0]:.4f} ± {r['validated'][1]:.4f} "
                     f"| [{gains}] | {r['paper_gains_cost']:.4f}, {r['paper_validated'][0]:.4f} ± "
                     f"{r['paper_validated'][1]:.4f} | 1 | {r['wall_s']:.0f} "
                     f"| {r['evals_per_s']:.2f} | {r['cpu_s']:.0f} | {r['probe_s'][0]:.3f} / {r['probe_s'][1]:.3f} "
                     f"| {r['stop']} |")
    lines += ["", "J = 1 is the untuned (no-PID) cost by construction (SPEC §4); lower is better. In-sample: the one "
              f"`paper` scenario the swarm tuned on; validated: the mean over the {rows[0]['validation_size']} held-out "
              "draws.",
              "CPU: the process's CPU time during the run, both cores. The same work has taken very different CPU "
              "times on a shared host, so the single-episode times before and after show how fast the host ran at "
              "the time.", ""]
    for r in rows:
        marks = [h for h in r["history"] if h[0] in (1, 50, 100, 250, 500, 1000, 2000, 5000) or h is r["history"][-1]]
        lines.append(f"Best so far, {r['scenario']} seed {r['seed']}: "
                     + ", ".join(f"{e} evals → {c:.3f}" for e, c in marks))
    return "\n".join(lines) + "\n"


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper")
    parser.add_argument("--budget", type=int, default=5000)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--write", type=Path, default=None)
    args = parser.parse_args(argv)
    rows = [run(args.scenario, args.budget, seed) for seed in args.seeds]
    command = "python scripts/afsa_paper.py " + " ".join(argv if argv is not None else sys.argv[1:])
    text = markdown(rows).replace("\n", f"\n\nCommand: `{command.strip()}`\n", 1)
    print(text)
    if args.write:
        args.write.write_text(text)


if __name__ == "__main__":
    main()
