"""The PID's torque error: τ_d − τ_s (the default) against the paper's τ_pre − τ_s, on a set of gain vectors (issue 30).

    python scripts/error_reference_study.py [--draws 8] [--out results/error_reference_study.md]
    python scripts/error_reference_study.py --quick     # smoke run: `short`, 4 vectors, 1 draw (seconds)

The choice of the default error (docs/control-and-cost.md) rested on 47 gain vectors on `paper`, each
error with its own κ of the scale rule (`scripts/pid_scales.py`, results/pid_scales.md); the vectors
themselves were not kept. This script regenerates the comparison on a fixed set of 47: the paper's
(10, 23, 25), the problem study's best (results/problem_study.md, via `fj_gym.bench.paper.default_gains`)
and 45 points drawn uniformly from the gain box with numpy seed 47. Each vector is scored in the
scaled form with e = τ_d − τ_s (the default κ) and with e = τ_pre − τ_s (the rule's κ for that
error, read from results/pid_scales.md), and, for the record, in the paper's raw form on τ_pre − τ_s;
by its held-out J and J's three terms (ripple, settling, tracking; each 1 = no PID), means over
the first --draws held-out draws.

Cost: 47 vectors × 3 controllers × draws `paper` episodes; the full run (8 draws) is 1,128 episodes,
about 0.3 s each on one core: ~3 min on 2 free cores.
"""
from __future__ import annotations

import argparse
import re
import sys
import time
from pathlib import Path

import numpy as np

from fj_gym.bench.paper import default_gains
from fj_gym.bench.paper_heldout import heldout_metrics
from fj_gym.bench.runner import provenance
from fj_gym.constants import PAPER_GAINS, PID_HIGH, PID_LOW
from fj_gym.envs.options import controller_gains

VECTOR_SEED = 47
N_VECTORS = 47
SCALES_FILE = Path("results/pid_scales.md")
TERMS = ("cost", "cost_ripple", "cost_settling", "cost_tracking")


def gain_vectors(count: int = N_VECTORS) -> list[tuple[str, tuple]]:
    """(label, gains): the paper's, the study's best, then uniform draws of the box (seed VECTOR_SEED)."""
    study, _ = default_gains()
    rng = np.random.default_rng(VECTOR_SEED)
    drawn = rng.uniform(PID_LOW, PID_HIGH, size=(max(count - 2, 0), 3))
    vectors = [("paper (10, 23, 25)", tuple(PAPER_GAINS)), ("study best", tuple(study))]
    vectors += [(f"draw {k}", tuple(float(v) for v in row)) for k, row in enumerate(drawn)]
    return vectors[:count]


def pre_kappas(path: Path = SCALES_FILE) -> tuple[float, float, float]:
    """κ_P, κ_I, κ_D of the scale rule for e = τ_pre − τ_s, from the results table of scripts/pid_scales.py."""
    text = path.read_text()
    kappas = []
    for term in ("P", "I", "D"):
        match = re.search(r"\|\s*τ_pre − τ_s[^|]*\|\s*" + term + r"\s*\|[^|]*\|[^|]*\|\s*([0-9.eE+-]+)\s*\|", text)
        if match is None:
            raise ValueError(f"{path}: no κ row for τ_pre − τ_s, term {term} (rerun scripts/pid_scales.py)")
        kappas.append(float(match.group(1)))
    return tuple(kappas)


def controllers() -> dict:
    """label → ControllerGains of the three compared controllers."""
    from dataclasses import replace

    kappa_p, kappa_i, kappa_d = pre_kappas()
    pre = replace(controller_gains("scaled", "pre"), kappa_p=kappa_p, kappa_i=kappa_i, kappa_d=kappa_d)
    return {"τ_d − τ_s (default)": controller_gains("scaled", "demand"), "τ_pre − τ_s, scaled (rule's κ)": pre,
            "τ_pre − τ_s, raw (the paper's form)": controller_gains("raw", "pre")}


def run(vectors, draws: int, scenario: str, log=print) -> dict:
    """{controller label: (n vectors, 5) array: mean J, its ripple, settling and tracking terms, and the
    fraction of draws that diverged (a diverged draw's terms are inf, its J the finite penalty)}."""
    out = {}
    for label, controller in controllers().items():
        log(f"error_reference_study: {label}, {len(vectors)} vectors x {draws} draws ...")
        metrics = heldout_metrics([g for _, g in vectors], controller, draws, scenario)
        out[label] = np.array([[np.mean([getattr(m, term) for m in per_draw]) for term in TERMS]
                               + [np.mean([m.diverged for m in per_draw])] for per_draw in metrics])
    return out


def markdown(vectors, results: dict, command: str, draws: int, scenario: str, wall: float) -> str:
    source = provenance()
    default = next(iter(results.values()))
    lines = ["# The PID's torque error: τ_d − τ_s against τ_pre − τ_s", "",
             f"Command: `{command}` ({wall:.0f} s), commit {source.git_commit}{' (dirty)' if source.git_dirty else ''}.",
             "", f"{len(vectors)} gain vectors (the paper's, the study's best, {len(vectors) - 2} uniform in the box, "
             f"seed {VECTOR_SEED}); means over {draws} held-out draws of `{scenario}`. J and its terms are 1 for no PID.",
             "", "| controller | best J | median J | vectors with J > 1 | vectors with a diverged draw "
             "| tracking term: min-max | tracking ×default: min-max | paper gains: J, ripple, settling, tracking |",
             "|---|---|---|---|---|---|---|---|"]
    finite = np.all([np.isfinite(table[:, 3]) for table in results.values()], axis=0)  # no diverged draw anywhere
    for label, table in results.items():
        ratio = table[finite, 3] / default[finite, 3]
        paper = table[0]
        track = (f"{table[finite, 3].min():.3g}-{table[finite, 3].max():.3g} | ×{ratio.min():.3g}-×{ratio.max():.3g}"
                 if finite.any() else "n/a | n/a")
        lines.append(f"| {label} | {table[:, 0].min():.4f} | {np.median(table[:, 0]):.4f} "
                     f"| {int(np.sum(table[:, 0] > 1))} of {len(table)} ({100 * np.mean(table[:, 0] > 1):.0f}%) "
                     f"| {int(np.sum(table[:, 4] > 0))} | {track} "
                     f"| {paper[0]:.3f}, {paper[1]:.3f}, {paper[2]:.3f}, {paper[3]:.3f} |")
    lines += ["", f"Tracking columns over the {int(finite.sum())} vectors with no diverged draw under any controller."]
    lines += ["", "## Every vector (J / tracking term per controller)", "",
              "| vector | Kp, Ki, Kd | " + " | ".join(results) + " |", "|---|---|" + "---|" * len(results)]
    for row, (label, gains) in enumerate(vectors):
        cells = [f"{table[row, 0]:.4f} / {table[row, 3]:.3g}" for table in results.values()]
        lines.append(f"| {label} | {', '.join(f'{g:.2f}' for g in gains)} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--draws", type=int, default=8, help="held-out draws per vector (default 8)")
    parser.add_argument("--quick", action="store_true", help="`short`, 4 vectors, 1 draw: a smoke run")
    parser.add_argument("--out", default=None, help="results file (default results/error_reference_study.md; "
                                                    "with --quick none unless given)")
    args = parser.parse_args(argv)
    if args.draws < 1:
        parser.error(f"--draws: expected a positive integer, got {args.draws}")
    try:
        pre_kappas()
    except (OSError, ValueError) as error:
        parser.error(f"the rule's κ for τ_pre − τ_s: {error}")
    vectors = gain_vectors(4 if args.quick else N_VECTORS)
    draws, scenario = (1, "short") if args.quick else (args.draws, "paper")
    started = time.perf_counter()
    results = run(vectors, draws, scenario, log=lambda text: print(text, file=sys.stderr))
    text = markdown(vectors, results, "python scripts/error_reference_study.py" + (" " + " ".join(argv) if argv else ""),
                    draws, scenario, time.perf_counter() - started)
    print(text)
    out = args.out or (None if args.quick else "results/error_reference_study.md")
    if out:
        Path(out).write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
