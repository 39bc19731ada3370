"""Derive the PID term scales κ_P, κ_I, κ_D by the documented rule (fj_gym.analysis.pid_scales).

    python scripts/pid_scales.py [--factor 2] [--scenario paper]

Writes results/pid_scales.md: for the loop's two possible errors (τ_d − τ_s, the
default, and the paper's τ_pre − τ_s) each term's measured stability limit,
the κ the rule gives, and every episode of the search.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from fj_gym.analysis.pid_scales import DEFAULT_BLOWUP, DEFAULT_FACTOR, TERMS, derive_pid_scales
from fj_gym.constants import PID_HIGH
from fj_gym.control.backstepping import ControllerGains

UNITS = ("-", "1/s", "s")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--factor", type=float, default=DEFAULT_FACTOR)
    parser.add_argument("--scenario", default="paper")
    parser.add_argument("--out", default="results/pid_scales.md")
    args = parser.parse_args(argv)
    started = time.perf_counter()
    results = {ref: derive_pid_scales(ref, args.scenario, args.factor) for ref in ("demand", "pre")}
    wall = time.perf_counter() - started
    defaults = ControllerGains()
    lines = [
        "# PID term scales: the rule and its measurement",
        "",
        f"Command: `python scripts/pid_scales.py{' ' + ' '.join(argv) if argv else ''}` ({wall:.0f} s on 2 cores).",
        "",
        "The scaled PID is u = κ_P Kp e + κ_I Ki T_s Σe + κ_D Kd Δe/T_s [N·m], so κ_P Kp, κ_I Ki [1/s] and "
        "κ_D Kd [s] are the effective gains. **Rule: each term alone (the other two gains 0) reaches its "
        f"stability limit at {args.factor:g}× the box edge** (Kp 20, Ki 30, Kd 30): κ_X = g*_X / "
        f"({args.factor:g} · edge_X). g*_X is measured on `{args.scenario}`: the smallest effective gain whose "
        f"single-term episode diverges or whose ripple term mean_j A_j/A⁰_j reaches {DEFAULT_BLOWUP:g}, found "
        "by a doubling scan and five log-space bisections (±2.2%). Past the limit the loop oscillates against "
        "the ±60 N·m PID limit, which holds its ripple near twice the untuned one.",
        "",
        "| error e | term | stable at | unstable at g* | κ = g*/(factor·edge) | default κ in ControllerGains |",
        "|---|---|---|---|---|---|",
    ]
    default_kappa = (defaults.kappa_p, defaults.kappa_i, defaults.kappa_d)
    for ref, result in results.items():
        label = "τ_d − τ_s (default)" if ref == "demand" else "τ_pre − τ_s (paper)"
        for k in range(3):
            shown = f"{default_kappa[k]:.4g}" if ref == defaults.pid_reference else "–"
            lines.append(f"| {label} | {TERMS[k]} | {result.stable_gain[k]:.4g} {UNITS[k]} | "
                         f"{result.critical_gain[k]:.4g} {UNITS[k]} | {result.kappa[k]:.4g} | {shown} |")
    lines += ["", "## Every episode of the search (effective gain, ripple term, diverged)", ""]
    for ref, result in results.items():
        for k in range(3):
            runs = ", ".join(f"{g:.3g}: {r:.2f}{' (div)' if d else ''}" for g, r, d in result.scan[k])
            lines.append(f"- {ref}, {TERMS[k]} [{UNITS[k]}]: {runs}")
    lines += ["", f"Box edges {tuple(PID_HIGH.tolist())}; the negative side of each term is unstable much sooner (positive "
              "feedback on the torque error), so the box holds stable and unstable regions."]
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines) + "\n")
    print(f"wrote {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
