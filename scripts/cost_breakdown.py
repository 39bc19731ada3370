"""Why the best gains stop near 0.75 of the untuned cost: J split into its terms (issue 3).

For no PID, the best landscape sample and the paper's gains on `paper`, per joint: the ripple ratio
A_j/A⁰_j, the part of the ripple inside the impact pulse (+20 ms) against after it, and the
settling time. Writes results/cost_breakdown.md.

    python scripts/cost_breakdown.py [--gains KP KI KD ...] [--write results/cost_breakdown.md]
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from fj_gym.control.episode import baseline, evaluate, torque_error
from fj_gym.control.scenario import make_scenario

PULSE_TAIL_S = 0.02


def half_peak_to_peak(error: np.ndarray) -> np.ndarray:
    return 0.5 * (error.max(axis=0) - error.min(axis=0))


def breakdown(scenario, gains) -> dict:
    metrics, traj = evaluate(scenario, gains)
    error, t = torque_error(traj), traj.t
    start = scenario.impact_time_s
    end = start + scenario.impact_duration_s + PULSE_TAIL_S
    pulse, after = (t >= start) & (t <= end), t > end
    base = baseline(scenario)
    return {"gains": gains, "cost": metrics.cost, "ratio": metrics.ripple_Nm / base.ripple_Nm,
            "pulse": half_peak_to_peak(error[pulse]), "after": half_peak_to_peak(error[after]),
            "settling": metrics.settling_s, "never": metrics.never_settled,
            "settling_term": float(np.max(metrics.settling_s) / max(np.max(base.settling_s), 1e-3))}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper")
    parser.add_argument("--gains", type=float, nargs="*", default=[19.23, 11.13, 9.03, 10.0, 23.0, 25.0])
    parser.add_argument("--write", type=Path, default=None)
    args = parser.parse_args(argv)
    scenario = make_scenario(args.scenario)
    cases = [None] + [tuple(args.gains[i:i + 3]) for i in range(0, len(args.gains), 3)]
    rows = [breakdown(scenario, g) for g in cases]
    fmt = lambda a, d=2: ", ".join(f"{v:.{d}f}" for v in a)  # noqa: E731
    lines = [f"# Cost breakdown on `{args.scenario}`", "",
             f"`python scripts/cost_breakdown.py --scenario {args.scenario} --gains {' '.join(f'{g:g}' for g in args.gains)}`. J = Σ_j A_j/A⁰_j + max_j T_j/T⁰ "
             "(+ penalties); J = 7 is untuned. Pulse = the impact pulse and the 20 ms after it; after = the rest "
             "of the evaluation window.", "",
             "| gains | J | settling term | A_j/A⁰_j (joints 1–6) | half p-p in pulse [N·m] | half p-p after [N·m] "
             "| settling T_j [s] (never settled) |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        name = "no PID" if r["gains"] is None else str(tuple(r["gains"]))
        never = int(np.sum(r["never"]))
        lines.append(f"| {name} | {r['cost']:.3f} | {r['settling_term']:.3f} | {fmt(r['ratio'])} | {fmt(r['pulse'])} "
                     f"| {fmt(r['after'])} | {fmt(r['settling'])} ({never}/6) |")
    best = min(rows[1:], key=lambda r: r["cost"]) if len(rows) > 1 else rows[0]
    wrist = float(np.sum(best["ratio"][3:]))
    pulse_set = [j + 4 for j in range(3) if rows[0]["pulse"][3 + j] >= rows[0]["after"][3 + j]]
    lines += ["", "Reading: the settling term stays at 1 because |e_τ| keeps leaving the 5% band after the impact "
              "(the motion goes on and the clearances chatter at every load reversal), with and without PID. "
              f"In joint(s) {', '.join(map(str, pulse_set)) or 'none'} the no-PID ripple is set inside the impact "
              "pulse itself; the best gains leave the wrist ratios near 1 "
              f"(joints 4–6 sum to {wrist:.2f} for {tuple(best['gains'])}). With the settling term at 1 and the "
              f"wrist as the best gains leave it, even zero ripple on joints 1–3 would give J = {1 + wrist:.2f}, "
              "above the 3.5 that half of untuned needs. This is a statement about the gains found, not a proof "
              "over every gain vector.", ""]
    text = "\n".join(lines)
    print(text)
    if args.write:
        args.write.write_text(text)


if __name__ == "__main__":
    main()
