"""How far the closed-loop cost J and its ripples move with the time step (the objective's noise floor).

The open-loop study (`scripts/step_convergence.py`) fixes the default step. This one asks the
tuner's question: on the `paper` scenario, with and without PID, do the per-joint torque ripples
A_j and J converge as the step and tolerances shrink, or do they scatter? Ripple is a half
peak-to-peak over the post-impact window, an extreme-value statistic of a response full of
clearance impacts, so a small perturbation can move it.

Every J here is scored against the no-PID baseline of the *default* step, so the rows are
comparable. Writes results/closed_loop_convergence.md.

    python scripts/closed_loop_convergence.py [--out results/closed_loop_convergence.md]
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from fj_gym.constants import PAPER_GAINS
from fj_gym.sim import StepControl
from fj_gym.task.episode import baseline, run_scenario, score
from fj_gym.task.scenario import make_scenario

# The best point of results/problem_study.md, rounded to two decimals.
STUDY_BEST = (-4.38, 1.01, 13.89)
GAINS = {"no PID": None, "paper (10, 23, 25)": PAPER_GAINS, f"study best {STUDY_BEST}": STUDY_BEST}


def step_controls() -> list[tuple[str, StepControl]]:
    default = StepControl()
    return [
        ("default (1e-4 s)", default),
        ("Newton tol x100 looser", StepControl(newton_tol=default.newton_tol * 100)),
        ("base 5e-5 s", StepControl(base_step=5e-5, max_level=5)),
        ("base 2e-5 s", StepControl(base_step=2e-5, max_level=4)),
        ("base 1e-5 s, tolerances /100", StepControl(base_step=1e-5, max_level=6, atol_eccentricity=1e-10,
                                                      atol_angle=1e-8)),
        ("base 5e-6 s, tolerances /100", StepControl(base_step=5e-6, max_level=6, atol_eccentricity=1e-10,
                                                      atol_angle=1e-8)),
    ]


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper")
    parser.add_argument("--out", default="results/closed_loop_convergence.md")
    args = parser.parse_args(argv)
    scenario = make_scenario(args.scenario)
    normalisation = baseline(scenario)  # default step: every row is scored against the same A⁰, T⁰
    rows = []
    for step_name, step in step_controls():
        for gain_name, gains in GAINS.items():
            started = time.perf_counter()
            traj = run_scenario(scenario, gains, step=step)
            wall = time.perf_counter() - started
            metrics = score(scenario, traj, normalisation)
            rows.append((step_name, gain_name, metrics, traj.steps, wall))
            print(f"{step_name:32s} {gain_name:32s} J = {metrics.cost:.3f}  ({wall:.1f} s)", flush=True)
    lines = ["# Closed-loop convergence: how much J moves with the time step", "",
             f"Scenario `{args.scenario}`. Command: `python scripts/closed_loop_convergence.py`. Every J is scored "
             "against the no-PID baseline of the default step.", "",
             "J = 1 is untuned (per scenario). One scenario, no held-out draws: this measures the numerical "
             "noise of a single episode's J, not a tuner's score.", "",
             "| step control | gains | J | ripple A_j [N·m] | settling max [s] | steps | wall [s] |",
             "|---|---|---|---|---|---|---|"]
    for step_name, gain_name, m, steps, wall in rows:
        ripple = ", ".join(f"{a:.2f}" for a in m.ripple_Nm)
        lines.append(f"| {step_name} | {gain_name} | {m.cost:.3f} | {ripple} | {np.max(m.settling_s):.3f} "
                     f"| {steps} | {wall:.1f} |")
    lines += ["", "Spread of J over the step controls (max − min, and relative to the mean):", ""]
    for gain_name in GAINS:
        costs = np.array([m.cost for _, g, m, _, _ in rows if g == gain_name])
        lines.append(f"- {gain_name}: J from {costs.min():.3f} to {costs.max():.3f} "
                     f"({100 * (costs.max() - costs.min()) / costs.mean():.1f}% of the mean)")
    ripples = {g: np.array([m.ripple_Nm for _, gg, m, _, _ in rows if gg == g]) for g in GAINS}
    lines += ["", "Largest per-joint ripple spread (max − min over the step controls, relative to the mean):", ""]
    for gain_name, table in ripples.items():
        spread = (table.max(0) - table.min(0)) / table.mean(0)
        lines.append(f"- {gain_name}: " + ", ".join(f"{100 * s:.1f}%" for s in spread))
    text = "\n".join(lines) + "\n"
    print(text)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(text)


if __name__ == "__main__":
    main()
