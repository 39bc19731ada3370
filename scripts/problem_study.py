"""What the tuning problem resolves: sweeps, random samples, noise and where the optimum moves.

    python scripts/problem_study.py [--samples 200] [--seed 0] [--out results/problem_study.md]

Writes results/problem_study.md, results/problem_study_sweeps.png and
results/problem_study_samples.png. Everything is scored through
`fj_gym.TuningProblem` on `paper`: the training cost is the mean J over the 8
training draws, the validated cost the mean J over the 128 held-out draws with
its standard error (J = 1 is untuned). Steps:

1. 200 uniform samples of the paper's box on the training set: fraction
   diverged, fraction worse than untuned, the spread of the settling term;
2. the best point: a bounded Nelder–Mead refinement (60 evaluations) of the
   best sample, on the training set;
3. validated costs: the best point, (10, 23, 25), the five best samples and
   20 samples picked at random (for the validated median);
4. 1-D sweeps of each gain across the box through the best point, validated;
5. the noise: the training cost's sd under perturbations of 0.5% of the box
   width at the best point, the validation SE, the training − validation gap;
6. scenario groups (clearance 0.1 / 0.25 / 0.5 mm × payload 0 / 5 kg): each
   group's best of a shared candidate list against the best single vector.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

import fj_gym
from fj_gym.constants import PAPER_GAINS, PID_HIGH, PID_LOW, SWEEP_CLEARANCES_MM

NAMES = ("Kp", "Ki", "Kd")
SWEEP_POINTS = 11
PERTURBATIONS = 10
PERTURBATION_FRACTION = 0.005
#: (clearance [mm], payload [kg]) groups: the sweep's clearances with a gap, without and with a payload
GROUPS = [(c, p) for p in (0.0, 5.0) for c in SWEEP_CLEARANCES_MM if c > 0]


def log(message: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {message}", file=sys.stderr, flush=True)


def fmt(x) -> str:
    return "(" + ", ".join(f"{v:.2f}" for v in np.asarray(x, float)) + ")"


def main(argv=None) -> int:
    """Run the study and write its report.

    Long: the study's steps (sample, refine, sweep, perturb, group) in the order of the report
    it writes, each step's numbers feeding the report's text at the end.
    """
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--refine", type=int, default=60)
    parser.add_argument("--out", default="results/problem_study.md")
    parser.add_argument("--scenario", default="paper")
    parser.add_argument("--train-size", type=int, default=None, help="training draws (default 8)")
    parser.add_argument("--validation-size", type=int, default=None, help="held-out draws (default 128)")
    parser.add_argument("--sweep-points", type=int, default=SWEEP_POINTS)
    args = parser.parse_args(argv)
    sizes = {"train_size": args.train_size, "validation_size": args.validation_size}
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    rng = np.random.default_rng(args.seed)
    low, high = np.asarray(PID_LOW), np.asarray(PID_HIGH)
    width = high - low
    problem = fj_gym.TuningProblem({"scenario": args.scenario}, budget=10 ** 6, seed=0, **sizes)

    # 1. random samples on the training set
    samples = low + width * rng.random((args.samples, 3))
    train_costs, train_infos = problem.evaluate(samples)
    diverged = np.array([info["diverged_fraction"] for info in train_infos])
    settling_term = np.array([info.get("cost_settling", np.inf) for info in train_infos])
    capped = np.array([bool(np.all(info["never_settled_fraction"] == 1.0)) for info in train_infos])
    finished = diverged == 0
    log(f"samples done: best training {train_costs.min():.4f}")

    # 2. refinement of the best sample
    start = samples[np.argmin(train_costs)]

    def training(x):
        x = np.clip(x, low, high)
        return float(problem.evaluate(x[None])[0][0])

    refined = minimize(training, start, method="Nelder-Mead", bounds=list(zip(low, high)),
                       options={"maxfev": args.refine, "initial_simplex": np.vstack(
                           [start] + [np.clip(start + 0.05 * width * np.eye(3)[k], low, high) for k in range(3)])})
    best = np.clip(refined.x, low, high)
    best_train = training(best)
    log(f"refined: {fmt(best)} training {best_train:.4f}")

    # 3. validated costs
    paper = np.asarray(PAPER_GAINS, float)
    top = samples[np.argsort(train_costs)[:5]]
    picked = rng.choice(args.samples, min(20, args.samples), replace=False)
    validated = problem.validate(np.vstack([best, paper, top, samples[picked]]))
    best_v, best_se = validated.mean[0], validated.se[0]
    paper_v, paper_se = validated.mean[1], validated.se[1]
    top_v, top_se = validated.mean[2:7], validated.se[2:7]
    picked_v = validated.mean[7:]
    zero = problem.validate(np.zeros(3))
    log(f"validated best {best_v:.4f} ± {best_se:.4f}")

    # 4. sweeps through the best point
    sweeps = []
    for k in range(3):
        grid = np.linspace(low[k], high[k], args.sweep_points)
        points = np.tile(best, (args.sweep_points, 1))
        points[:, k] = grid
        points = np.vstack([points, best])
        result = problem.validate(points)
        sweeps.append((grid, result.mean[:-1], result.se[:-1]))
    log("sweeps done")

    # 5. noise at the best point
    perturbed = np.clip(best + PERTURBATION_FRACTION * width * rng.standard_normal((PERTURBATIONS, 3)), low, high)
    perturbed_costs, _ = problem.evaluate(perturbed)
    perturbation_sd = float(np.std(perturbed_costs, ddof=1))

    # 6. scenario groups
    candidates = np.vstack([best, paper, top, samples[np.argsort(train_costs)[5:9]], [[0.0, 0.0, 15.0]]])
    group_rows = []
    group_train = []
    for clearance, payload in GROUPS:
        group = fj_gym.TuningProblem({"scenario": args.scenario, "clearance_mm": clearance, "payload_kg": payload},
                                     budget=10 ** 6, seed=0, **sizes)
        costs, _ = group.evaluate(candidates)
        group_train.append(costs)
        group_rows.append(group)
    group_train = np.array(group_train)
    single = int(np.argmin(group_train.mean(axis=0)))
    groups = []
    for g, (clearance, payload) in enumerate(GROUPS):
        own = int(np.argmin(group_train[g]))
        result = group_rows[g].validate(candidates[[own, single]])
        diff = result.costs[0] - result.costs[1]
        groups.append((clearance, payload, candidates[own], result.mean[0], result.se[0], result.mean[1],
                       result.se[1], diff.mean(), diff.std(ddof=1) / np.sqrt(diff.size)))
        group_rows[g].close()
    log("groups done")
    wall = time.perf_counter() - started
    paper_train = float(problem.evaluate(paper[None])[0][0])

    # ------------------------------------------------------------------ report
    lines = [
        "# The tuning problem: what the objective resolves",
        "",
        f"Command: `python scripts/problem_study.py{' ' + ' '.join(argv) if argv else ''}` "
        f"({wall / 60:.0f} min on 2 cores; {problem.evaluations} training evaluations of 8 episodes, "
        f"{problem.validation_evaluations} validation episodes on `{args.scenario}`).",
        "",
        "J is normalised per scenario draw by the same draw without PID: **J = 1 is untuned**, lower is better "
        "(`fj_gym/task/metrics.py`). Training cost = mean J over the "
        f"{problem.train_size} training draws; validated cost = mean J over the {problem.validation_size} held-out "
        "draws ± its standard error. PID: u = κ_P Kp e + κ_I Ki T_s Σe + κ_D Kd Δe/T_s on "
        "e = τ_d − τ_s, κ = (0.0783, 3.36, 2.93e-4) from `python scripts/pid_scales.py`.",
        "",
        "## Where the reference points and the best point stand",
        "",
        "| gains (Kp, Ki, Kd) | training J | validated J ± SE | ripple term | settling term | tracking term | "
        "worst-joint tracking RMS [mrad] |",
        "|---|---|---|---|---|---|---|",
        f"| no PID (zero gains) | 1 | {zero.mean[0]:.4f} ± {zero.se[0]:.4f} | {zero.infos[0]['cost_ripple']:.3f} | "
        f"{zero.infos[0]['cost_settling']:.3f} | {zero.infos[0]['cost_tracking']:.3f} | "
        f"{1e3 * np.max(zero.infos[0]['tracking_window_rms_rad']):.3f} |",
    ]
    for name, x, tcost, info, mean, se in (("best (refined)", best, best_train, validated.infos[0], best_v, best_se),
                                           ("paper (10, 23, 25)", paper, paper_train,
                                            validated.infos[1], paper_v, paper_se)):
        lines.append(f"| {name} {fmt(x)} | {tcost:.4f} | {mean:.4f} ± {se:.4f} | {info['cost_ripple']:.3f} | "
                     f"{info['cost_settling']:.3f} | {info['cost_tracking']:.3f} | "
                     f"{1e3 * np.max(info['tracking_window_rms_rad']):.3f} |")
    lines += [
        "",
        "Tracking RMS is over the post-impact window, averaged over the draws; the tracking term is "
        "mean_j Q_j/Q⁰_j, so J penalises any degradation.",
        "",
        f"## Random samples ({args.samples}, uniform in the box, training set)",
        "",
        "| figure | value |",
        "|---|---|",
        f"| diverged (any draw) | {np.mean(diverged > 0):.1%} |",
        f"| worse than untuned (training J > 1) | {np.mean(train_costs > 1):.1%} |",
        f"| best training J | {train_costs.min():.4f} at {fmt(samples[np.argmin(train_costs)])} |",
        f"| median training J | {np.median(train_costs):.4f} |",
        f"| the five best, validated | " + ", ".join(f"{m:.3f} ± {s:.3f}" for m, s in zip(top_v, top_se)) + " |",
        f"| 20 random samples, validated: median [IQR] | {np.median(picked_v):.4f} "
        f"[{np.percentile(picked_v, 25):.4f}, {np.percentile(picked_v, 75):.4f}] |",
        f"| settling term of the finished samples: median [IQR], min–max | "
        f"{np.median(settling_term[finished]):.3f} [{np.percentile(settling_term[finished], 25):.3f}, "
        f"{np.percentile(settling_term[finished], 75):.3f}], {settling_term[finished].min():.3f}–"
        f"{settling_term[finished].max():.3f} |",
        f"| finished samples whose settling is at its cap (every joint of every draw never settles) | "
        f"{np.sum(capped & finished)} of {np.sum(finished)} ({np.mean(capped[finished]):.1%}) |",
        "",
        "## 1-D sweeps through the best point (validated)",
        "",
        "![sweeps](problem_study_sweeps.png)",
        "",
        "| gain | validated J across the sweep: min–max | change / SE | change / J | matters? |",
        "|---|---|---|---|---|",
    ]
    for k, (grid, mean, se) in enumerate(sweeps):
        finite = mean < 900
        change = mean.max() - mean.min()
        ratio_se = change / max(se[np.argmin(mean)], 1e-12)
        lines.append(f"| {NAMES[k]} | {mean.min():.4f}–{mean.max():.4f} | {ratio_se:.0f} | "
                     f"{change / mean.min():.0%} | {'yes' if ratio_se >= 5 and change / mean.min() >= 0.05 else 'no'} |")
        inner = mean[finite] if finite.any() else mean
        lines.append(f"| {NAMES[k]}, finished points only | {inner.min():.4f}–{inner.max():.4f} | "
                     f"{(inner.max() - inner.min()) / max(se[np.argmin(mean)], 1e-12):.0f} | "
                     f"{(inner.max() - inner.min()) / inner.min():.0%} | |")
    lines += [
        "",
        "| gain | grid | validated J | SE |",
        "|---|---|---|---|",
    ]
    for k, (grid, mean, se) in enumerate(sweeps):
        for g, m, s in zip(grid, mean, se):
            lines.append(f"| {NAMES[k]} | {g:.1f} | {m:.4f} | {s:.4f} |")
    rel_se = best_se / best_v
    lines += [
        "",
        "## Noise at the best point",
        "",
        "| figure | value | target |",
        "|---|---|---|",
        f"| validation SE / validated J | {rel_se:.2%} | ≤ 1% |",
        f"| training J sd under perturbations of {PERTURBATION_FRACTION:.1%} of the box width "
        f"({PERTURBATIONS} points) / training J | {perturbation_sd / best_train:.2%} | ≤ 2% |",
        f"| training − validated J (the in-sample optimism) | {best_train - best_v:+.4f} | |",
        "",
        "## Does the optimum move across scenario groups?",
        "",
        f"A shared list of {len(candidates)} candidates (the best point, the paper gains, the 9 best samples, "
        "(0, 0, 15)) is scored on each group's training set; each group's best is validated on that group's "
        f"held-out set next to the best single vector {fmt(candidates[single])} (lowest mean training J over the "
        "groups). The difference, paired draw by draw, is the room an adaptive or RL policy could win.",
        "",
        "| clearance [mm] | payload [kg] | group's best gains | its validated J | single vector's validated J | "
        "difference ± SE (paired) | beyond 2 SE? |",
        "|---|---|---|---|---|---|---|",
    ]
    for clearance, payload, own, own_v, own_se, single_v, single_se, diff, diff_se in groups:
        lines.append(f"| {clearance:g} | {payload:g} | {fmt(own)} | {own_v:.4f} ± {own_se:.4f} | "
                     f"{single_v:.4f} ± {single_se:.4f} | {diff:+.4f} ± {diff_se:.4f} | "
                     f"{'yes' if diff < -2 * diff_se else 'no (tie)'} |")
    out.write_text("\n".join(lines) + "\n")
    _plots(out.parent, sweeps, best, train_costs, settling_term, finished, args.scenario, problem.validation_size)
    log(f"wrote {out} in {wall:.0f} s")
    problem.close()
    return 0


def _plots(folder: Path, sweeps, best, train_costs, settling_term, finished, scenario, draws) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 3, figsize=(12, 3.6), sharey=True)
    for k, (grid, mean, se) in enumerate(sweeps):
        shown = np.minimum(mean, 3.0)
        axes[k].fill_between(grid, shown - 2 * se, shown + 2 * se, alpha=0.3, label="± 2 SE")
        axes[k].plot(grid, shown, "o-", label="validated J (capped at 3 for display)")
        axes[k].axhline(1.0, color="grey", ls="--", lw=1, label="untuned")
        axes[k].axvline(best[k], color="k", lw=0.8)
        axes[k].set_xlabel(NAMES[k])
    axes[0].set_ylabel("validated J")
    axes[0].legend(fontsize=7)
    figure.suptitle(f"1-D sweeps through the best point (other gains fixed), {scenario}, {draws} held-out draws")
    figure.tight_layout()
    figure.savefig(folder / "problem_study_sweeps.png", dpi=110)
    plt.close(figure)

    figure, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    axes[0].hist(np.log10(train_costs), bins=40)
    axes[0].axvline(0.0, color="grey", ls="--", label="untuned (J = 1)")
    axes[0].set_xlabel("log10 training J")
    axes[0].set_ylabel("samples")
    axes[0].legend(fontsize=8)
    axes[1].hist(settling_term[finished], bins=30)
    axes[1].set_xlabel("settling term (1 = untuned), finished samples")
    figure.suptitle(f"{len(train_costs)} uniform samples of the paper's box, training set")
    figure.tight_layout()
    figure.savefig(folder / "problem_study_samples.png", dpi=110)
    plt.close(figure)


if __name__ == "__main__":
    sys.exit(main())
