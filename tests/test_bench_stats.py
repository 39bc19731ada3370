"""The bench report's statistics on synthetic rows of runs.jsonl (no simulation; each test well under a second
but the two that write a report's plots)."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy import stats as scipy_stats

from fj_gym.bench import plans, stats
from fj_gym.bench.report import build_report, group_rows, markdown, provenance_warnings
from fj_gym.bench.storage import RUNS_FILE
from fj_gym.task.metrics import COST_CAP, diverged_cost

DRAWS = 8
COMMIT = "a" * 40


def row(tuner, seed, cost, kind="tuner", budget=50, spread=0.01, **extra):
    """A finished row whose per-draw costs spread evenly around ``cost`` (their mean is ``cost``)."""
    offsets = spread * np.linspace(-1.0, 1.0, DRAWS)
    costs = list(cost + offsets)
    record = {"plan": "synthetic", "kind": kind, "tuner": tuner, "scenario": "toy", "seed": seed,
              "budget": 0 if kind == "reference" else budget, "error": None, "val_cost": float(np.mean(costs)),
              "val_costs": costs, "val_n_draws": DRAWS, "val_se": 0.003, "evaluations": 0 if kind == "reference"
              else budget, "wall_s": 2.0, "git_commit": COMMIT, "git_dirty": False, "checkpoint_evals": [budget],
              "checkpoint_val_cost": [float(np.mean(costs))], "best_gains_unit": [0.5, 0.5, 0.5]}
    record.update(extra)
    return record


def untuned():
    return row(stats.UNTUNED, 0, 1.0, kind="reference", spread=0.0)


def table(rows):
    ((scenario, budget), (tuner_rows, reference_rows)), = group_rows(rows).items()
    return stats.summarize_group(scenario, budget, tuner_rows, reference_rows), \
        stats.compare_tuners(scenario, budget, tuner_rows)


def by_name(summaries):
    return {s.tuner: s for s in summaries}


def test_untuned_is_the_zero_gain_reference_of_the_plans():
    assert plans.REFERENCES[stats.UNTUNED].per_axis is None
    assert list(plans.REFERENCES[stats.UNTUNED].gains(3)) == [0.0, 0.0, 0.0]


def test_a_tuner_clearly_better_than_untuned_is_better_and_one_clearly_worse_is_worse():
    rows = [untuned()] + [row("good", s, 0.8 + 0.01 * s) for s in range(8)] \
        + [row("bad", s, 1.3 + 0.01 * s) for s in range(8)]
    summaries, _ = table(rows)
    good, bad = by_name(summaries)["good"], by_name(summaries)["bad"]
    assert good.verdict == "better" and good.p_holm < stats.ALPHA
    assert good.untuned_difference == pytest.approx(-0.165)
    assert good.untuned_difference_ci_high < 0 < bad.untuned_difference_ci_low
    assert bad.verdict == "worse" and good.a12 == 1.0 and bad.a12 == 0.0
    assert by_name(summaries)[stats.UNTUNED].verdict == "-"  # the anchor is not tested against itself


def test_a_tuner_no_different_from_untuned_is_a_tie():
    rows = [untuned()] + [row("same", s, 1.0, spread=0.0) for s in range(8)] \
        + [row("noisy", s, 1.0 + 0.05 * (-1) ** s * (s + 1)) for s in range(8)]
    summaries, _ = table(rows)
    assert by_name(summaries)["same"].verdict == "tie" and by_name(summaries)["same"].p_raw == 1.0
    assert by_name(summaries)["noisy"].verdict == "tie"


def test_a_reference_point_is_tested_on_its_draws_against_untuned():
    rows = [untuned(), row("paper-gains", 0, 1.2, kind="reference"), row("tuner", 0, 0.9)]
    summary = by_name(table(rows)[0])["paper-gains"]
    assert summary.untuned_over == "draws" and summary.verdict == "worse"
    assert summary.p_raw == pytest.approx(scipy_stats.wilcoxon(np.array(rows[1]["val_costs"]) - 1.0).pvalue)


def test_identical_tuners_tie_and_a_clearly_separated_one_differs_from_them():
    rows = [untuned()] + [row(name, s, 1.0 + 0.01 * s) for name in ("afsa", "random") for s in range(8)] \
        + [row("de", s, 0.7 + 0.01 * s) for s in range(8)]
    _, comparison = table(rows)
    assert comparison.design == "friedman" and comparison.omnibus_test == "Friedman"
    assert comparison.omnibus_p < stats.ALPHA
    pairs = {(p.first, p.second): p for p in comparison.pairs}
    assert pairs[("afsa", "random")].result == "tie" and pairs[("afsa", "random")].p == 1.0
    assert pairs[("afsa", "de")].result == "de" and pairs[("de", "random")].result == "de"
    assert comparison.tuners[0] == "de" and comparison.mean_ranks["de"] == 1.0
    assert comparison.cliques == [("afsa", "random")]
    assert math.isfinite(comparison.nemenyi_cd)


def test_identical_tuners_alone_give_an_omnibus_that_does_not_reject():
    rows = [row(name, s, 1.0 + 0.01 * s) for name in ("a", "b", "c") for s in range(5)]
    _, comparison = table(rows)
    assert comparison.omnibus_p == 1.0 and all(p.result == "tie" for p in comparison.pairs)
    assert comparison.cliques == [("a", "b", "c")]


def test_unequal_seeds_use_kruskal_wallis_and_rank_sums():
    rows = [row("a", s, 1.0 + 0.01 * s) for s in range(6)] + [row("b", s, 0.5 + 0.01 * s) for s in range(5)] \
        + [row("c", s, 2.0 + 0.01 * s) for s in range(6)]
    _, comparison = table(rows)
    assert comparison.design == "kruskal-wallis" and comparison.omnibus_test == "Kruskal-Wallis"
    a = [r["val_cost"] for r in rows if r["tuner"] == "a"]
    b = [r["val_cost"] for r in rows if r["tuner"] == "b"]
    pair = next(p for p in comparison.pairs if (p.first, p.second) == ("a", "b"))
    assert pair.p == pytest.approx(scipy_stats.mannwhitneyu(a, b).pvalue)
    assert comparison.smallest_pair_p == stats.smallest_rank_sum_p(6, 6)  # a against c
    assert math.isnan(comparison.nemenyi_cd)


def test_smallest_attainable_p_values_are_those_of_the_exact_tests():
    assert stats.smallest_signed_rank_p(5) == scipy_stats.wilcoxon(np.arange(1.0, 6.0)).pvalue == 2 ** -4
    # the "smallest two-sided rank-sum p at n = 5 is 0.0079"
    assert stats.smallest_rank_sum_p(5, 5) == pytest.approx(scipy_stats.mannwhitneyu(range(5), range(5, 10)).pvalue)
    assert stats.smallest_rank_sum_p(5, 5) == pytest.approx(0.0079, abs=1e-4)


def test_the_nemenyi_critical_difference_is_demsars():
    # Demsar (2006), Table 5(a): q_0.05 = 2.569 for k = 4; CD = q sqrt(k(k+1)/(6N))
    assert stats.nemenyi_critical_difference(4, 10) == pytest.approx(2.569 * math.sqrt(20 / 60), rel=1e-3)


def test_bootstrap_cis_are_deterministic_and_hold_the_median():
    values = [0.9, 1.1, 1.0, 1.3, 0.7, 1.05, 0.95]
    low, high = stats.bootstrap_median_ci(values)
    assert (low, high) == stats.bootstrap_median_ci(values)  # same values, same bits
    assert low <= float(np.median(values)) <= high and low < high
    assert all(math.isnan(v) for v in stats.bootstrap_median_ci([1.0]))


def test_diverged_draws_and_the_median_over_draws():
    diverged = row("cmaes", 0, 1.0)
    diverged["val_costs"][:3] = [diverged_cost(s) for s in (0.0, 0.5, 1.0)]
    diverged["val_cost"] = float(np.mean(diverged["val_costs"]))
    assert stats.diverged_draws(diverged) == 3 and stats.diverged_draws(row("cmaes", 1, 1.0)) == 0
    assert stats.diverged_draws({"val_cost": 1.0}) is None  # a row without per-draw costs
    summary = by_name(table([diverged, row("cmaes", 1, 1.0)])[0])["cmaes"]
    assert summary.diverged_draws == 3 and summary.draws == 2 * DRAWS
    assert stats.draw_median(diverged) < 2.0 < diverged["val_cost"]


def test_one_diverged_draw_of_128_moves_a_mean_by_at_most_the_bounded_penalty():
    rng = np.random.default_rng(29)
    bound = (COST_CAP + 1.0 - 1.0) / 128  # against the same draw at the untuned J = 1
    for _ in range(20):
        costs = list(rng.uniform(0.8, COST_CAP, 128))  # finished draws, any of them up to the cap
        at_untuned = costs[:-1] + [1.0]
        one_diverged = costs[:-1] + [diverged_cost(rng.uniform(0.0, 1.0))]
        shift = np.mean(one_diverged) - np.mean(at_untuned)
        assert 0.0 < shift <= bound + 1e-12
        assert stats.diverged_draws({"val_costs": one_diverged}) == 1
        assert stats.diverged_draws({"val_costs": costs}) == 0  # a finished draw at the cap is not diverged
        # whichever finished draw it replaces: at most (J_CAP + 1 - the lowest finished J) / 128
        low = min(costs[:-1])
        assert stats.largest_single_draw_shift(one_diverged) <= (COST_CAP + 1.0 - low) / 127 + 1e-12


def test_one_draw_moving_a_mean_beyond_the_seed_iqr_is_found():
    costs = [1.0, 1.2, 0.9, 1.1, 5.0]
    brute_force = max(abs(np.mean(np.delete(costs, i)) - np.mean(costs)) for i in range(len(costs)))
    assert stats.largest_single_draw_shift(costs) == pytest.approx(brute_force)
    steady = [row("pso", s, 1.0 + 0.1 * s) for s in range(5)]
    assert stats.rows_moved_by_one_draw(steady) == []
    outlier = dict(steady[2], val_costs=steady[2]["val_costs"][:-1] + [50.0])
    moved = stats.rows_moved_by_one_draw(steady[:2] + [outlier] + steady[3:])
    assert [(m.tuner, m.seed) for m in moved] == [("pso", 2)] and moved[0].shift > moved[0].seed_iqr


def test_mixed_commits_and_dirty_trees_are_flagged_and_one_clean_commit_is_not():
    clean = [row("a", s, 1.0) for s in range(3)]
    assert provenance_warnings(clean) == []
    mixed = clean + [row("a", 3, 1.0, git_commit="b" * 40)]
    assert [w.split(":")[0] for w in provenance_warnings(mixed)] == ["**Mixed commits**"]
    dirty = clean + [row("a", 3, 1.0, git_dirty=True)]
    assert [w.split(":")[0] for w in provenance_warnings(dirty)] == ["**Dirty trees**"]
    summaries, comparison = table(mixed)
    top = markdown(summaries, mixed, comparisons=[comparison]).split("## toy")[0]
    assert "Mixed commits" in top and "bbbbbbbbbb (1 rows)" in top


def test_rows_of_two_kinds_of_cpu_are_flagged_and_of_one_are_not():
    one_cpu = [row("a", s, 1.0, host_cpu="znver4") for s in range(3)]
    assert provenance_warnings(one_cpu) == []
    two = one_cpu + [row("a", 3, 1.0, host_cpu="znver3")]
    assert [w.split(":")[0] for w in provenance_warnings(two)] == ["**Mixed CPUs**"]
    assert "znver3 (1 rows), znver4 (3 rows)" in provenance_warnings(two)[0]


def test_cost_columns_show_cpu_seconds_and_episodes_where_rows_have_them():
    old = [untuned()] + [row("a", s, 1.0) for s in range(3)]
    new = [untuned()] + [row("a", s, 1.0, cpu_s=10.0 + s, episodes=400) for s in range(3)]
    old_line, new_line = (next(line for line in markdown(table(rows)[0], rows).splitlines()
                               if line.startswith("| a | 3 | 0 |")) for rows in (old, new))
    assert old_line.startswith("| a | 3 | 0 | 50 | n/a | n/a |")
    assert new_line.startswith("| a | 3 | 0 | 50 | 11 | 400 |") and new_line.endswith("| 2 |")  # wall last


def test_a_plan_whose_seeds_cannot_reach_significance_says_so_at_the_top(tmp_path):
    few = [untuned()] + [row("good", s, 0.5 + 0.01 * s) for s in range(3)] + [row("other", s, 2.0) for s in range(3)]
    (tmp_path / RUNS_FILE).write_text("".join(json.dumps(r) + "\n" for r in few))
    summaries = build_report(tmp_path)
    text = (tmp_path / "summary.md").read_text()
    top = text.split("## toy")[0]
    assert "Too few seeds" in top and "0.25, times 2 tests under Holm 0.5" in top
    assert by_name(summaries)["good"].verdict == "tie"  # 3 seeds: 0.25 at best
    assert (tmp_path / "cd_toy_50.png").stat().st_size > 0
    first = (tmp_path / "summary.md").read_bytes(), (tmp_path / "summary.csv").read_bytes()
    build_report(tmp_path)
    assert ((tmp_path / "summary.md").read_bytes(), (tmp_path / "summary.csv").read_bytes()) == first
    header = (tmp_path / "summary.csv").read_text().splitlines()[0].split(",")
    assert {"median", "q1", "q3", "median_se", "verdict", "p_holm", "median_cpu_s"} <= set(header)


def test_enough_seeds_give_no_power_warning():
    rows = [untuned()] + [row("good", s, 0.5 + 0.01 * s) for s in range(8)] \
        + [row("other", s, 2.0 + 0.01 * s) for s in range(8)]
    summaries, comparison = table(rows)
    top = markdown(summaries, rows, comparisons=[comparison]).split("## toy")[0]
    assert "Too few seeds" not in top
    assert by_name(summaries)["good"].verdict == "better"
    assert "| good | **better**, -0.465 [" in top and "| other | worse, 1.03 [" in top  # the overview leads


def test_a_task_files_diagram_has_one_valid_file_name():
    from fj_gym.bench.cd_diagram import file_name

    assert file_name("paper", 100) == "cd_paper_100.png"
    assert file_name("clearance-0.25", 25) == "cd_clearance-0.25_25.png"
    assert file_name(plans.TASK_PREFIX + "/home/me/arms/ur5.toml", 25) == "cd_task-ur5_25.png"
    assert file_name("a b/c", 5) == "cd_a-b-c_5.png"


# ------------------------------------------------------------------ best known and targets
def test_gap_targets_close_the_stated_fractions_of_the_gap():
    assert stats.gap_targets(1.0, 0.8) == pytest.approx([0.95, 0.9, 0.85, 0.82])


def test_the_ladder_ert_counts_the_smallest_budget_that_reaches():
    # seed 0 reaches 0.9 at its 50-evaluation row; seed 1 never: it counts its largest budget (100)
    rows = [row("t", 0, 0.95, budget=25), row("t", 0, 0.85, budget=50), row("t", 0, 0.85, budget=100),
            row("t", 1, 0.99, budget=25), row("t", 1, 0.97, budget=50), row("t", 1, 0.96, budget=100)]
    assert stats.ladder_ert(rows, 0.9) == (pytest.approx((50 + 100) / 1), 1, 2)
    assert stats.ladder_ert(rows, 0.5)[:2] == (math.inf, 0)


def test_best_known_is_the_lowest_validated_tuner_row_and_sets_the_table_target(tmp_path):
    long_run = tmp_path / "long"
    long_run.mkdir()
    long_rows = [row("cmaes", 0, 0.8, budget=1000), row("ngopt", 0, 0.82, budget=1000), untuned()]
    (long_run / RUNS_FILE).write_text("".join(json.dumps(r) + "\n" for r in long_rows))
    bench = tmp_path / "bench"
    bench.mkdir()
    rows = [untuned()] + [row("a", s, 0.88 + 0.001 * s) for s in range(5)] + [row("b", s, 0.95) for s in range(5)]
    (bench / RUNS_FILE).write_text("".join(json.dumps(r) + "\n" for r in rows))
    summaries = by_name(build_report(bench, best_known=long_run))
    # target = 1 - 0.5 (1 - 0.8) = 0.9: "a" reaches it on every seed, "b" on none
    assert summaries["a"].success_rate == 1.0 and summaries["b"].success_rate == 0.0
    assert summaries["a"].score_vs_untuned == pytest.approx((1 - 0.882) / 0.2)
    text = (bench / "summary.md").read_text()
    assert "## Targets: toy" in text and "Best known J* = 0.8 ±" in text and "cmaes, seed 0, 1000 evaluations" in text
    assert f"--best-known {long_run.as_posix()}" in text
    without = by_name(build_report(bench))
    assert without["b"].success_rate == 0.0 and "## Targets" not in (bench / "summary.md").read_text()


def test_report_cli_names_a_missing_best_known_folder(tmp_path, capsys):
    from fj_gym.bench.cli import main

    (tmp_path / RUNS_FILE).write_text(json.dumps(untuned()) + "\n")
    assert main(["report", str(tmp_path), "--best-known", str(tmp_path / "nowhere")]) == 2
    assert "--best-known" in capsys.readouterr().err


def test_the_report_counts_integrator_failures_and_names_their_rows():
    from fj_gym.bench.report import integrator_line

    rows = [{"tuner": "cmaes", "budget": 50, "seed": s, "val_n_draws": 128, "val_integrator_failures": n}
            for s, n in enumerate((0, 2, 0))]
    line = integrator_line(rows)
    assert line.startswith("**Integrator failures**: 2 of 384 held-out draws in 3 rows")
    assert "cmaes / budget 50 / seed 1" in line and "seed 0" not in line
    assert integrator_line([{"tuner": "x", "budget": 1, "seed": 0}]) is None  # older rows: not claimed


def test_a_draws_integrator_failure_is_counted_from_its_reason():
    from fj_gym.sim.closed_loop import DIVERGENCE_CAUSES, INTEGRATOR_FAILURE
    from fj_gym.tuning.problem import average_infos

    episodes = [{"diverged": True, "diverged_reason": f"diverged at t = 3.200 s ({DIVERGENCE_CAUSES[INTEGRATOR_FAILURE]})"},
                {"diverged": True, "diverged_reason": "diverged at t = 1.000 s (barrier breach)"},
                {"diverged": False, "diverged_reason": ""}]
    info = average_infos(episodes, np.array([3.0, 3.5, 0.9]))
    assert info["integrator_failures"] == 1 and info["diverged_fraction"] == pytest.approx(2 / 3)
