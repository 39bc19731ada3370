"""Statistics of the bench tables, from rows of runs.jsonl only.

Definitions (also printed in summary.md)
---------------------------------------
* **Untuned** (:data:`UNTUNED`, the ``no-pid`` reference row): the anchor. J is
  normalised by it, so its cost is 1 on every draw.
* **Better than untuned?**: per tuner, the paired differences d_s = J_s - J_untuned
  over seeds (the held-out draws do not depend on the seed, so the one untuned row
  pairs with every seed; a row of the same seed is used where there is one), tested
  by a two-sided Wilcoxon signed-rank test; a fixed-gain reference row is tested on
  its per-draw differences against the untuned row's, on the same draws. The p-values
  of a table are Holm-corrected together. *better*/*worse*: the corrected p < ALPHA
  and the median difference below/above 0; **tie**: the test does not reject. There
  is no other tie rule.
* **Effect**: the median of the paired differences, with its bootstrap CI.
* **Bootstrap CI**: percentile bootstrap (``BOOTSTRAP_RESAMPLES`` resamples, generator
  seeded with ``BOOTSTRAP_SEED``: the same rows give the same bits) of a median, at
  ``CONFIDENCE``.
* **Omnibus**: Friedman over seeds (blocks) when every tuner of a table has the same
  seeds, else Kruskal-Wallis; with two tuners the pairwise test is the omnibus.
* **All pairs**: two-sided signed-rank over the common seeds (Friedman design) or
  rank-sum (Mann-Whitney U) otherwise, Holm-corrected over the k(k-1)/2 pairs.
* **Mean rank** (critical-difference diagram, Demsar 2006): rank 1 = lowest cost, within
  each seed (Friedman design) or over the pooled runs (Kruskal-Wallis design), ties
  averaged. *Cliques*: runs of tuners adjacent in mean rank with no pair among them
  differing after Holm. The Nemenyi critical difference
  q_alpha sqrt(k(k+1)/(6N)) is drawn for the Friedman design.
* **Smallest attainable p**: two-sided exact signed-rank over n nonzero differences
  2^(1-n); rank-sum of n1 against n2, 2 / C(n1+n2, n1). Times the size of its Holm
  family, it says whether a table's seeds can reach significance at all.
* **Diverged draw**: a held-out draw whose cost is a divergence cost
  (`fj_gym.task.metrics.is_divergence_cost`): every finished run costs less than
  J_CAP + ¼ (J_CAP = COST_CAP), every diverged one J_CAP + 1 − ½ (t_diverged / T) ≥ J_CAP + ½.
* **Single-draw shift**: max_i |mean of the draws without draw i - mean of all draws|
  = max_i |x_i - mean| / (n - 1), the most one draw moves a row's validated mean;
  compared with the seed-to-seed IQR of the row's tuner and budget.
* **Best known** (`BestKnown`): the lowest validated cost of a documented long run
  (``fj-bench report DIR --best-known LONG_DIR``: its rows, their final incumbents
  validated on the same held-out draws), with that row's SE.
* **Target**: with a best known J*, the cost that closes ``TABLE_GAP_FRACTION`` (half) of
  the gap from untuned: f_t = J_untuned - 0.5 (J_untuned - J*); the target ladder
  (`gap_targets`) closes 25, 50, 75 and 90% of it. Without one, within
  ``TARGET_FRACTION`` (2%) of the best validated cost any tuner reached in the table:
  f_t = f_best + 0.02 |f_best| (a weaker reference: it is the table's own best).
* **Reach**: a run reaches a target at the first checkpoint at which the validated
  cost of its incumbent is <= the target; reach times are resolved at checkpoints only.
* **Success rate**: the fraction of runs that reach the target.
* **ERT** (expected running time, Hansen et al., COCO): the evaluations of all
  runs until they reach the target (or, for runs that do not, all their
  evaluations) summed, divided by the number of successful runs; inf if none.
  Across the budgets of a plan (`ladder_ert`), a seed's run reaches a target at the
  smallest budget whose row reaches it, after that row's evaluations to its checkpoint
  (an anytime run: the checkpoint; a run of its own: its budget); one that never does
  counts the largest budget's evaluations.
* **Score vs untuned**: (J_untuned - median) / (J_untuned - J*), J* the best known (or,
  without one, the best validated cost of the table): 0 is untuned, 1 the best, below 0
  worse than untuned: the fraction of the gap closed.
* **A12** (Vargha-Delaney) vs untuned: P(cost < untuned) + 0.5 P(equal) over seeds
  (over draws for a reference row); 0.5 is no effect, > 0.5 better than untuned.
"""
from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass, field
from itertools import combinations

import numpy as np
from scipy import stats as scipy_stats

from ..task.metrics import is_divergence_cost

TARGET_FRACTION = 0.02
ECDF_FRACTIONS = (0.01, 0.02, 0.05, 0.1, 0.2, 0.5)
#: the target ladder: these fractions of the gap from untuned to the best known J closed
GAP_FRACTIONS = (0.25, 0.5, 0.75, 0.9)
#: the target of a table's success and ERT columns when there is a best known J
TABLE_GAP_FRACTION = 0.5
#: The reference row every tuner is tested against: the name plans.REFERENCES scores the zero-gain point under.
UNTUNED = "no-pid"
ALPHA = 0.05
CONFIDENCE = 0.95
BOOTSTRAP_RESAMPLES = 10_000
BOOTSTRAP_SEED = 20_060_101  # any fixed seed: only the determinism of the CIs matters


def target_cost(best: float, fraction: float = TARGET_FRACTION) -> float:
    return best + fraction * abs(best)


@dataclass(frozen=True)
class BestKnown:
    """The best known validated J of a scenario: the lowest of a long run's rows (see the docstring)."""

    scenario: str
    cost: float
    se: float
    tuner: str
    seed: int
    budget: int
    source: str  # the folder of the long run


def best_known_costs(rows, source: str = "") -> dict:
    """scenario -> `BestKnown`: the lowest validated cost of the tuner rows of each scenario."""
    best = {}
    for row in good_rows(rows):
        if row.get("kind") == "tuner" and (row["scenario"] not in best or row["val_cost"] < best[row["scenario"]].cost):
            best[row["scenario"]] = BestKnown(row["scenario"], float(row["val_cost"]), float(row.get("val_se") or math.nan),
                                              row["tuner"], int(row["seed"]), int(row["budget"]), source)
    return best


def gap_targets(untuned: float, best: float, fractions=GAP_FRACTIONS) -> list:
    """The costs that close each fraction of the gap from ``untuned`` to ``best``."""
    return [untuned - fraction * (untuned - best) for fraction in fractions]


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


def ladder_ert(rows, target: float) -> tuple:
    """(ERT, successful seeds, seeds) of one tuner's rows at every budget of a plan (one scenario), to
    ``target``, on the budget ladder (see the module docstring)."""
    by_seed = defaultdict(dict)
    for row in good_rows(rows):
        by_seed[row["seed"]][int(row["budget"])] = row
    spent, successes = 0, 0
    for ladder in by_seed.values():
        reach = next((r for r in (reach_evaluations(ladder[b], target) for b in sorted(ladder)) if r is not None), None)
        successes += reach is not None
        spent += reach if reach is not None else int(ladder[max(ladder)]["evaluations"])
    return (spent / successes if successes else math.inf), successes, len(by_seed)




def per_joint(values, factor: float = 1.0) -> list:
    """A row's per-joint figures times ``factor``; a missing value (JSON null: the episode at the
    median run's gains diverged, so it has no ripple or settling) becomes NaN."""
    return [math.nan if v is None else factor * float(v) for v in values or []]


def good_rows(rows) -> list:
    """The rows that finished with a validated cost (error rows carry none)."""
    return [r for r in rows if r.get("error") is None and r.get("val_cost") is not None]


# ------------------------------------------------------------- tests and CIs
def signed_rank_p(differences) -> float:
    """Two-sided Wilcoxon signed-rank p of paired differences (``scipy.stats.wilcoxon``, zeros dropped).

    1.0 when every difference is 0: there is nothing to rank, so the test cannot reject. NaN when
    there are no differences."""
    differences = np.asarray(differences, dtype=float)
    if differences.size == 0:
        return math.nan
    if not np.any(differences != 0):
        return 1.0
    return float(scipy_stats.wilcoxon(differences).pvalue)


def smallest_signed_rank_p(n: int) -> float:
    """The smallest two-sided exact signed-rank p over ``n`` nonzero differences: 2^(1-n) (all one sign)."""
    return min(1.0, 2.0 ** (1 - n)) if n >= 1 else math.nan


def smallest_rank_sum_p(n_first: int, n_second: int) -> float:
    """The smallest two-sided exact rank-sum p of ``n_first`` against ``n_second`` values: 2 / C(n1+n2, n1)."""
    if n_first < 1 or n_second < 1:
        return math.nan
    return min(1.0, 2.0 / math.comb(n_first + n_second, n_first))


def _finite(values) -> np.ndarray:
    return np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=float)


def _percentile_interval(resampled: np.ndarray) -> tuple:
    tail = 50.0 * (1.0 - CONFIDENCE)
    low, high = np.percentile(resampled, [tail, 100.0 - tail])
    return float(low), float(high)


def bootstrap_median_ci(values) -> tuple:
    """Percentile bootstrap CI (``CONFIDENCE``) of the median of the finite ``values``; NaNs under 2 values.

    The generator is seeded with ``BOOTSTRAP_SEED`` on every call: the same values give the same bits."""
    return bootstrap_ci(values, np.median)


def iqm(values, axis=None):
    """Interquartile mean (Agarwal et al. 2021, rliable): the mean of the middle half, 25% trimmed
    from each end (``scipy.stats.trim_mean``)."""
    return scipy_stats.trim_mean(np.asarray(values, dtype=float), 0.25, axis=axis)


def bootstrap_ci(values, statistic=np.median) -> tuple:
    """Percentile bootstrap CI (``CONFIDENCE``) of ``statistic(sample, axis=1)`` over the finite
    ``values`` (resampled with replacement, generator seeded with ``BOOTSTRAP_SEED``); NaNs under 2."""
    values = _finite(values)
    if values.size < 2:
        return math.nan, math.nan
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    picks = rng.integers(0, values.size, size=(BOOTSTRAP_RESAMPLES, values.size))
    return _percentile_interval(statistic(values[picks], axis=1))


def bootstrap_median_difference_ci(first, second) -> tuple:
    """Percentile bootstrap CI of median(first) - median(second), the two resampled independently."""
    first, second = _finite(first), _finite(second)
    if first.size < 2 or second.size < 2:
        return math.nan, math.nan
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    first_picks = rng.integers(0, first.size, size=(BOOTSTRAP_RESAMPLES, first.size))
    second_picks = rng.integers(0, second.size, size=(BOOTSTRAP_RESAMPLES, second.size))
    return _percentile_interval(np.median(first[first_picks], axis=1) - np.median(second[second_picks], axis=1))


# ------------------------------------------------------------ per-draw figures
def diverged_draws(row: dict):
    """How many held-out draws of ``row`` cost the divergence penalty (`is_divergence_cost`); None
    when the row keeps no per-draw costs."""
    costs = row.get("val_costs")
    if costs is None:
        return None
    return int(sum(c is not None and is_divergence_cost(c) for c in costs))


def draw_median(row: dict) -> float:
    """The median over held-out draws of ``row``'s cost (beside ``val_cost``, their mean); NaN if none kept."""
    return quartiles(row.get("val_costs") or [])[0]


def largest_single_draw_shift(costs) -> float:
    """The most that leaving one draw out moves the mean of ``costs``: max_i |x_i - mean| / (n - 1)."""
    costs = _finite(costs)
    if costs.size < 2:
        return math.nan
    return float(np.max(np.abs(costs - costs.mean())) / (costs.size - 1))


@dataclass(frozen=True)
class DrawInfluence:
    """A row whose validated mean one held-out draw moves by more than its tuner's seed-to-seed IQR."""

    tuner: str
    budget: int
    seed: int
    shift: float
    seed_iqr: float


def rows_moved_by_one_draw(rows) -> list:
    """The rows of one tuner and budget where one draw moves the validated mean by more than the
    seed-to-seed IQR of their ``val_cost`` (leave-one-draw-out; rows without per-draw costs skipped).
    A tuner with fewer than 2 finished seeds has no seed-to-seed spread to compare with: none."""
    rows = good_rows(rows)
    if len(rows) < 2:
        return []
    median, q1, q3 = quartiles([r["val_cost"] for r in rows])
    iqr = q3 - q1
    moved = []
    for row in rows:
        shift = largest_single_draw_shift(row.get("val_costs") or [])
        if math.isfinite(shift) and shift > iqr:
            moved.append(DrawInfluence(row["tuner"], int(row["budget"]), int(row["seed"]), shift, iqr))
    return moved


# ---------------------------------------------------------- against untuned
@dataclass(frozen=True)
class UntunedTest:
    """A "better than untuned?" test before correction: the paired differences (cost - untuned)."""

    over: str  # what the differences run over: "seeds" (a tuner) or "draws" (a fixed-gain reference)
    n: int
    difference: float  # median difference; below 0 = better than untuned
    ci_low: float
    ci_high: float
    a12: float
    p: float


def untuned_differences(kind: str, rows, untuned_rows):
    """(over, paired differences cost - untuned) of one tuner's or reference's finished rows, or None.

    A tuner pairs each seed with the untuned row of that seed, or with the one untuned row when there is
    one (the held-out draws do not depend on the seed); a reference pairs its per-draw costs with the
    untuned row's on the same draws. Rows scored on another number of draws than untuned are left out."""
    if not rows or not untuned_rows:
        return None
    by_seed = {r["seed"]: r for r in untuned_rows}
    if kind == "reference":
        own, base = rows[0].get("val_costs") or [], untuned_rows[0].get("val_costs") or []
        if not own or len(own) != len(base):
            return None
        return "draws", np.asarray(own, dtype=float) - np.asarray(base, dtype=float)
    differences = []
    for row in rows:
        base = by_seed.get(row["seed"], untuned_rows[0] if len(untuned_rows) == 1 else None)
        if base is not None and base.get("val_n_draws") == row.get("val_n_draws"):
            differences.append(row["val_cost"] - base["val_cost"])
    return ("seeds", np.asarray(differences, dtype=float)) if differences else None


def untuned_test(kind: str, rows, untuned_rows):
    """The signed-rank test of :func:`untuned_differences`, its median effect and bootstrap CI; None
    when there is nothing to pair."""
    paired = untuned_differences(kind, rows, untuned_rows)
    if paired is None:
        return None
    over, differences = paired
    low, high = bootstrap_median_ci(differences)
    return UntunedTest(over=over, n=int(differences.size), difference=float(np.median(differences)),
                       ci_low=low, ci_high=high, a12=float(np.mean((differences < 0) + 0.5 * (differences == 0))),
                       p=signed_rank_p(differences))


def verdict(p_holm: float, difference: float) -> str:
    """"better"/"worse" (than the other side) when the corrected test rejects, "tie" when it does not."""
    if not math.isfinite(p_holm):
        return "-"
    if p_holm >= ALPHA:
        return "tie"
    return "better" if difference < 0 else "worse" if difference > 0 else "differ"


# --------------------------------------------------------------- table lines
@dataclass
class TunerSummary:
    """One line of a table: a tuner (or reference point) on one scenario at one budget.

    Costs J are validated costs (mean over the held-out draws of each row); medians, quartiles and
    their CIs run over seeds. ``verdict`` answers "better than untuned?" (see the module docstring)."""

    scenario: str
    budget: int
    tuner: str
    kind: str
    runs: int
    errors: int
    median_evaluations: float
    median_cpu_s: float  # [s] process CPU seconds per row, all processes; NaN where no row records it
    cpu_s_rows: int  # rows that record cpu_s
    median_episodes: float
    episodes_rows: int
    median: float
    q1: float
    q3: float
    median_ci_low: float
    median_ci_high: float
    draw_median: float  # median over seeds of each row's median over draws
    diverged_draws: int  # draws costing the divergence penalty, summed over rows
    draws: int  # held-out draws kept per-draw, summed over rows
    best: float
    worst: float
    median_se: float
    median_gap: float
    success_rate: float
    ert: float
    score_vs_untuned: float
    untuned_over: str
    untuned_difference: float
    untuned_difference_ci_low: float
    untuned_difference_ci_high: float
    a12: float
    p_raw: float
    p_holm: float
    verdict: str
    max_draw_shift: float  # the most one draw moves any row's validated mean
    seed_iqr: float  # q3 - q1
    median_wall_s: float  # [s] secondary: it measures the machine as much as the tuner
    ripple_Nmm: list = field(default_factory=list)
    settling_s: list = field(default_factory=list)
    tracking_rms_mrad: list = field(default_factory=list)


def present_median(rows, name: str) -> tuple:
    """(median of field ``name`` over the rows that record it, how many do); NaN when none does."""
    values = [r[name] for r in rows if r.get(name) is not None]
    return quartiles(values)[0], len(values)


def _summary(scenario, budget, name, kind, rows, untuned_rows, best_known, target) -> TunerSummary:
    good = good_rows(rows)
    costs = np.array([r["val_cost"] for r in good])
    median, q1, q3 = quartiles(costs)
    low, high = bootstrap_median_ci(costs)
    untuned_cost = quartiles([r["val_cost"] for r in untuned_rows])[0]
    gap_to_best = untuned_cost - best_known
    test = untuned_test(kind, good, untuned_rows) if name != UNTUNED else None
    median_row = sorted(good, key=lambda r: r["val_cost"])[(len(good) - 1) // 2] if good else {}
    is_tuner = kind == "tuner"
    cpu, cpu_rows = present_median(good, "cpu_s")
    episodes, episode_rows = present_median(good, "episodes")
    diverged = [diverged_draws(r) for r in good]
    shifts = [largest_single_draw_shift(r.get("val_costs") or []) for r in good]
    return TunerSummary(
        scenario=scenario, budget=budget, tuner=name, kind=kind, runs=len(rows), errors=len(rows) - len(good),
        median_evaluations=quartiles([r["evaluations"] for r in good])[0] if is_tuner else math.nan,
        median_cpu_s=cpu, cpu_s_rows=cpu_rows, median_episodes=episodes, episodes_rows=episode_rows,
        median=median, q1=q1, q3=q3, median_ci_low=low, median_ci_high=high,
        draw_median=quartiles([draw_median(r) for r in good])[0],
        diverged_draws=sum(d for d in diverged if d is not None),
        draws=sum(len(r["val_costs"]) for r, d in zip(good, diverged) if d is not None),
        best=float(costs.min()) if good else math.nan, worst=float(costs.max()) if good else math.nan,
        median_se=quartiles([r.get("val_se") for r in good])[0],
        median_gap=quartiles([r.get("overfit_gap") for r in good])[0],
        success_rate=float(np.mean([r["val_cost"] <= target for r in good])) if good and is_tuner else math.nan,
        ert=ert(good, target) if good and is_tuner else math.nan,
        score_vs_untuned=(untuned_cost - median) / gap_to_best if gap_to_best > 0 else math.nan,
        untuned_over=test.over if test else "", untuned_difference=test.difference if test else math.nan,
        untuned_difference_ci_low=test.ci_low if test else math.nan,
        untuned_difference_ci_high=test.ci_high if test else math.nan,
        a12=test.a12 if test else math.nan, p_raw=test.p if test else math.nan, p_holm=math.nan, verdict="-",
        max_draw_shift=max((s for s in shifts if math.isfinite(s)), default=math.nan), seed_iqr=q3 - q1,
        median_wall_s=quartiles([r.get("wall_s") for r in good])[0] if is_tuner else math.nan,
        ripple_Nmm=per_joint(median_row.get("ripple_Nm"), 1e3),
        settling_s=per_joint(median_row.get("settling_s")),
        tracking_rms_mrad=per_joint(median_row.get("tracking_rms_rad"), 1e3),
    )


def summarize_group(scenario: str, budget: int, tuner_rows: dict, reference_rows: dict,
                    known: BestKnown | None = None) -> list:
    """Summaries of every tuner and reference point of one (scenario, budget) table.

    ``tuner_rows`` maps tuner -> its rows (errors included); ``reference_rows``
    maps reference name -> its rows; ``known`` the scenario's best known J (None: the
    table's best stands in). The "better than untuned?" p-values of the
    table are Holm-corrected together and give each line its verdict.
    """
    all_costs = [r["val_cost"] for rows in tuner_rows.values() for r in good_rows(rows)]
    untuned_rows = good_rows(reference_rows.get(UNTUNED, []))
    if known is not None and untuned_rows:
        best_known = known.cost
        target = gap_targets(quartiles([r["val_cost"] for r in untuned_rows])[0], known.cost, (TABLE_GAP_FRACTION,))[0]
    else:
        best_known = min(all_costs) if all_costs else math.nan
        target = target_cost(best_known) if all_costs else math.nan
    summaries = [_summary(scenario, budget, name, kind, rows, untuned_rows, best_known, target)
                 for kind, groups in (("reference", reference_rows), ("tuner", tuner_rows))
                 for name, rows in groups.items()]
    tested = [s for s in summaries if math.isfinite(s.p_raw)]
    for summary, adjusted in zip(tested, holm([s.p_raw for s in tested])):
        summary.p_holm = adjusted
        summary.verdict = verdict(adjusted, summary.untuned_difference)
    return summaries


# ---------------------------------------------------- tuners against each other
@dataclass
class PairComparison:
    """Two tuners of a table: median difference of costs (first - second), its CI and the test."""

    first: str
    second: str
    difference: float
    ci_low: float
    ci_high: float
    p: float
    p_holm: float = math.nan

    @property
    def result(self) -> str:
        """The better tuner's name after Holm, "tie" when the test does not reject."""
        outcome = verdict(self.p_holm, self.difference)
        return {"better": self.first, "worse": self.second}.get(outcome, outcome)


@dataclass
class TableComparison:
    """The omnibus test, all pairs, mean ranks and power of the tuners of one (scenario, budget) table."""

    scenario: str
    budget: int
    tuners: list  # by mean rank, best first
    design: str  # "friedman" (every tuner on the same seeds) or "kruskal-wallis"
    seeds: dict  # tuner -> number of finished seeds
    omnibus_test: str
    omnibus_statistic: float
    omnibus_p: float
    pairs: list
    mean_ranks: dict
    cliques: list  # tuples of tuners, adjacent in mean rank, no pair of which differs after Holm
    nemenyi_cd: float  # NaN outside the Friedman design
    smallest_pair_p: float  # the smallest pairwise p these seeds can give, before Holm


def _cost_groups(tuner_rows: dict) -> dict:
    """tuner -> {seed: validated cost} of its finished rows, tuners without any left out."""
    groups = {name: {r["seed"]: float(r["val_cost"]) for r in good_rows(rows)} for name, rows in tuner_rows.items()}
    return {name: costs for name, costs in groups.items() if costs}


def _omnibus(design: str, matrix: list) -> tuple:
    """(test name, statistic, p) over the tuners' cost lists (rows of ``matrix``, aligned by seed for Friedman)."""
    if len(matrix) < 2:
        return "none (one tuner)", math.nan, math.nan
    if len(matrix) == 2:
        if design == "friedman":
            return "signed-rank (two tuners)", math.nan, signed_rank_p(np.subtract(*matrix))
        return "rank-sum (two tuners)", math.nan, rank_sum_p(*matrix)
    name = "Friedman" if design == "friedman" else "Kruskal-Wallis"
    if design == "friedman":
        tied = bool(np.all(np.ptp(np.array(matrix), axis=0) == 0))
    else:
        tied = bool(np.ptp(np.concatenate(matrix)) == 0)
    if tied:  # every tuner equal (within every seed for Friedman): nothing to rank, the test cannot reject
        return name, 0.0, 1.0
    result = scipy_stats.friedmanchisquare(*matrix) if design == "friedman" else scipy_stats.kruskal(*matrix)
    return name, float(result.statistic), float(result.pvalue)


def _pair(design: str, first: str, second: str, groups: dict) -> PairComparison:
    if design == "friedman":
        differences = np.array([groups[first][s] - groups[second][s] for s in sorted(groups[first])])
        low, high = bootstrap_median_ci(differences)
        return PairComparison(first, second, float(np.median(differences)), low, high, signed_rank_p(differences))
    a, b = list(groups[first].values()), list(groups[second].values())
    low, high = bootstrap_median_difference_ci(a, b)
    return PairComparison(first, second, float(np.median(a) - np.median(b)), low, high, rank_sum_p(a, b))


def mean_ranks(design: str, names: list, matrix: list) -> dict:
    """Mean rank of each tuner, 1 = lowest cost, ties averaged: within each seed (Friedman) or pooled."""
    if not names:
        return {}
    if design == "friedman":
        ranks = scipy_stats.rankdata(np.array(matrix), axis=0)
        return {name: float(r) for name, r in zip(names, ranks.mean(axis=1))}
    pooled = scipy_stats.rankdata(np.concatenate(matrix))
    bounds = np.cumsum([0] + [len(costs) for costs in matrix])
    return {name: float(pooled[bounds[i]:bounds[i + 1]].mean()) for i, name in enumerate(names)}


def nemenyi_critical_difference(k: int, n: int) -> float:
    """Nemenyi CD = q_alpha sqrt(k(k+1)/(6n)) (Demsar 2006), q_alpha the studentized range at ALPHA over sqrt 2."""
    if k < 2 or n < 1:
        return math.nan
    q_alpha = float(scipy_stats.studentized_range.ppf(1.0 - ALPHA, k, np.inf)) / math.sqrt(2.0)
    return q_alpha * math.sqrt(k * (k + 1) / (6.0 * n))


def cliques(ordered: list, pairs: list) -> list:
    """Maximal runs of tuners adjacent in ``ordered`` (by mean rank) of which no pair differs after Holm."""
    differs = {frozenset((p.first, p.second)) for p in pairs if math.isfinite(p.p_holm) and p.p_holm < ALPHA}
    found, last_end = [], 0
    for start in range(len(ordered)):
        end = start
        while end + 1 < len(ordered) and not any(frozenset((ordered[i], ordered[end + 1])) in differs
                                                 for i in range(start, end + 1)):
            end += 1
        if end > start and end + 1 > last_end:
            found.append(tuple(ordered[start:end + 1]))
            last_end = end + 1
    return found


def smallest_pair_p(design: str, groups: dict) -> float:
    """The smallest unadjusted pairwise p these seeds can give (exact signed-rank or rank-sum)."""
    counts = [len(costs) for costs in groups.values()]
    if len(counts) < 2:
        return math.nan
    if design == "friedman":
        return smallest_signed_rank_p(counts[0])
    return min(smallest_rank_sum_p(a, b) for a, b in combinations(counts, 2))


def compare_tuners(scenario: str, budget: int, tuner_rows: dict) -> TableComparison:
    """Omnibus test, all pairs with Holm, mean ranks, cliques and Nemenyi CD of one table's tuners."""
    groups = _cost_groups(tuner_rows)
    names = list(groups)
    seed_sets = {frozenset(costs) for costs in groups.values()}
    design = "friedman" if len(seed_sets) == 1 and len(next(iter(seed_sets))) >= 2 else "kruskal-wallis"
    matrix = [[groups[name][s] for s in sorted(groups[name])] for name in names]
    test, statistic, p = _omnibus(design, matrix)
    pairs = [_pair(design, a, b, groups) for a, b in combinations(names, 2)]
    for pair, adjusted in zip(pairs, holm([pair.p for pair in pairs])):
        pair.p_holm = adjusted
    ranks = mean_ranks(design, names, matrix)
    ordered = sorted(names, key=lambda name: (ranks[name], name))
    seeds = len(matrix[0]) if matrix else 0
    return TableComparison(
        scenario=scenario, budget=budget, tuners=ordered, design=design,
        seeds={name: len(groups[name]) for name in ordered}, omnibus_test=test, omnibus_statistic=statistic,
        omnibus_p=p, pairs=pairs, mean_ranks=ranks, cliques=cliques(ordered, pairs),
        nemenyi_cd=nemenyi_critical_difference(len(names), seeds) if design == "friedman" else math.nan,
        smallest_pair_p=smallest_pair_p(design, groups))


def smallest_untuned_p(summaries) -> tuple:
    """(the smallest "better than untuned?" p the tuners' seeds can give in one table, the number of tests
    Holm corrects it over); (NaN, tests) when no tuner is tested."""
    tested = [s for s in summaries if math.isfinite(s.p_raw)]
    seeds = [s.runs - s.errors for s in tested if s.kind == "tuner"]
    return (smallest_signed_rank_p(max(seeds)) if seeds else math.nan), len(tested)
