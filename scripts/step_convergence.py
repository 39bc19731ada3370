"""Step-size convergence study (SPEC §2): is the default step control within 2%
of a 10x finer reference on the headline metrics?

Scenario: the paper arm (c = 0.25 mm) seated at a pose, a voltage step that
reverses joint loads, and a 200 N half-sine tool impact at t = 0.1 s.
Metrics: peak contact normal force per joint over the run, and the
spring-torque ripple (half peak-to-peak after the impact) per joint.
Writes results/step_convergence.md.

    python scripts/step_convergence.py
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from fj_gym.constants import DEMO_IMPACT as IMPACT, DEMO_POSE as POSE, DEMO_VOLTAGE_STEP
from fj_gym.presets import paper_arm
from fj_gym.sim import StepControl, seated_state, simulate_open_loop


def run(step: StepControl, duration: float):
    arm = paper_arm()
    _, _, hold_voltage, _ = seated_state(arm, POSE)
    voltage = hold_voltage + DEMO_VOLTAGE_STEP
    traj = simulate_open_loop(arm, duration, voltage=voltage, q0=POSE, step=step, impact=IMPACT,
                              output_period=1e-3)
    if traj.failed:
        return traj, None
    after = traj.t >= IMPACT[0]
    ripple = 0.5 * (traj.spring_torque[after].max(0) - traj.spring_torque[after].min(0))
    return traj, ripple


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=0.4)
    parser.add_argument("--out", default="results/step_convergence.md")
    args = parser.parse_args(argv)
    default = StepControl()
    reference_step = StepControl(base_step=default.base_step / 10, atol_eccentricity=default.atol_eccentricity / 100,
                                 atol_angle=default.atol_angle / 100, max_level=default.max_level)
    run(default, 0.11)  # compile / load the cache, so that the wall times below are the integration's
    reference, reference_ripple = run(reference_step, args.duration)
    candidates = [
        ("default", default),
        ("fixed base step (no refinement)", StepControl(max_level=0)),
        ("base 2e-4 s", StepControl(base_step=2e-4, max_level=default.max_level + 1)),
        ("tolerances x10 looser", StepControl(atol_eccentricity=default.atol_eccentricity * 10,
                                              atol_angle=default.atol_angle * 10)),
        ("tolerances x10 tighter", StepControl(atol_eccentricity=default.atol_eccentricity / 10,
                                               atol_angle=default.atol_angle / 10)),
    ]
    rows = []
    for name, step in candidates:
        traj, ripple = run(step, args.duration)
        if ripple is None:
            rows.append((name, step, traj, np.nan, np.nan))
            continue
        force_err = np.abs(traj.peak_contact_force - reference.peak_contact_force) / np.maximum(
            reference.peak_contact_force, 1.0)
        ripple_err = np.abs(ripple - reference_ripple) / reference_ripple
        rows.append((name, step, traj, 100 * force_err.max(), 100 * ripple_err.max()))
    lines = [
        "# Step-size convergence study",
        "",
        f"Scenario: paper arm, c = 0.25 mm, seated at q = {POSE.tolist()} rad, voltage step, 200 N tool impact "
        f"at t = 0.1 s, {args.duration} s. Command: `python scripts/step_convergence.py`.",
        "",
        f"Reference: base step {reference_step.base_step:g} s (10x finer), tolerances 100x tighter: "
        f"{reference.steps} steps, {reference.wall_s:.2f} s wall.",
        "",
        "| step control | base step [s] | atol e [m] | atol angle [rad] | max level | steps | rejected | wall [s] "
        "| max peak-force error [%] | max ripple error [%] | within 2% |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, step, traj, force_err, ripple_err in rows:
        ok = "yes" if max(force_err, ripple_err) <= 2.0 else "no"
        if traj.failed:
            ok = f"no: Newton failed at t = {traj.t[-1]:.3f} s"
        lines.append(f"| {name} | {step.base_step:g} | {step.atol_eccentricity:g} | {step.atol_angle:g} | "
                     f"{step.max_level} | {traj.steps} | {traj.rejected_steps} | {traj.wall_s:.3f} | "
                     f"{force_err:.2f} | {ripple_err:.2f} | {ok} |")
    lines += ["", "Reference peak contact forces [N]: " + ", ".join(f"{f:.0f}" for f in reference.peak_contact_force),
              "", "Reference ripple [N·m]: " + ", ".join(f"{r:.3f}" for r in reference_ripple), ""]
    text = "\n".join(lines)
    print(text)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(text)


if __name__ == "__main__":
    main()
