"""Robustness to ±20% nominal-mass error: adaptive vs frozen networks; writes results/robustness.md.

Same run twice per row, once with ControllerGains() and once with
ControllerGains(adapt=False); the measure is the RMS tracking error
sqrt(mean ‖q − x_d‖²) over the whole 5 s run (fj_gym.analysis.robustness).

    python scripts/robustness_table.py [--out results/robustness.md]
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from fj_gym.analysis.robustness import ModelError, adaptive_vs_frozen
from fj_gym.constants import PAPER_GAINS as PAPER_PID
from fj_gym.control.backstepping import ControllerGains
from fj_gym.task.scenario import make_scenario

SCALES = (0.8, 1.0, 1.2)


def cases():
    paper = make_scenario("paper")
    return [
        ("paper, no PID, masses only (the acceptance case)", paper, {}, None),
        ("paper, no PID, masses and inertia tensors", paper, {"scale_inertia": True}, None),
        ("paper, no PID, masses; nominal without motor viscous friction", paper, {"drop_viscous": True}, None),
        ("paper, no impact, no PID, masses only", paper.replace(impact_peak_N=0.0), {}, None),
        ("paper, PID (10, 23, 25), masses only", paper, {}, PAPER_PID),
    ]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results/robustness.md")
    args = parser.parse_args(argv)
    gains = ControllerGains()
    rows = []
    started = time.perf_counter()
    for label, scenario, options, pid in cases():
        for scale in SCALES:
            result = adaptive_vs_frozen(scenario, ModelError(mass_scale=scale, **options), gains, pid)
            rows.append((label, scale, result))
            print(f"{label} | x{scale}: adaptive {1e3 * result['adaptive_rms']:.3f} mrad, "
                  f"frozen {1e3 * result['frozen_rms']:.3f} mrad", flush=True)
    wall = time.perf_counter() - started
    lines = [
        "# Robustness: adaptive vs frozen networks under nominal-mass error",
        "",
        "Command: `python scripts/robustness_table.py`. Plant: the scenario's arm with its true masses, "
        "journal clearance 0.25 mm and friction on (journal stick–slip μ_s = 0.08, μ_d = 0.05; motor "
        "viscous 1 N·m·s/rad). Controller: `ControllerGains()` "
        f"(γ₁ = {gains.gamma1:g}, σ₁ = {gains.sigma1:g}, γ₂ = {gains.gamma2:g}, σ₂ = {gains.sigma2:g}); "
        "frozen = the same with `adapt=False` (the networks stay at zero). The nominal model's link masses "
        "are the true ones × the scale; τ_pre is computed from that same nominal model. "
        "The `paper` scenario: 5 s, 200 N tool impact at 3 s (unless stated).",
        "",
        "RMS = sqrt(mean_k ‖q(t_k) − x_d(t_k)‖²) over the whole run at 1 ms samples [mrad]. "
        "Ratio = frozen / adaptive (> 1: adaptation helps).",
        "",
        "| case | nominal mass scale | adaptive RMS [mrad] | frozen RMS [mrad] | ratio | max ‖Ŵ₁‖ | diverged |",
        "|---|---|---|---|---|---|---|",
    ]
    for label, scale, r in rows:
        flags = "/".join("yes" if r[k] else "no" for k in ("adaptive_diverged", "frozen_diverged"))
        lines.append(f"| {label} | {scale:g} | {1e3 * r['adaptive_rms']:.3f} | {1e3 * r['frozen_rms']:.3f} | "
                     f"{r['frozen_rms'] / r['adaptive_rms']:.2f} | {r['adaptive_max_w1']:.2f} | {flags} |")
    lines += ["", f"{2 * len(rows)} closed-loop runs, {wall:.0f} s wall."]
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
