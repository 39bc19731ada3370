"""The step control's accuracy contract: does a step control give the J a much finer one gives?

    python scripts/accuracy_contract.py [--draws 32] [--candidate NAME=FIELD:VALUE,...] ...
                                        [--out results/accuracy_contract.md]

Five PID gain vectors (GAIN_VECTORS: no PID, the paper's, the problem study's best, a pure
derivative one and the box's derivative edge) × the first `--draws` held-out draws of `paper`
are scored with REFERENCE (base step 1e-5 s, local-error tolerances /100) and with each
candidate step control (the default always, others with `--candidate`). Each J is normalised
by the no-PID run of its own step control, as a user of that step control gets it. A candidate
keeps the contract when, for every vector, its mean J is within 1% of the reference's mean (or
within 2 combined SE, whichever is larger), when the per-draw J over all (vector, draw) pairs
correlates with the reference's at r >= 0.95, and when it ranks the five vectors by mean J as
the reference does (a pair the reference does not resolve beyond 2 combined SE is a tie there,
so either order matches it).

That contract cannot be met by any step control coarser than about 2e-5 s, the pre-issue default
(1e-4 s) included: per-draw J is chaotic at the level of a few per cent, so r >= 0.95 fails at
every practical step, and the pre-issue default misses the mean of the derivative edge
(results/accuracy_contract.md). So the script also gives the revised contract that a default
change is held to, "no less accurate than before": PRE_ISSUE (the default before issue 27) is
always scored, and a candidate holds the revised contract when every vector's mean J is within
the tolerance above or no farther from the reference than PRE_ISSUE's, when its per-draw r is
at least PRE_ISSUE's less R_SLACK, and when its ranking matches the reference's as above. The
per-pair costs are kept beside `--out`
(`accuracy_contract.jsonl`, each row with its commit), and a rerun on the same commit resumes
from them (the reference takes most of the time).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fj_gym.bench.runner import provenance  # noqa: E402
from fj_gym.constants import PAPER_GAINS  # noqa: E402
from fj_gym.sim.stepping import StepControl, named_step_control  # noqa: E402
from fj_gym.task.episode import evaluate_many  # noqa: E402
from fj_gym.task.scenario import make_scenario  # noqa: E402
from fj_gym.task.scenario_sets import scenario_set  # noqa: E402

GAIN_VECTORS = {
    "no PID": None,
    "paper (10, 23, 25)": tuple(PAPER_GAINS),
    "study best (-4.38, 1.01, 13.89)": (-4.38, 1.01, 13.89),
    "(0, 0, 15)": (0.0, 0.0, 15.0),
    "D edge (0, 0, 30)": (0.0, 0.0, 30.0),  # the box edge of Kd: half the D term's stability limit
}
REFERENCE = StepControl(base_step=1e-5, max_level=6, atol_eccentricity=1e-10, atol_angle=1e-8)
MEAN_TOLERANCE = 0.01
SE_MULTIPLE = 2.0
MIN_CORRELATION = 0.95
# The default before issue 27 changed it, and how much lower a candidate's per-draw r may be.
PRE_ISSUE = StepControl(base_step=1e-4, max_level=6, atol_eccentricity=1e-8, atol_angle=1e-6, newton_tol=1e-8,
                        max_newton=20)
R_SLACK = 0.02


def costs_of(step: StepControl, draws: tuple, rows_path: Path, commit: str) -> tuple[dict, float]:
    """{vector name: (draws,) J} for one step control, resumed from rows_path (rows of the same
    commit only); and the CPU seconds spent."""
    key = repr(step)
    done = {}
    if rows_path.is_file():
        for line in rows_path.read_text().splitlines():
            row = json.loads(line)
            if row["step"] == key and row["draws"] == len(draws) and row.get("commit") == commit:
                done[row["vector"]] = (np.array(row["costs"]), row["cpu_s"])
    cpu_total = 0.0
    for name, gains in GAIN_VECTORS.items():
        if name not in done:
            started = time.process_time()
            metrics = evaluate_many(list(draws), [gains] * len(draws), step=step)
            cpu = time.process_time() - started
            costs = np.array([m.cost for m in metrics])
            with rows_path.open("a") as out:
                out.write(json.dumps({"step": key, "vector": name, "draws": len(draws), "costs": costs.tolist(),
                                      "cpu_s": cpu, "commit": commit}) + "\n")
            done[name] = (costs, cpu)
        cpu_total += done[name][1]
    return {name: done[name][0] for name in GAIN_VECTORS}, cpu_total


def standard_error(costs: np.ndarray) -> float:
    """SE of the mean J over draws."""
    return float(costs.std(ddof=1) / np.sqrt(len(costs)))


def combined_se(a: np.ndarray, b: np.ndarray) -> float:
    """SE of the difference of two independent means."""
    return float(np.hypot(standard_error(a), standard_error(b)))


def verdict(candidate: dict, reference: dict) -> dict:
    """The contract's three checks for one candidate against the reference."""
    per_vector = {}
    for name in GAIN_VECTORS:
        a, b = candidate[name], reference[name]
        se = combined_se(a, b)
        gap = float(a.mean() - b.mean())
        allowed = max(MEAN_TOLERANCE * abs(b.mean()), SE_MULTIPLE * se)
        per_vector[name] = {"mean": float(a.mean()), "reference": float(b.mean()), "gap": gap, "se": se,
                            "allowed": allowed, "ok": abs(gap) <= allowed,
                            "r": float(np.corrcoef(a, b)[0, 1]) if a.std() > 0 and b.std() > 0 else float("nan")}
    every_a = np.concatenate([candidate[name] for name in GAIN_VECTORS])
    every_b = np.concatenate([reference[name] for name in GAIN_VECTORS])
    correlation = float(np.corrcoef(every_a, every_b)[0, 1])
    swaps = ranking_swaps(candidate, reference)
    means_ok = all(v["ok"] for v in per_vector.values())
    ranking = sorted(GAIN_VECTORS, key=lambda name: candidate[name].mean())
    return {"per_vector": per_vector, "r": correlation, "same_ranking": not swaps, "swaps": swaps,
            "ranking": ranking, "holds": means_ok and correlation >= MIN_CORRELATION and not swaps}


def revised_verdict(check: dict, pre_issue: dict) -> bool:
    """The revised contract: no vector's mean farther from the reference than the tolerance or
    than PRE_ISSUE's, r no lower than PRE_ISSUE's less R_SLACK, and the same ranking."""
    means_ok = all(v["ok"] or abs(v["gap"]) <= abs(pre_issue["per_vector"][name]["gap"])
                   for name, v in check["per_vector"].items())
    return means_ok and check["r"] >= pre_issue["r"] - R_SLACK and check["same_ranking"]


def ranking_swaps(candidate: dict, reference: dict) -> list[tuple[str, str]]:
    """Pairs of vectors the candidate orders the other way round from the reference, where the
    reference resolves the order: their reference means differ by more than SE_MULTIPLE combined
    SE. A pair inside that is a tie in the reference, and either order agrees with it."""
    swaps = []
    names = list(GAIN_VECTORS)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            ra, rb = reference[a], reference[b]
            se = combined_se(ra, rb)
            gap = ra.mean() - rb.mean()
            if abs(gap) > SE_MULTIPLE * se and np.sign(candidate[a].mean() - candidate[b].mean()) != np.sign(gap):
                swaps.append((a, b))
    return swaps


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--draws", type=int, default=32, help="held-out draws of `paper` per gain vector")
    parser.add_argument("--candidate", action="append", default=[], metavar="NAME=FIELD:VALUE,...",
                        help="a step control to check beside the default, e.g. base-2.5e-4=base_step:2.5e-4")
    parser.add_argument("--out", default=str(ROOT / "results" / "accuracy_contract.md"))
    args = parser.parse_args(argv)
    if args.draws < 3:
        parser.error(f"--draws: expected an integer >= 3, got {args.draws}")
    period = make_scenario("paper").control_period_s
    try:
        candidates = [("default", StepControl())] + [named_step_control(text, period) for text in args.candidate]
        if StepControl() != PRE_ISSUE:
            candidates.insert(1, ("pre-issue default", PRE_ISSUE))
    except (ValueError, TypeError) as error:
        parser.error(f"--candidate {error}")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    rows_path = out.with_suffix(".jsonl")
    source = provenance()
    commit = f"{source.git_commit}{'-dirty' if source.git_dirty else ''}"
    draws = scenario_set(make_scenario("paper"), "validation", args.draws)
    reference, reference_cpu = costs_of(REFERENCE, draws, rows_path, commit)
    results = []
    for name, step in candidates:
        costs, cpu = costs_of(step, draws, rows_path, commit)
        results.append((name, step, cpu, verdict(costs, reference)))
    pre_issue = next(check for _, step, _, check in results if step == PRE_ISSUE)
    for _, _, _, check in results:
        check["revised"] = revised_verdict(check, pre_issue)
    write_report(out, args, results, reference, reference_cpu, source)
    for name, _, _, check in results:
        print(f"{name}: contract {'holds' if check['holds'] else 'fails'}, revised contract "
              f"{'holds' if check['revised'] else 'fails'} (r = {check['r']:.3f})")
    return 0


def write_report(out: Path, args, results: list, reference: dict, reference_cpu: float, source) -> None:
    command = "python scripts/accuracy_contract.py" + "".join(f" --candidate {c}" for c in args.candidate)
    if args.draws != 32:
        command += f" --draws {args.draws}"
    lines = ["# Accuracy contract of the step control", "",
             f"Rebuilt by `{command}` (per-pair costs in `{out.with_suffix('.jsonl').name}`; a rerun resumes "
             f"from them). Commit {source.git_commit} (dirty tree: {source.git_dirty}).", "",
             f"Reference: {REFERENCE} ({reference_cpu:.0f} CPU s). {args.draws} held-out draws of `paper` per gain "
             "vector; each J is normalised by its own step control's no-PID run. The contract: every vector's mean "
             f"J within {MEAN_TOLERANCE:.0%} of the reference's (or {SE_MULTIPLE:g} combined SE, whichever is "
             f"larger), per-draw r >= {MIN_CORRELATION} over all (vector, draw) pairs, the same ranking of the "
             f"vectors (a pair whose reference means are within {SE_MULTIPLE:g} combined SE is a tie, which either "
             "order matches). CPU seconds are process CPU time of the scoring on this machine (a rough cost figure; "
             "the speed figures are `fj-perf`'s).", "",
             f"The revised contract (\"no less accurate than before\"): every vector's mean J within that tolerance "
             f"or no farther from the reference than the pre-issue default's ({PRE_ISSUE}), per-draw r at least the "
             f"pre-issue default's less {R_SLACK:g}, and the same ranking. The contract as issue 27 states it fails "
             "for every step control coarser than about 2e-5 s, the pre-issue default included (see the module "
             "docstring).", "",
             "| step control | CPU s | contract | revised contract | r (all pairs) | same ranking |",
             "|---|---|---|---|---|---|"]
    for name, step, cpu, check in results:
        lines.append(f"| {name}: {step} | {cpu:.0f} | **{'holds' if check['holds'] else 'fails'}** | "
                     f"**{'holds' if check['revised'] else 'fails'}** | {check['r']:.3f} | {check['same_ranking']} |")
    for name, _, _, check in results:
        lines += ["", f"## {name}", "", "| gain vector | mean J | reference | gap | allowed | within | r per draw |",
                  "|---|---|---|---|---|---|---|"]
        for vector, v in check["per_vector"].items():
            lines.append(f"| {vector} | {v['mean']:.4f} | {v['reference']:.4f} | {v['gap']:+.4f} | {v['allowed']:.4f} "
                         f"| {v['ok']} | {v['r']:.3f} |")
        swaps = "; ".join(f"{a} / {b}" for a, b in check["swaps"]) or "none"
        lines.append(f"\nRanking (best first): {', '.join(check['ranking'])}. Pairs ordered against the "
                     f"reference: {swaps}.")
    lines += ["", "## The reference", "", "| gain vector | mean J | SE |", "|---|---|---|"]
    for vector, costs in reference.items():
        lines.append(f"| {vector} | {costs.mean():.4f} | {standard_error(costs):.4f} |")
    out.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    sys.exit(main())
