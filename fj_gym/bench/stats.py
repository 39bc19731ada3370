"""Statistics of the bench tables, from rows of runs.jsonl only.

Definitions (also printed in summary.md)
---------------------------------------
* **Target**: within ``TARGET_FRACTION`` (2%) of the best validated cost any
  tuner reached in the table: f_t = f_best + 0.02 |f_best|.
* **Reach**: a run reaches a target at the first checkpoint (25, 50, 100,
  300, 1000 evaluations, and its budget) at which the validated cost of its
  incumbent is <= the target; reach times are resolved at checkpoints only.
* **Success rate**: the fraction of runs that reach the target.
* **ERT** (expected running time, Hansen et al., COCO): the evaluations of all
  runs until they reach the target (or, for runs that do not, all their
  evaluations) summed, divided by the number of successful runs; inf if none.
* **Score vs random**: (median_random - median) / (median_random - f_best):
  0 is random search's median, 1 the best known.
* **Rank-sum test**: two-sided Wilcoxon rank-sum (Mann-Whitney U) of the
  validated costs against `afsa`, Holm-corrected over the tuners of a table.
* **A12** (Vargha-Delaney): P(cost < afsa's cost) + 0.5 P(equal); 0.5 is no
  effect, > 0.5 this tuner tends to be better (lower cost).
* **Tie**: |median - afsa's median| < 2 sqrt(se^2 + se_afsa^2), with se the
  median validation SE of each side: the difference is inside the noise of
  the held-out score, whatever the test says.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats as scipy_stats

TARGET_FRACTION = 0.02
ECDF_FRACTIONS = (0.01, 0.02, 0.05, 0.1, 0.2, 0.5)
COMPARE_TO = "afsa"
RANDOM = "random"
ALPHA = 0.05


def target_cost(best: float, fraction: float = TARGET_FRACTION) -> float:
    return best + fraction * abs(best)


def quartiles(values) -> tuple:
    """(median, first quartile, third quartile) of finite values; NaNs if none."""
    values = np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    if values.size == 0:
        return (math.nan,) * 3
    q1, median, q3 = np.percentile(values, [25, 50, 75])
    return float(median), float(q1), float(q3)


def holm(p_values) -> list:
    """Holm-Bonferroni adjusted p-values, in the input order (NaN stays NaN)."""
    indexed = [(p, i) for i, p in enumerate(p_values) if p is not None and math.isfinite(p)]
    adjusted = [math.nan] * len(p_values)
    running = 0.0
    for rank, (p, i) in enumerate(sorted(indexed)):
        running = max(running, min(1.0, (len(indexed) - rank) * p))  # step-down, kept monotone
        adjusted[i] = running
    return adjusted


def a12(costs, other_costs) -> float:
    """Vargha-Delaney A12: P(cost < other) + 0.5 P(cost == other), lower cost being better."""
    x = np.asarray(costs, dtype=float)[:, None]
    y = np.asarray(other_costs, dtype=float)[None, :]
    if x.size == 0 or y.size == 0:
        return math.nan
    return float(np.mean((x < y) + 0.5 * (x == y)))


def rank_sum_p(costs, other_costs) -> float:
    """Two-sided Wilcoxon rank-sum p-value (Mann-Whitney U, scipy.stats); NaN when a side is empty."""
    if len(costs) == 0 or len(other_costs) == 0:
        return math.nan
    if np.ptp(np.concatenate([costs, other_costs])) == 0:
        return 1.0
    return float(scipy_stats.mannwhitneyu(costs, other_costs, alternative="two-sided").pvalue)


def reach_evaluations(row: dict, target: float):
    """Evaluations at the first checkpoint where the validated incumbent is <= target; None if never."""
    for mark, cost in zip(row.get("checkpoint_evals") or [], row.get("checkpoint_val_cost") or []):
        if cost is not None and cost <= target:
            return min(int(mark), int(row["evaluations"]))
    return None


def ert(rows, target: float) -> float:
    """Expected running time to ``target`` (see the module docstring)."""
    reaches = [reach_evaluations(row, target) for row in rows]
    successes = sum(r is not None for r in reaches)
    spent = sum(r if r is not None else int(row["evaluations"]) for r, row in zip(reaches, rows))
    return spent / successes if successes else math.inf


def tie(median: float, se: float, other_median: float, other_se: float) -> bool:
    """True when the difference of the medians is under twice their combined validation SE."""
    return abs(median - other_median) < 2.0 * math.hypot(se, other_se)


@dataclass
class TunerSummary:
    """One line of a table: a tuner (or reference point) on one scenario at one budget."""

    scenario: str
    budget: int
    tuner: str
    kind: str
    runs: int
    errors: int
    median: float
    q1: float
    q3: float
    best: float
    worst: float
    median_se: float
    median_gap: float
    success_rate: float
    ert: float
    score_vs_random: float
    p_holm: float
    a12: float
    verdict: str
    median_wall_s: float
    evaluations_per_s: float
    median_evaluations: float
    validation_evaluations: float
    ripple_Nmm: list
    settling_s: list
    tracking_rms_mrad: list


def per_joint(values, factor: float = 1.0) -> list:
    """A row's per-joint figures times ``factor``; a missing value (JSON null: the episode at the
    median run's gains diverged, so it has no ripple or settling) becomes NaN."""
    return [math.nan if v is None else factor * float(v) for v in values or []]


def summarize_group(scenario: str, budget: int, tuner_rows: dict, reference_rows: dict) -> list:
    """Summaries of every tuner and reference point of one (scenario, budget) table.

    ``tuner_rows`` maps tuner -> its rows (errors included); ``reference_rows``
    maps reference name -> its rows.
    """
    ok = {name: [r for r in rows if r.get("error") is None and r.get("val_cost") is not None]
          for name, rows in tuner_rows.items()}
    all_costs = [r["val_cost"] for rows in ok.values() for r in rows]
    best_known = min(all_costs) if all_costs else math.nan
    target = target_cost(best_known) if all_costs else math.nan
    random_median = quartiles([r["val_cost"] for r in ok.get(RANDOM, [])])[0]
    anchor = ok.get(COMPARE_TO, [])
    anchor_costs = np.array([r["val_cost"] for r in anchor])
    anchor_median = quartiles(anchor_costs)[0]
    anchor_se = quartiles([r.get("val_se") for r in anchor])[0]

    summaries = []
    for kind, groups in (("reference", reference_rows), ("tuner", tuner_rows)):
        for name, rows in groups.items():
            good = [r for r in rows if r.get("error") is None and r.get("val_cost") is not None]
            costs = np.array([r["val_cost"] for r in good])
            median, q1, q3 = quartiles(costs)
            se = quartiles([r.get("val_se") for r in good])[0]
            denominator = random_median - best_known
            score = (random_median - median) / denominator if denominator and math.isfinite(denominator) else math.nan
            median_row = sorted(good, key=lambda r: r["val_cost"])[(len(good) - 1) // 2] if good else {}
            is_tuner = kind == "tuner"
            summaries.append(TunerSummary(
                scenario=scenario, budget=budget, tuner=name, kind=kind, runs=len(rows),
                errors=len(rows) - len(good), median=median, q1=q1, q3=q3,
                best=float(costs.min()) if good else math.nan, worst=float(costs.max()) if good else math.nan,
                median_se=se, median_gap=quartiles([r.get("overfit_gap") for r in good])[0],
                success_rate=(float(np.mean([r["val_cost"] <= target for r in good])) if good and is_tuner
                              else math.nan),
                ert=ert(good, target) if good and is_tuner else math.nan,
                score_vs_random=score,
                p_holm=(rank_sum_p(costs, anchor_costs) if is_tuner and name != COMPARE_TO else math.nan),
                a12=a12(costs, anchor_costs) if name != COMPARE_TO and anchor else math.nan,
                verdict=_verdict(name, median, se, anchor_median, anchor_se),
                median_wall_s=quartiles([r.get("wall_s") for r in good])[0] if is_tuner else math.nan,
                evaluations_per_s=(quartiles([r["evaluations"] / r["wall_s"] for r in good if r.get("wall_s")])[0]
                                   if is_tuner else math.nan),
                median_evaluations=quartiles([r["evaluations"] for r in good])[0] if is_tuner else math.nan,
                validation_evaluations=quartiles([r.get("validation_evaluations") for r in good])[0],
                ripple_Nmm=per_joint(median_row.get("ripple_Nm"), 1e3),
                settling_s=per_joint(median_row.get("settling_s")),
                tracking_rms_mrad=per_joint(median_row.get("tracking_rms_rad"), 1e3),
            ))
    # Holm over the tuners tested against afsa in this table; the raw p was stored above.
    tested = [s for s in summaries if s.kind == "tuner" and math.isfinite(s.p_holm)]
    for summary, adjusted in zip(tested, holm([s.p_holm for s in tested])):
        summary.p_holm = adjusted
        if summary.verdict not in ("tie", "-") and adjusted >= ALPHA:
            summary.verdict = "n.s."
    return summaries


def _verdict(name, median, se, anchor_median, anchor_se) -> str:
    if name == COMPARE_TO or not all(math.isfinite(v) for v in (median, se, anchor_median, anchor_se)):
        return "-"
    if tie(median, se, anchor_median, anchor_se):
        return "tie"
    return "better" if median < anchor_median else "worse"
