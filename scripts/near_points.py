"""Two nearly identical gain vectors, two different scores: the 0.844 vs 0.798 discrepancy, rerun on one commit (issue 30).

    python scripts/near_points.py [--draws 32] [--cloud 16] [--rerun-searches] [--out results/near_points.md]
    python scripts/near_points.py --quick     # smoke run: `short`, 4 cloud points, 2 draws (seconds)

results/paper/README.md (written at 3ba92e1: `fj-bench paper`, AFSA with 3 prey tries, 1,200
evaluations) reports J = 0.844 at (−8.87, 4.15, 4.01); results/afsa_paper.md (b114669:
scripts/afsa_paper.py, AFSA with 100 prey tries, 5,000 evaluations) reports 0.798 at (−8.86, 4.14, 4.02).
Both are the in-sample J of one `paper` episode (`TuningProblem(scenario_set=None)`, seed 0, default
PID form), 0.01 apart in each gain and 0.046 apart in J. On this one commit, the script scores:

1. both printed points (two decimals: the files do not keep more) on that same single episode;
2. the segment between them (11 points) and a cloud of --cloud points within ±0.01 of each gain
   around each: the single-episode J's local spread at that scale;
3. both points on --draws held-out draws (mean ± SE; the same draws, so their difference is paired);
4. with --rerun-searches, the two searches themselves (`fj_gym.bench.paper_long.long_run` with the
   files' settings; ~20 min on 2 cores), for their exact incumbents and in-sample J on this commit.

and writes which explanation the numbers support: a local spread of the single-episode J at the
0.01 scale comparable to 0.046 (a rough objective: one episode's J is chaotic in the gains), or
a small spread with the gap reproduced neither (the model changed between the two commits).
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import fj_gym
from fj_gym.bench.paper_heldout import heldout_metrics, mean_se
from fj_gym.bench.runner import provenance

POINTS = {"results/paper/README.md (3ba92e1)": ((-8.87, 4.15, 4.01), 0.8444),
          "results/afsa_paper.md (b114669)": ((-8.86, 4.14, 4.02), 0.7977)}
STEP = 0.01  # the printed gains' last digit
CLOUD_SEED = 30


def single_episode(points, scenario: str) -> np.ndarray:
    """In-sample J of each point on one episode of `scenario` (the tuning objective of both files)."""
    problem = fj_gym.TuningProblem({"scenario": scenario}, budget=len(points), seed=0, scenario_set=None)
    costs, _ = problem.evaluate(np.asarray(points, dtype=float))
    problem.close()
    return np.asarray(costs, dtype=float)


def searches(scenario: str, quick: bool, log) -> list[dict]:
    """The two AFSA searches rerun: (3 tries, 1,200) as `fj-bench paper` then, (100 tries, 5,000) as scripts/afsa_paper.py."""
    from fj_gym.bench.paper_long import long_run

    budgets = ((3, 12), (100, 24)) if quick else ((3, 1200), (100, 5000))
    with tempfile.TemporaryDirectory() as folder:
        return [long_run(Path(folder) / str(tries), "afsa", "default", scenario, budget, 0, "single",
                         2 if quick else None, {"try_number": tries}, log) for tries, budget in budgets]


def run(scenario: str, draws: int, cloud: int, rerun: bool, quick: bool, log=print) -> dict:
    (a, _), (b, _) = POINTS.values()
    segment = [tuple(np.asarray(a) + t * (np.asarray(b) - np.asarray(a))) for t in np.linspace(0, 1, 11)]
    rng = np.random.default_rng(CLOUD_SEED)
    clouds = [[tuple(np.asarray(p) + rng.uniform(-STEP, STEP, 3)) for _ in range(cloud)] for p in (a, b)]
    log(f"near_points: {2 + len(segment) + 2 * cloud} single episodes of `{scenario}` ...")
    costs = single_episode([a, b, *segment, *clouds[0], *clouds[1]], scenario)
    log(f"near_points: both points on {draws} held-out draws ...")
    held = heldout_metrics([a, b], None, draws, scenario)
    per_draw = np.array([[m.cost for m in vector] for vector in held])
    return {"single": costs[:2], "segment": costs[2:13], "clouds": (costs[13:13 + cloud], costs[13 + cloud:]),
            "held_out": [mean_se(row) for row in per_draw], "difference": mean_se(per_draw[0] - per_draw[1]),
            "searches": searches(scenario, quick, log) if rerun else []}


def markdown(result: dict, command: str, scenario: str, draws: int, wall: float) -> str:
    source = provenance()
    spread = np.concatenate(result["clouds"])
    gap = abs(result["single"][0] - result["single"][1])
    local_sd = float(np.std(spread, ddof=1)) if spread.size > 1 else 0.0
    lines = ["# The 0.844 vs 0.798 discrepancy, rerun on one commit", "",
             f"Command: `{command}` ({wall:.0f} s), commit {source.git_commit}{' (dirty)' if source.git_dirty else ''}.",
             "", "| where | point | J there | J here, one `" + scenario + "` episode | held out here, "
             f"{draws} draws |", "|---|---|---|---|---|"]
    for (label, (point, then)), now, held in zip(POINTS.items(), result["single"], result["held_out"]):
        lines.append(f"| {label} | {point} | {then:.4f} | {now:.4f} | {held[0]:.4f} ± {held[1]:.4f} |")
    diff = result["difference"]
    lines += ["", f"- Single-episode gap here: {gap:.4f}.",
              f"- Segment between them (11 points): J from {result['segment'].min():.4f} to {result['segment'].max():.4f}.",
              f"- Cloud within ±{STEP:g} of each gain ({spread.size} points): sd {local_sd:.4f}, range "
              f"{spread.min():.4f}-{spread.max():.4f}.",
              f"- Held-out difference (paired, first − second): {diff[0]:+.4f} ± {diff[1]:.4f}."]
    for run in result["searches"]:
        lines.append(f"- Search rerun (try_number {run['try_number']}, {run['budget']} evaluations): incumbent "
                     f"{tuple(round(g, 4) for g in run['best_gains'])}, in-sample J {run['best_cost']:.4f}, held out "
                     f"{run['validated'][0]:.4f} ± {run['validated'][1]:.4f}.")
    then = [score for _, score in POINTS.values()]
    then_gap = abs(then[0] - then[1])
    rough = spread.max() - spread.min() >= then_gap or (local_sd > 0 and then_gap <= 4 * local_sd)
    drift = max(abs(now - old) for now, old in zip(result["single"], then))
    held_same = abs(diff[0]) <= 2 * diff[1]
    lines += ["", "**Explanation.** " + (
        f"The single-episode J is rough at the printed gains' last digit: points within ±{STEP:g} of these spread "
        f"over {spread.max() - spread.min():.4f} (sd {local_sd:.4f}), as wide as the files' gap of {then_gap:.4f}, so "
        "the two scores are two samples of one chaotic objective (which clearance impact sets a ripple extreme "
        "moves with any perturbation, docs/findings.md), not a discrepancy between the points."
        if rough else
        f"The single-episode J is smooth at the {STEP:g} scale here (spread {spread.max() - spread.min():.4f} < the "
        f"files' gap {then_gap:.4f}), so the gap does not come from the objective's roughness.")
        + f" On this commit the points' single-episode J moved by up to {drift:.4f} from the files' values"
        + (" (the model or the objective changed since they were written)." if drift > 0.005 else ".")
        + (f" Held out, they do not differ beyond 2 paired SE ({diff[0]:+.4f} ± {diff[1]:.4f})." if held_same else
           f" Held out, they differ by {diff[0]:+.4f} ± {diff[1]:.4f} (paired).")]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--draws", type=int, default=32, help="held-out draws of both points (default 32)")
    parser.add_argument("--cloud", type=int, default=16, help="perturbed points around each (default 16)")
    parser.add_argument("--rerun-searches", action="store_true", help="rerun both AFSA searches (~20 min)")
    parser.add_argument("--quick", action="store_true", help="`short`, 4 cloud points, 2 draws: a smoke run")
    parser.add_argument("--out", default=None, help="results file (default results/near_points.md; "
                                                    "with --quick none unless given)")
    args = parser.parse_args(argv)
    for name in ("draws", "cloud"):
        if getattr(args, name) < 1:
            parser.error(f"--{name}: expected a positive integer, got {getattr(args, name)}")
    scenario, draws, cloud = ("short", 2, 4) if args.quick else ("paper", args.draws, args.cloud)
    started = time.perf_counter()
    result = run(scenario, draws, cloud, args.rerun_searches, args.quick, log=lambda text: print(text, file=sys.stderr))
    text = markdown(result, "python scripts/near_points.py" + (" " + " ".join(argv) if argv else ""), scenario, draws,
                    time.perf_counter() - started)
    print(text)
    out = args.out or (None if args.quick else "results/near_points.md")
    if out:
        Path(out).write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
