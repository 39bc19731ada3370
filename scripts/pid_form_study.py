"""Raw vs scaled PID form: which gains matter (issue 30). One-at-a-time sensitivity of the held-out J.

    python scripts/pid_form_study.py [--draws 16] [--points 9] [--out results/pid_form_study.md]
    python scripts/pid_form_study.py --quick          # smoke run: `short`, 3 points, 1 draw (about a minute)

From a base gain vector (default the paper's (10, 23, 25)), each of Kp, Ki, Kd in turn sweeps its box
edge to edge (--points values) with the other two held at the base, in each PID form: the scaled form
κ_P Kp e + κ_I Ki T_s Σe + κ_D Kd Δe/T_s and the raw form κ(Kp e + Ki Σe + Kd Δe), both on the default
error e = τ_d − τ_s (so only the form changes), and the paper's own form (raw on e = τ_pre − τ_s).
Each point is scored by its mean J over the first --draws held-out draws (± SE; the same draws at
every point, so the sweep's range is a paired difference). A gain "matters" in a form when the
range of J along its sweep exceeds 4 SE (the range of two means, 2 SE each).

Cost: 3 forms × 3 gains × points × draws episodes; the full run (9 points, 16 draws) is 1,296 `paper`
episodes, about 0.3 s each on one core: ~3.5 min on 2 free cores.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from fj_gym.bench.paper_heldout import heldout_metrics, mean_se
from fj_gym.bench.runner import provenance
from fj_gym.constants import PAPER_GAINS, PID_HIGH, PID_LOW
from fj_gym.envs.options import controller_gains

#: The forms compared: label → (pid_form, pid_reference).
FORMS = {"scaled on τ_d − τ_s (default)": ("scaled", "demand"), "raw on τ_d − τ_s": ("raw", "demand"),
         "raw on τ_pre − τ_s (the paper's)": ("raw", "pre")}
GAINS = ("Kp", "Ki", "Kd")
MATTERS_SE = 4.0


def sweep_points(base, points: int) -> list[tuple[int, float, tuple]]:
    """(gain index, value, gain vector) of the one-at-a-time sweeps around `base`."""
    out = []
    for index in range(3):
        for value in np.linspace(PID_LOW[index], PID_HIGH[index], points):
            vector = list(base)
            vector[index] = float(value)
            out.append((index, float(value), tuple(vector)))
    return out


def run(base, points: int, draws: int, scenario: str, log=print) -> dict:
    """{form label: [(gain index, value, (mean J, SE))]} of every sweep point."""
    sweeps = sweep_points(base, points)
    results = {}
    for label, (pid_form, pid_reference) in FORMS.items():
        log(f"pid_form_study: {label}, {len(sweeps)} points x {draws} draws ...")
        metrics = heldout_metrics([v for _, _, v in sweeps], controller_gains(pid_form, pid_reference), draws, scenario)
        results[label] = [(index, value, mean_se([m.cost for m in per_draw]))
                          for (index, value, _), per_draw in zip(sweeps, metrics)]
    return results


def markdown(results: dict, base, command: str, draws: int, scenario: str, wall: float) -> str:
    source = provenance()
    lines = ["# PID form study: which gains matter, raw against scaled", "",
             f"Command: `{command}` ({wall:.0f} s), commit {source.git_commit}{' (dirty)' if source.git_dirty else ''}.",
             "", f"One-at-a-time sweeps around (Kp, Ki, Kd) = {tuple(base)} over the box, held-out J (1 = no PID) "
             f"mean ± SE over {draws} draws of `{scenario}`'s validation set, the same draws at every point. "
             f"A gain matters when its sweep's range of J exceeds {MATTERS_SE:g} SE.", "",
             "## Sensitivity (range of J along each sweep)", "",
             "| form | " + " | ".join(f"{g}: range (matters?)" for g in GAINS) + " |", "|---|---|---|---|"]
    for label, rows in results.items():
        cells = []
        for index in range(3):
            means = [stat for i, _, stat in rows if i == index]
            low, high = min(means, key=lambda s: s[0]), max(means, key=lambda s: s[0])
            spread = high[0] - low[0]
            se = max(s[1] for s in means)
            verdict = "n/a: one draw" if se == 0 else ("yes" if spread > MATTERS_SE * se else "no")
            cells.append(f"{spread:.4f} ({verdict}, SE {se:.4f})")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines += ["", "## Every point (value: J ± SE)", ""]
    for label, rows in results.items():
        for index in range(3):
            points = ", ".join(f"{value:g}: {stat[0]:.4f} ± {stat[1]:.4f}" for i, value, stat in rows if i == index)
            lines.append(f"- {label}, {GAINS[index]}: {points}")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--draws", type=int, default=16, help="held-out draws per point (default 16)")
    parser.add_argument("--points", type=int, default=9, help="values per sweep, edge to edge (default 9)")
    parser.add_argument("--base", default=",".join(f"{g:g}" for g in PAPER_GAINS), help="Kp,Ki,Kd (default 10,23,25)")
    parser.add_argument("--quick", action="store_true", help="`short`, 3 points, 1 draw: a smoke run")
    parser.add_argument("--out", default=None, help="results file (default results/pid_form_study.md; "
                                                    "with --quick none unless given)")
    args = parser.parse_args(argv)
    try:
        base = tuple(float(v) for v in args.base.split(","))
    except ValueError:
        parser.error(f"--base {args.base!r}: expected three numbers Kp,Ki,Kd")
    if len(base) != 3 or not all(np.isfinite(base)):
        parser.error(f"--base {args.base!r}: expected three finite numbers Kp,Ki,Kd")
    for name in ("draws", "points"):
        if getattr(args, name) < (2 if name == "points" else 1):
            parser.error(f"--{name}: expected a positive integer (points >= 2), got {getattr(args, name)}")
    draws, points, scenario = (1, 3, "short") if args.quick else (args.draws, args.points, "paper")
    started = time.perf_counter()
    results = run(base, points, draws, scenario, log=lambda text: print(text, file=sys.stderr))
    text = markdown(results, base, "python scripts/pid_form_study.py" + (" " + " ".join(argv) if argv else ""),
                    draws, scenario, time.perf_counter() - started)
    print(text)
    out = args.out or (None if args.quick else "results/pid_form_study.md")
    if out:
        Path(out).write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
