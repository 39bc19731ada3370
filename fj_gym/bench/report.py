"""`fj-bench report DIR`: tables and plots rebuilt from DIR/runs.jsonl alone.

Writes summary.md, summary.csv, convergence.png, ecdf.png, gains.png and one
critical-difference diagram cd_<scenario>_<budget>.png per table into DIR. One
table per (scenario, budget); the reference points of that scenario (scored
once on the same held-out set) head every table. summary.md opens with what
limits its reading: mixed commits, dirty trees or CPUs in the rows, tables whose
seeds cannot reach significance after correction, rows one draw decides.
"""
from __future__ import annotations

import csv
import math
from collections import Counter, defaultdict
from dataclasses import asdict, fields
from pathlib import Path

import numpy as np

from . import stats
from .cd_diagram import file_name as cd_file_name
from .cd_diagram import plot_critical_difference
from .storage import RUNS_FILE, read_runs, recorded_commands

PER_JOINT_FIELDS = ("ripple_Nmm", "settling_s", "tracking_rms_mrad")
#: How summary.md writes a verdict on "better than untuned?".
VERDICT_WORDS = {"better": "**better**", "worse": "worse", "tie": "tie (not rejected)", "differ": "differ",
                 "-": "-"}


def group_rows(rows):
    """{(scenario, budget): (tuner -> rows, reference -> rows)}, tuners and references in a stable order."""
    references = defaultdict(lambda: defaultdict(list))
    groups = {}
    for row in rows:
        if row.get("kind") == "reference":
            references[row["scenario"]][row["tuner"]].append(row)
    for row in rows:
        if row.get("kind") != "reference":
            key = (row["scenario"], row["budget"])
            groups.setdefault(key, defaultdict(list))[row["tuner"]].append(row)
    for scenario in references:  # a scenario with references only still gets a table
        if not any(key[0] == scenario for key in groups):
            groups[(scenario, 0)] = defaultdict(list)
    def ordered(mapping, first=()):  # a stable table order, whatever order the cells finished in
        names = [n for n in first if n in mapping] + sorted(n for n in mapping if n not in first)
        return {name: sorted(mapping[name], key=lambda r: r["seed"]) for name in names}

    return {key: (ordered(tuners), ordered(references.get(key[0], {}), (stats.UNTUNED,)))
            for key, tuners in sorted(groups.items())}


def build_report(directory, best_known=None) -> list:
    """Write every report file into ``directory``; return the summaries (one per table line).

    ``best_known``: the folder of a documented long run (its runs.jsonl) whose lowest validated cost per
    scenario is the best known J of the targets (`stats.BestKnown`); None: each table's best stands in."""
    directory = Path(directory)
    rows = read_runs(directory / RUNS_FILE)
    if not rows:
        raise FileNotFoundError(f"no finished runs in {directory / RUNS_FILE}")
    known = load_best_known(best_known)
    groups = group_rows(rows)
    summaries, comparisons = [], []
    for (scenario, budget), (tuner_rows, reference_rows) in groups.items():
        summaries += stats.summarize_group(scenario, budget, tuner_rows, reference_rows, known.get(scenario))
        comparisons.append(stats.compare_tuners(scenario, budget, tuner_rows))
    _write_csv(directory / "summary.csv", summaries)
    (directory / "summary.md").write_text(markdown(summaries, rows, directory, comparisons, known))
    _plots(directory, groups, known)
    for comparison in comparisons:
        if len(comparison.tuners) >= 2:
            plot_critical_difference(comparison, directory / cd_file_name(comparison.scenario, comparison.budget))
    return summaries


def load_best_known(folder) -> dict:
    """scenario -> `stats.BestKnown` from the long run in ``folder`` ({} for None)."""
    if folder is None:
        return {}
    path = Path(folder) / RUNS_FILE
    rows = read_runs(path)
    if not rows:
        raise FileNotFoundError(f"--best-known: no finished runs in {path}")
    return stats.best_known_costs(rows, source=Path(folder).as_posix())


def targets_lines(rows, known: dict) -> list:
    """Per scenario with a best known J: the target ladder and each tuner's ERT to it across budgets."""
    lines = []
    for scenario, best in sorted(known.items()):
        untuned = [r["val_cost"] for r in stats.good_rows(rows)
                   if r.get("kind") == "reference" and r["tuner"] == stats.UNTUNED and r["scenario"] == scenario]
        tuners = sorted({r["tuner"] for r in rows if r.get("kind") == "tuner" and r["scenario"] == scenario})
        if not untuned or not tuners:
            continue
        targets = stats.gap_targets(untuned[0], best.cost)
        lower = [r for r in stats.good_rows(rows) if r.get("kind") == "tuner" and r["scenario"] == scenario
                 and r["val_cost"] < best.cost]
        lines += [f"## Targets: {scenario}", "",
                  f"Best known J* = {_number(best.cost)} ± {_number(best.se, 2)} (SE over draws): {best.tuner}, seed "
                  f"{best.seed}, {best.budget} evaluations, the lowest validated cost of the long run in "
                  f"`{best.source}`; untuned {_number(untuned[0])}. Targets close "
                  + ", ".join(f"{f:.0%} (J ≤ {_number(t)})" for f, t in zip(stats.GAP_FRACTIONS, targets))
                  + " of the gap. ERT across the plan's budgets (the smallest budget whose row reaches the target; "
                  "successful seeds / seeds):", ""]
        if lower:
            lines += [f"{len(lower)} row(s) of this folder validate below J*: the long run is not the optimum "
                      f"(lowest {_number(min(r['val_cost'] for r in lower))}).", ""]
        lines += ["| tuner | " + " | ".join(f"ERT {f:.0%}" for f in stats.GAP_FRACTIONS) + " |",
                  "|---|" + "---|" * len(targets)]
        for tuner in tuners:
            tuner_rows = [r for r in rows if r.get("kind") == "tuner" and r["tuner"] == tuner and r["scenario"] == scenario]
            entries = [stats.ladder_ert(tuner_rows, target) for target in targets]
            lines.append(f"| {tuner} | " + " | ".join(f"{_number(e, 3)} ({n}/{m})" for e, n, m in entries) + " |")
        lines.append("")
    return lines


# ------------------------------------------------------------ what limits the reading
def provenance_warnings(rows) -> list:
    """Lines for the top of a report: rows from more than one commit, rows from uncommitted trees, rows
    from more than one kind of CPU (`host_cpu`; rows from before it was recorded count as one kind)."""
    commits = Counter(str(row.get("git_commit"))[:10] for row in rows)
    dirty = sum(row.get("git_dirty") is not False for row in rows)  # None: not recorded, not known clean
    warnings = []
    if len(commits) > 1:
        listed = ", ".join(f"{commit} ({count} rows)" for commit, count in sorted(commits.items()))
        warnings.append(f"**Mixed commits**: the {len(rows)} rows come from {len(commits)} commits: {listed}. "
                        "Rows of different code are compared as if they were one experiment.")
    if dirty:
        warnings.append(f"**Dirty trees**: {dirty} of {len(rows)} rows come from an uncommitted tree "
                        "(`git_dirty` true or not recorded): their code is not in any commit.")
    cpus = Counter(str(row.get("host_cpu", "not recorded")) for row in rows)
    if len(cpus) > 1:
        listed = ", ".join(f"{cpu} ({count} rows)" for cpu, count in sorted(cpus.items()))
        warnings.append(f"**Mixed CPUs**: the rows were computed on {len(cpus)} kinds of CPU: {listed}. Numba "
                        "compiles for the host, and the contact grows last-bit differences into per-draw J "
                        "differences of up to a few percent, so rows of different CPUs differ by that noise too.")
    return warnings


def power_warnings(summaries, comparisons) -> list:
    """Lines for each table whose seeds cannot reach significance after Holm, whatever the costs."""
    by_table = defaultdict(list)
    for summary in summaries:
        by_table[(summary.scenario, summary.budget)].append(summary)
    warnings = []
    for comparison in comparisons:
        table = by_table[(comparison.scenario, comparison.budget)]
        seeds = max(comparison.seeds.values(), default=0)
        untuned, tested = stats.smallest_untuned_p(table)
        pairs = len(comparison.pairs)
        parts = []
        if math.isfinite(untuned) and untuned * tested >= stats.ALPHA:
            parts.append(f"the smallest signed-rank p against untuned is {_number(untuned, 2)}, times {tested} "
                         f"tests under Holm {_number(untuned * tested, 2)}, so no tuner can test better or worse "
                         "than untuned")
        if math.isfinite(comparison.smallest_pair_p) and comparison.smallest_pair_p * pairs >= stats.ALPHA:
            parts.append(f"the smallest pairwise p is {_number(comparison.smallest_pair_p, 2)}, times {pairs} pairs "
                         f"under Holm {_number(comparison.smallest_pair_p * pairs, 2)}, so no two tuners can test "
                         "different")
        if parts:
            warnings.append(f"**Too few seeds** in {comparison.scenario}, budget {comparison.budget} "
                            f"({seeds} seeds): " + "; ".join(parts) + f" at α = {stats.ALPHA}.")
    return warnings


def single_draw_line(groups) -> str:
    """The leave-one-draw-out check of every tuner row, as one line (with the rows it flags)."""
    moved = [m for tuner_rows, _ in groups.values() for rows in tuner_rows.values()
             for m in stats.rows_moved_by_one_draw(rows)]
    if not moved:
        return ("**Single draws**: no single held-out draw moves a row's validated mean by more than the "
                "seed-to-seed IQR of its tuner and budget (leave-one-draw-out; tuners with at least 2 seeds).")
    listed = "; ".join(f"{m.tuner} / budget {m.budget} / seed {m.seed}: {_number(m.shift, 3)} > IQR "
                       f"{_number(m.seed_iqr, 3)}" for m in moved[:12])
    more = f"; and {len(moved) - 12} more" if len(moved) > 12 else ""
    return (f"**Single draws**: in {len(moved)} rows one held-out draw moves the validated mean by more than "
            f"the seed-to-seed IQR of its tuner and budget (leave-one-draw-out): {listed}{more}.")


def integrator_line(rows) -> str | None:
    """How many held-out draws of the rows ended as integrator failures (numerical, not the
    controller's); None when no row records it (rows older than the count)."""
    counted = [r for r in rows if r.get("val_integrator_failures") is not None]
    if not counted:
        return None
    failures = sum(int(r["val_integrator_failures"]) for r in counted)
    draws = sum(int(r.get("val_n_draws") or 0) for r in counted)
    flagged = [f"{r['tuner']} / budget {r['budget']} / seed {r['seed']}" for r in counted if r["val_integrator_failures"]]
    tail = f": {'; '.join(flagged[:12])}{'; ...' if len(flagged) > 12 else ''}" if flagged else ""
    return (f"**Integrator failures**: {failures} of {draws} held-out draws in {len(counted)} rows ended as an "
            f"integrator failure{tail}.")


# ------------------------------------------------------------------- tables
def _write_csv(path: Path, summaries) -> None:
    names = [f.name for f in fields(stats.TunerSummary) if f.name not in PER_JOINT_FIELDS]
    joint_names = [f"{name}_j{j}" for name in PER_JOINT_FIELDS for j in range(1, 7)]
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(names + joint_names)
        for summary in summaries:
            record = asdict(summary)
            joints = []
            for name in PER_JOINT_FIELDS:
                values = list(record[name])[:6]
                joints += values + [math.nan] * (6 - len(values))
            writer.writerow([record[name] for name in names] + joints)


def _number(value, digits=4) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    if isinstance(value, float) and math.isinf(value):
        return "inf"
    return f"{value:.{digits}g}"


def _interval(low, high, digits=4) -> str:
    if not (math.isfinite(low) and math.isfinite(high)):
        return "-"
    return f"[{_number(low, digits)}, {_number(high, digits)}]"


def _recorded(value, count, runs, digits=3) -> str:
    """A cost field that older rows lack: n/a when no row has it, the count when only some do."""
    if count == 0:
        return "n/a"
    return _number(value, digits) + ("" if count == runs else f" ({count}/{runs} rows)")


def _joints(values, digits=3) -> str:
    return " / ".join(_number(v, digits) for v in values) if values else "-"


def _draw_counts(rows) -> str:
    counts = sorted({int(r["val_n_draws"]) for r in rows if r.get("val_n_draws")})
    return " or ".join(str(c) for c in counts) + " per gain vector" if counts else "none recorded"


def _definitions(rows, known=None) -> list:
    return [
        "Every figure is the **validated cost** J of the final incumbent: the mean J over the held-out scenario "
        f"draws ({_draw_counts(rows)}; the same draws for every tuner and seed), not the tuner's in-sample best. "
        f"Lower is better; J = 1 is untuned (`{stats.UNTUNED}`).",
        "",
        f"- *better than untuned?*: two-sided Wilcoxon signed-rank test of the paired differences J − J_untuned "
        "over seeds (over held-out draws for a fixed-gain reference), Holm-corrected over the table; *Δ*: their "
        f"median with its bootstrap {stats.CONFIDENCE:.0%} CI; *A12*: P(J < J_untuned) + ½ P(equal). "
        f"**A tie is a test that does not reject** at α = {stats.ALPHA} after correction; there is no other tie rule.",
        "- *omnibus*: Friedman over seeds when every tuner has the same seeds, else Kruskal–Wallis; *all pairs*: "
        "signed-rank over the common seeds (rank-sum otherwise), Holm over all pairs; the critical-difference "
        "diagram (Demšar 2006) joins tuners of which no pair differs after Holm.",
        f"- *median [95% CI]*: median over seeds, percentile bootstrap ({stats.BOOTSTRAP_RESAMPLES} resamples, "
        "fixed seed: the same rows give the same report).",
        "- cost first: *evals* (charged evaluations, median), *CPU s* (process CPU seconds, all processes) and "
        "*episodes* per row where the rows record them (n/a otherwise); *wall s* last: it measures the machine.",
        "- *median [IQR] J*: of the row means over seeds; *draw median*: median over seeds of each row's median "
        "over draws; *diverged*: held-out draws that cost the divergence penalty, of all draws of the rows; "
        "*1-draw shift*: the most that leaving one draw out moves a row's mean, against the seed IQR.",
        "- *gap*: median of validated minus in-sample (training) cost; " + (
            f"*success*: fraction of runs that close {stats.TABLE_GAP_FRACTION:.0%} of the gap from untuned to the "
            "best known J*; *ERT*: expected evaluations to reach it (resolved at checkpoints); *score*: "
            "(J_untuned − median) / (J_untuned − J*), the fraction of the gap closed." if known else
            f"*success*: fraction of runs within {stats.TARGET_FRACTION:.0%} of the best validated cost of the table "
            "(no best known J given: `--best-known`); *ERT*: expected evaluations to reach it (resolved at "
            "checkpoints); *score*: (J_untuned − median) / (J_untuned − best of the table): 0 = untuned, 1 = best."),
        "",
    ]


def _unlisted_lines(rows, scenario, budget) -> list:
    """The tuners the rows' plans leave out of this table: the budget is below their min_budget."""
    from . import plans as registry

    names = sorted({str(r.get("plan")) for r in rows if r.get("scenario") == scenario})
    left_out = sorted({tuner for name in names if name in registry.PLANS and scenario in registry.PROBLEM_FACTORIES
                       for tuner, _, _ in registry.unlisted(registry.PLANS[name], [scenario], [budget])})
    if not left_out:
        return []
    dim = registry.scenario_dim(scenario)
    return ["Not listed at this budget (it cannot complete 5 generations, or ppo-tuner its first update "
            "by budget / 4, here; docs/tuners.md): "
            + ", ".join(f"{t} (from {registry.min_budget(t, dim)})" for t in left_out) + ".", ""]


def markdown(summaries, rows, directory=None, comparisons=(), known=None) -> str:
    """summary.md: what limits the reading, definitions, then per table "better than untuned?", the
    omnibus and pairwise tests, cost and scores, and the per-joint metrics at the median run."""
    commits = sorted({str(r.get("git_commit"))[:10] for r in rows})
    plans = sorted({str(r.get("plan")) for r in rows})
    folder = "DIR" if directory is None else Path(directory).as_posix()
    groups = group_rows(rows)
    lines = ["# fj-bench summary", ""]
    provenance = provenance_warnings(rows)
    for warning in provenance + power_warnings(summaries, comparisons):
        lines += [f"- ⚠ {warning}"]
    if not provenance:
        lines += [f"- Provenance: every row from commit {commits[0]}, clean tree."]
    sources = sorted({best.source for best in (known or {}).values()})
    report_command = f"fj-bench report {folder}" + "".join(f" --best-known {source}" for source in sources)
    runs = (recorded_commands(directory) if directory is not None else []) or [
        f"fj-bench run {' / '.join(plans)} --out {folder}"]
    integrator = integrator_line(rows)
    lines += ["", single_draw_line(groups), *(["", integrator] if integrator else []), "",
              "Rebuilt by " + " then ".join(f"`{command}`" for command in runs) + " (which resume the rows already in "
              f"runs.jsonl) or, from the rows alone, `{report_command}`.", "",
              f"{sum(r.get('kind') == 'tuner' for r in rows)} tuner runs, {len(rows)} rows in runs.jsonl; "
              f"plan(s) {', '.join(plans)}; git commit(s) {', '.join(commits)}.", ""]
    lines += _overview(summaries)
    lines += targets_lines(rows, known or {})
    lines += _definitions(rows, known)
    by_table = defaultdict(list)
    for summary in summaries:
        by_table[(summary.scenario, summary.budget)].append(summary)
    compared = {(c.scenario, c.budget): c for c in comparisons}
    for (scenario, budget), table in by_table.items():
        lines += [f"## {scenario}, budget {budget}", ""]
        lines += _untuned_table(table)
        lines += _unlisted_lines(rows, scenario, budget)
        if (scenario, budget) in compared:
            lines += _comparison_lines(compared[(scenario, budget)])
        lines += _cost_table(table)
        lines += ["Per joint (1 / ... / 6) at each tuner's median run:", "",
                  "| tuner | ripple [N·mm] | settling [s] | tracking RMS [mrad] |", "|---|---|---|---|"]
        for s in table:
            lines.append(f"| {s.tuner} | {_joints(s.ripple_Nmm)} | {_joints(s.settling_s)} "
                         f"| {_joints(s.tracking_rms_mrad)} |")
        lines.append("")
        lines += _reported_points_table([r for r in rows if r.get("kind") == "tuner" and not r.get("error")
                                         and r["scenario"] == scenario and r["budget"] == budget])
    errors = [r for r in rows if r.get("error")]
    if errors:
        lines += ["## Errors", ""] + [f"- {r['tuner']} / {r['scenario']} / seed {r['seed']} / budget "
                                      f"{r['budget']}: {r['error']}" for r in errors] + [""]
    return "\n".join(lines)


def _overview(summaries) -> list:
    """The answer to "better than untuned?" of every tuner (rows) at every table (columns), first in summary.md."""
    tables = list(dict.fromkeys((s.scenario, s.budget) for s in summaries))
    names = list(dict.fromkeys(s.tuner for s in summaries if s.tuner != stats.UNTUNED))
    if not names or not any(s.tuner == stats.UNTUNED for s in summaries):
        return []
    cells = {(s.tuner, s.scenario, s.budget): s for s in summaries}
    lines = [f"Better than untuned (`{stats.UNTUNED}`)? The answer (Holm-corrected signed-rank test), then Δ = "
             "median J − J_untuned [95% CI]:", "",
             "| tuner | " + " | ".join(f"{scenario}, budget {budget}" for scenario, budget in tables) + " |",
             "|---|" + "---|" * len(tables)]
    for name in names:
        entries = []
        for scenario, budget in tables:
            s = cells.get((name, scenario, budget))
            entries.append("-" if s is None or not math.isfinite(s.untuned_difference) else
                           f"{VERDICT_WORDS.get(s.verdict, s.verdict)}, {_number(s.untuned_difference, 3)} "
                           f"{_interval(s.untuned_difference_ci_low, s.untuned_difference_ci_high, 3)}")
        lines.append(f"| {name} | " + " | ".join(entries) + " |")
    return lines + [""]


def _untuned_table(table) -> list:
    if not any(s.tuner == stats.UNTUNED for s in table):
        return [f"No untuned (`{stats.UNTUNED}`) row for this table: no \"better than untuned?\" test.", ""]
    lines = [f"Better than untuned (`{stats.UNTUNED}`)?", "",
             "| tuner | n | median J [95% CI] | Δ vs untuned [95% CI] | A12 | p | p (Holm) | better than untuned? |",
             "|---|---|---|---|---|---|---|---|"]
    for s in table:
        name = f"*{s.tuner}*" if s.kind == "reference" else s.tuner
        over = f"{s.runs - s.errors} seeds" if s.kind == "tuner" else "1 row" + (
            f", {s.draws} draws" if s.untuned_over == "draws" else "")
        answer = "anchor" if s.tuner == stats.UNTUNED else VERDICT_WORDS.get(s.verdict, s.verdict)
        difference = "-" if not math.isfinite(s.untuned_difference) else (
            f"{_number(s.untuned_difference, 3)} "
            f"{_interval(s.untuned_difference_ci_low, s.untuned_difference_ci_high, 3)}")
        interval = _interval(s.median_ci_low, s.median_ci_high)
        lines.append(f"| {name} | {over} | {_number(s.median)} {'(one value)' if interval == '-' else interval} "
                     f"| {difference} "
                     f"| {_number(s.a12, 2)} | {_number(s.p_raw, 2)} | {_number(s.p_holm, 2)} | {answer} |")
    return lines + [""]


def _comparison_lines(comparison) -> list:
    if len(comparison.tuners) < 2:
        return []
    seeds = sorted(set(comparison.seeds.values()))
    over = (f"{seeds[0]} seeds (blocks)" if comparison.design == "friedman"
            else f"{sum(comparison.seeds.values())} runs (seeds per tuner: {', '.join(map(str, seeds))})")
    statistic = "" if not math.isfinite(comparison.omnibus_statistic) else \
        f"{'χ²' if comparison.design == 'friedman' else 'H'} = {_number(comparison.omnibus_statistic, 3)}, "
    lines = [f"Omnibus: {comparison.omnibus_test} over {over} of {len(comparison.tuners)} tuners: "
             f"{statistic}p = {_number(comparison.omnibus_p, 2)}.", "",
             f"All {len(comparison.pairs)} pairs ({'signed-rank' if comparison.design == 'friedman' else 'rank-sum'}"
             ", Holm over the pairs; Δ = first − second, median [95% CI]):", "",
             "| first | second | Δ [95% CI] | p | p (Holm) | better |", "|---|---|---|---|---|---|"]
    for pair in sorted(comparison.pairs, key=lambda p: (p.p_holm, p.first, p.second)):
        lines.append(f"| {pair.first} | {pair.second} | {_number(pair.difference, 3)} "
                     f"{_interval(pair.ci_low, pair.ci_high, 3)} | {_number(pair.p, 2)} | {_number(pair.p_holm, 2)} "
                     f"| {pair.result} |")
    groups = "; ".join("{" + ", ".join(clique) + "}" for clique in comparison.cliques) or "none"
    ranks = ", ".join(f"{name} {comparison.mean_ranks[name]:.2f}" for name in comparison.tuners)
    lines += ["", f"Mean ranks (1 = best): {ranks}. Groups of which no pair differs after Holm: {groups}.", "",
              f"![critical-difference diagram]({cd_file_name(comparison.scenario, comparison.budget)})", ""]
    return lines


def _cost_table(table) -> list:
    lines = ["| tuner | runs | err | evals | CPU s | episodes | median [IQR] J | draw median | diverged | best "
             "| worst | SE | gap | success | ERT | score | 1-draw shift / seed IQR | wall s |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for s in table:
        name = f"*{s.tuner}*" if s.kind == "reference" else s.tuner
        good = s.runs - s.errors
        diverged = f"{s.diverged_draws} / {s.draws}" if s.draws else "n/a"
        shift = "-" if s.kind == "reference" else f"{_number(s.max_draw_shift, 2)} / {_number(s.seed_iqr, 2)}"
        lines.append(
            f"| {name} | {s.runs} | {s.errors} | {_number(s.median_evaluations)} "
            f"| {_recorded(s.median_cpu_s, s.cpu_s_rows, good)} "
            f"| {_recorded(s.median_episodes, s.episodes_rows, good)} "
            f"| {_number(s.median)} [{_number(s.q1)}, {_number(s.q3)}] | {_number(s.draw_median)} | {diverged} "
            f"| {_number(s.best)} | {_number(s.worst)} | {_number(s.median_se, 2)} | {_number(s.median_gap, 2)} "
            f"| {_number(s.success_rate, 2)} | {_number(s.ert, 3)} | {_number(s.score_vs_untuned, 2)} | {shift} "
            f"| {_number(s.median_wall_s, 3)} |")
    return lines + [""]


def _reported_points_table(rows) -> list:
    """Lines for the points tuners report beside their incumbent (e.g. `ppo-tuner`'s final policy)."""
    by_point = defaultdict(list)
    for row in rows:
        for name in row.get("reported_points") or ():
            if row.get(f"{name}_val_cost") is not None:
                by_point[(row["tuner"], name)].append(row)
    if not by_point:
        return []
    lines = ["Points reported beside the incumbent, validated on the same draws (median [IQR] over seeds; "
             "*same*: runs whose incumbent is that point):", "",
             "| tuner | point | runs | median [IQR] J | SE | incumbent median [IQR] J | same |", "|---|---|---|---|---|---|---|"]
    for (tuner, name), point_rows in sorted(by_point.items()):
        point = [r[f"{name}_val_cost"] for r in point_rows]
        incumbent = [r["val_cost"] for r in point_rows]
        q1, median, q3 = np.percentile(point, [25, 50, 75])
        i1, imedian, i3 = np.percentile(incumbent, [25, 50, 75])
        same = sum(r.get(f"{name}_gains") == r.get("best_gains") for r in point_rows)
        se = float(np.median([r[f"{name}_val_se"] for r in point_rows]))
        lines.append(f"| {tuner} | {name} | {len(point_rows)} | {_number(float(median))} [{_number(float(q1))}, "
                     f"{_number(float(q3))}] | {_number(se, 2)} | {_number(float(imedian))} [{_number(float(i1))}, "
                     f"{_number(float(i3))}] | {same} / {len(point_rows)} |")
    return lines + [""]


# -------------------------------------------------------------------- plots
def _plots(directory: Path, groups, known=None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = list(groups)
    width = len(keys)
    figures = {name: plt.subplots(1, width, figsize=(5.5 * width, 4.2), squeeze=False)
               for name in ("convergence", "ecdf", "gains")}
    for column, key in enumerate(keys):
        tuner_rows, reference_rows = groups[key]
        title = f"{key[0]}, budget {key[1]}"
        good = {name: [r for r in rows if r.get("error") is None and r.get("val_cost") is not None]
                for name, rows in tuner_rows.items()}
        _convergence(figures["convergence"][1][0, column], good, reference_rows, title)
        untuned = [r["val_cost"] for r in stats.good_rows(reference_rows.get(stats.UNTUNED, []))]
        best = (known or {}).get(key[0])
        _ecdf(figures["ecdf"][1][0, column], good, title,
              stats.gap_targets(untuned[0], best.cost) if best is not None and untuned else None)
        _gains(figures["gains"][1][0, column], good, reference_rows, title)
    for name, (figure, _) in figures.items():
        figure.tight_layout()
        figure.savefig(directory / f"{name}.png", dpi=110)
        plt.close(figure)


def _convergence(axis, good, reference_rows, title) -> None:
    for name, rows in good.items():
        if not rows:
            continue
        marks = rows[0]["checkpoint_evals"]
        curves = np.array([r["checkpoint_val_cost"] for r in rows if r["checkpoint_evals"] == marks], dtype=float)
        q1, median, q3 = np.nanpercentile(curves, [25, 50, 75], axis=0)
        (line,) = axis.plot(marks, median, marker="o", label=name)
        axis.fill_between(marks, q1, q3, color=line.get_color(), alpha=0.2)
    for name, rows in reference_rows.items():
        if rows and rows[0].get("val_cost") is not None:
            axis.axhline(rows[0]["val_cost"], linestyle="--", color="grey", linewidth=1)
            axis.annotate(name, (0.01, rows[0]["val_cost"]), xycoords=("axes fraction", "data"), fontsize=7,
                          color="grey", va="bottom")
    axis.set(xscale="log", xlabel="charged evaluations", ylabel="validated J of the incumbent (median, IQR)",
             title=title)
    axis.legend(fontsize=7)


def _ecdf(axis, good, title, gap_targets=None) -> None:
    """COCO-style runtime ECDF: over (run, target) pairs, the fraction reached by each checkpoint. Targets:
    ``gap_targets`` (the best-known ladder) or, without them, fractions above the table's best."""
    costs = [r["val_cost"] for rows in good.values() for r in rows]
    if not costs:
        return
    best = min(costs)
    targets = gap_targets or [stats.target_cost(best, fraction) for fraction in stats.ECDF_FRACTIONS]
    label = (f"targets: {', '.join(f'{f:.0%}' for f in stats.GAP_FRACTIONS)} of the gap to the best known"
             if gap_targets else f"targets f_best (1 + {', '.join(map(str, stats.ECDF_FRACTIONS))})")
    for name, rows in good.items():
        if not rows:
            continue
        reaches = [stats.reach_evaluations(r, t) for r in rows for t in targets]
        marks = sorted({int(m) for r in rows for m in r["checkpoint_evals"]})
        fractions = [np.mean([x is not None and x <= m for x in reaches]) for m in marks]
        axis.step(marks, fractions, where="post", marker=".", label=name)
    axis.set(xscale="log", ylim=(0, 1.02), xlabel="charged evaluations", ylabel="fraction of (run, target) reached",
             title=f"{title}\n{label}")
    axis.legend(fontsize=7)


def _gains(axis, good, reference_rows, title) -> None:
    names = [n for n, rows in good.items() if rows]
    spread = 0.6 / max(1, len(names))
    for index, name in enumerate(names):
        points = np.array([r["best_gains_unit"] for r in good[name]], dtype=float)
        dims = np.arange(points.shape[1])
        offset = -0.3 + spread * (index + 0.5)
        axis.scatter(np.repeat(dims[None, :], len(points), 0).ravel() + offset, points.ravel(), s=12, label=name)
    for name, rows in reference_rows.items():
        if rows and rows[0].get("best_gains_unit"):
            unit = rows[0]["best_gains_unit"]
            axis.scatter(np.arange(len(unit)), unit, marker="x", color="black", s=30)
            axis.annotate(name, (len(unit) - 1, unit[-1]), fontsize=7)
    labels = ["Kp", "Ki", "Kd"]
    if names:
        dim = len(good[names[0]][0]["best_gains_unit"])
        axis.set_xticks(range(dim))
        axis.set_xticklabels([labels[i % 3] + ("" if dim == 3 else str(i // 3 + 1)) for i in range(dim)],
                             fontsize=7 if dim > 3 else 9)
    axis.set(ylim=(-0.05, 1.05), ylabel="final gains, position in the box (0 = low, 1 = high)", title=title)
    axis.legend(fontsize=7)
