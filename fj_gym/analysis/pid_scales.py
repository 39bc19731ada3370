"""The rule that fixes the PID term scales κ_P, κ_I, κ_D of the scaled form (SPEC §3.3).

The scaled PID is u = κ_P Kp e + κ_I Ki T_s Σe + κ_D Kd Δe / T_s, so κ_P Kp [-],
κ_I Ki [1/s] and κ_D Kd [s] are the effective proportional, integral and
derivative gains of the torque loop. The rule: **each term alone (the other two
gains 0) reaches its stability limit at `factor` (default 2) times the box
edge**, i.e. κ_X = g*_X / (factor · edge_X) with g*_X the smallest positive
effective gain at which that single-term loop is unstable on the scenario
(`paper` by default) and edge_X the positive box edge (20, 30, 30).

"Unstable" is measured, not modelled: the episode diverges, or its ripple term
mean_j A_j/A⁰_j reaches `blowup` (1.5: the torque error's half peak-to-peak
grows by half over the untuned one on average). A single-term loop past its
limit oscillates against the ±pid_limit saturation, which holds its ripple
near twice the untuned one instead of letting it grow without bound, so the
threshold sits between the stable plateau (≤ 1.05) and that limit cycle (≈ 2). The search scans a
doubling grid of effective gains (one parallel batch per term set), takes the
first unstable point above a stable one, and bisects that bracket in log space
`bisections` times (5: to 2^(1/32) − 1 ≈ 2.2%). A term still stable at the
scan's last gain is reported as unbounded: that gain is a lower bound of its
limit, and its κ a lower bound of the rule's. Deterministic: the same inputs
give the same bits.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..constants import PID_HIGH
from ..control.backstepping import ControllerGains
from ..task.episode import evaluate_many
from ..task.metrics import COST_CAP
from ..task.scenario import Scenario, make_scenario

TERMS = ("P", "I", "D")
#: First effective gain of each scan: κ_P Kp [-], κ_I Ki [1/s], κ_D Kd [s]; the scan doubles it.
SCAN_START = (0.05, 1.0, 1e-5)
SCAN_POINTS = 14
DEFAULT_FACTOR = 2.0
DEFAULT_BLOWUP = 1.5
DEFAULT_BISECTIONS = 5


@dataclass(frozen=True)
class PidScales:
    """Result of the derivation.

    critical_gain: g*_X per term (P [-], I [1/s], D [s]); kappa: κ_X = g*_X / (factor · edge_X);
    stable_gain: the largest effective gain known stable below g*_X; scan: per term a tuple of
    (effective gain, ripple term, diverged) for every episode run, in the order run; unbounded: per
    term, True when it stays stable up to the scan's last gain, whose value critical_gain then holds
    (a lower bound of g*_X, so kappa is a lower bound of the rule's κ_X).
    """

    reference: str
    scenario: str
    factor: float
    blowup: float
    critical_gain: tuple
    stable_gain: tuple
    kappa: tuple
    scan: tuple
    unbounded: tuple = (False, False, False)


def _unstable(metrics, blowup: float) -> bool:
    return bool(metrics.diverged or metrics.cost > COST_CAP or not metrics.cost_ripple < blowup)


def _run(scenario, gains, points, blowup):
    """(unstable flags, ripple terms) of single-term runs at effective gains points = [(term, g), ...]."""
    rows = []
    for term, value in points:
        x = np.zeros(3)
        x[term] = value
        rows.append(x)
    metrics = evaluate_many(scenario, rows, gains=gains)
    return [_unstable(m, blowup) for m in metrics], [float(m.cost_ripple) for m in metrics], \
        [bool(m.diverged) for m in metrics]


def derive_pid_scales(reference: str = "demand", scenario: Scenario | str = "paper",
                      factor: float = DEFAULT_FACTOR, blowup: float = DEFAULT_BLOWUP,
                      bisections: int = DEFAULT_BISECTIONS, base: ControllerGains | None = None,
                      edges=None) -> PidScales:
    """Measure g*_P, g*_I, g*_D and return the κ's of the rule (see the module docstring).

    reference: the PID error, "demand" (τ_d − τ_s) or "pre" (τ_pre − τ_s). base: the other
    controller settings (defaults); its κ's are replaced by 1 so box gains are effective gains.
    edges: the positive box edges (Kp, Ki, Kd) the κ's scale to (default the paper box's; a task
    file's `[gains] high`). bisections: fewer is a cheaper, coarser search (each halves the
    bracket's log width; 0 leaves the doubling scan's factor 2).
    """
    if not (np.isfinite(factor) and factor > 0):
        raise ValueError(f"factor: expected a positive number, got {factor!r}")
    if isinstance(bisections, bool) or not isinstance(bisections, int) or bisections < 0:
        raise ValueError(f"bisections: expected an integer >= 0, got {bisections!r}")
    edges = PID_HIGH.tolist() if edges is None else [float(e) for e in edges]
    if len(edges) != 3 or not all(np.isfinite(e) and e > 0 for e in edges):
        raise ValueError(f"edges: expected 3 positive box edges (Kp, Ki, Kd), got {edges!r}")
    scenario = make_scenario(scenario) if isinstance(scenario, str) else scenario
    gains = replace(base or ControllerGains(), pid_form="scaled", pid_reference=reference,
                    kappa_p=1.0, kappa_i=1.0, kappa_d=1.0)
    grid = [[start * 2.0 ** k for k in range(SCAN_POINTS)] for start in SCAN_START]
    points = [(term, g) for term in range(3) for g in grid[term]]
    unstable, ripple, diverged = _run(scenario, gains, points, blowup)
    scan = [[] for _ in range(3)]
    brackets = []
    for index, (term, g) in enumerate(points):
        scan[term].append((g, ripple[index], diverged[index]))
    unbounded = []
    for term in range(3):
        flags = unstable[term * SCAN_POINTS:(term + 1) * SCAN_POINTS]
        first = next((k for k, flag in enumerate(flags) if flag), None)
        unbounded.append(first is None)
        if first is None:  # no limit within the scan: its end is a lower bound, not bisected
            brackets.append([grid[term][-1], grid[term][-1]])
            continue
        if first == 0:
            raise RuntimeError(f"the {TERMS[term]} term alone is unstable at the scan start {grid[term][0]:g}")
        brackets.append([grid[term][first - 1], grid[term][first]])
    for _ in range(bisections):
        middles = [(term, float(np.sqrt(lo * hi))) for term, (lo, hi) in enumerate(brackets) if not unbounded[term]]
        if not middles:
            break
        flags, ripple, diverged = _run(scenario, gains, middles, blowup)
        for (term, g), flag, r, d in zip(middles, flags, ripple, diverged):
            scan[term].append((g, r, d))
            brackets[term][1 if flag else 0] = g
    critical = tuple(float(hi) for _, hi in brackets)
    kappa = tuple(g / (factor * edge) for g, edge in zip(critical, edges))
    return PidScales(reference=reference, scenario=scenario.name, factor=float(factor), blowup=float(blowup),
                     critical_gain=critical, stable_gain=tuple(float(lo) for lo, _ in brackets), kappa=kappa,
                     scan=tuple(tuple(s) for s in scan), unbounded=tuple(unbounded))
