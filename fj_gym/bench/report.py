"""`fj-bench report DIR`: tables and plots rebuilt from DIR/runs.jsonl alone.

Writes summary.md, summary.csv, convergence.png, ecdf.png and gains.png into
DIR. One table per (scenario, budget); the reference points of that scenario
(scored once on the same held-out set) head every table.
"""
from __future__ import annotations

import csv
import math
from collections import defaultdict
from dataclasses import asdict, fields
from pathlib import Path

import numpy as np

from . import stats
from .storage import RUNS_FILE, read_runs

PER_JOINT_FIELDS = ("ripple_Nmm", "settling_s", "tracking_rms_mrad")


def group_rows(rows):
    """{(scenario, budget): (tuner -> rows, reference -> rows)}, tuners and references in first-seen order."""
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

    return {key: (ordered(tuners, (stats.COMPARE_TO,)), ordered(references.get(key[0], {}), ("no-pid",)))
            for key, tuners in sorted(groups.items())}


def build_report(directory) -> list:
    """Write every report file into ``directory``; return the summaries (one per table line)."""
    directory = Path(directory)
    rows = read_runs(directory / RUNS_FILE)
    if not rows:
        raise FileNotFoundError(f"no finished runs in {directory / RUNS_FILE}")
    groups = group_rows(rows)
    summaries = []
    for (scenario, budget), (tuner_rows, reference_rows) in groups.items():
        summaries += stats.summarize_group(scenario, budget, tuner_rows, reference_rows)
    _write_csv(directory / "summary.csv", summaries)
    (directory / "summary.md").write_text(markdown(summaries, rows, directory))
    _plots(directory, groups)
    return summaries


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


def _joints(values, digits=3) -> str:
    return " / ".join(_number(v, digits) for v in values) if values else "-"


def _draw_counts(rows) -> str:
    counts = sorted({int(r["val_n_draws"]) for r in rows if r.get("val_n_draws")})
    return " or ".join(str(c) for c in counts) + " per gain vector" if counts else "none recorded"


def markdown(summaries, rows, directory=None) -> str:
    """summary.md: definitions, then per table the scores and the per-joint metrics at the median run."""
    commits = sorted({str(r.get("git_commit"))[:10] for r in rows})
    plans = sorted({str(r.get("plan")) for r in rows})
    folder = "DIR" if directory is None else Path(directory).as_posix()
    lines = [
        "# fj-bench summary",
        "",
        f"Rebuilt by `fj-bench run {' / '.join(plans)} --out {folder}` (which resumes the rows already in "
        f"runs.jsonl) or, from the rows alone, `fj-bench report {folder}`.",
        "",
        f"{sum(r.get('kind') == 'tuner' for r in rows)} tuner runs, {len(rows)} rows in runs.jsonl; "
        f"plan(s) {', '.join(sorted({str(r.get('plan')) for r in rows}))}; git commit(s) {', '.join(commits)}.",
        "",
        "Every figure is the **validated cost** J of the final incumbent: the mean J over the held-out scenario "
        f"draws ({_draw_counts(rows)}; the same draws for every tuner), not the tuner's in-sample best. "
        "Lower is better.",
        "",
        "- *median [IQR]*, best and worst over seeds; *gap*: median of validated minus in-sample (training) cost.",
        f"- *success*: fraction of runs within {stats.TARGET_FRACTION:.0%} of the best validated cost any tuner "
        "reached in the table; *ERT*: expected evaluations to reach it (sum of evaluations of all runs until "
        "they reach it, or all their evaluations, over the number of successes; resolved at checkpoints).",
        "- *score*: (median of random - median) / (median of random - best known): 0 = random search, 1 = best.",
        f"- *p (Holm)*: two-sided Wilcoxon rank-sum test against `{stats.COMPARE_TO}`, Holm-corrected over the "
        f"table; *A12*: Vargha-Delaney P(cost < {stats.COMPARE_TO}'s); *vs afsa*: `tie` when the medians differ "
        f"by less than twice their combined validation SE, `n.s.` when p >= {stats.ALPHA} (references: SE rule only).",
        "- *wall*: median seconds per cell (validation included); *evals/s*: charged evaluations per second.",
        "",
    ]
    by_table = defaultdict(list)
    for summary in summaries:
        by_table[(summary.scenario, summary.budget)].append(summary)
    for (scenario, budget), table in by_table.items():
        lines += [f"## {scenario}, budget {budget}", "",
                  "| tuner | runs | err | median [IQR] J | best | worst | SE | gap | success | ERT | score "
                  "| p (Holm) | A12 | vs afsa | wall s | evals/s |",
                  "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for s in table:
            name = f"*{s.tuner}*" if s.kind == "reference" else s.tuner
            lines.append(
                f"| {name} | {s.runs} | {s.errors} | {_number(s.median)} [{_number(s.q1)}, {_number(s.q3)}] "
                f"| {_number(s.best)} | {_number(s.worst)} | {_number(s.median_se, 2)} | {_number(s.median_gap, 2)} "
                f"| {_number(s.success_rate, 2)} | {_number(s.ert, 3)} | {_number(s.score_vs_random, 2)} "
                f"| {_number(s.p_holm, 2)} | {_number(s.a12, 2)} | {s.verdict} | {_number(s.median_wall_s, 3)} "
                f"| {_number(s.evaluations_per_s, 3)} |")
        lines += ["", "Per joint (1 / ... / 6) at each tuner's median run:", "",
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
def _plots(directory: Path, groups) -> None:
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
        _ecdf(figures["ecdf"][1][0, column], good, title)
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


def _ecdf(axis, good, title) -> None:
    costs = [r["val_cost"] for rows in good.values() for r in rows]
    if not costs:
        return
    best = min(costs)
    targets = [stats.target_cost(best, fraction) for fraction in stats.ECDF_FRACTIONS]
    for name, rows in good.items():
        if not rows:
            continue
        reaches = [stats.reach_evaluations(r, t) for r in rows for t in targets]
        marks = sorted({int(m) for r in rows for m in r["checkpoint_evals"]})
        fractions = [np.mean([x is not None and x <= m for x in reaches]) for m in marks]
        axis.step(marks, fractions, where="post", marker=".", label=name)
    axis.set(xscale="log", ylim=(0, 1.02), xlabel="charged evaluations", ylabel="fraction of (run, target) reached",
             title=f"{title}\ntargets f_best (1 + {', '.join(map(str, stats.ECDF_FRACTIONS))})")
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
