"""Scan (gains, draw) pairs for runs that end for a numerical reason rather than the controller's.

    python scripts/integrator_scan.py [--uniform 1000] [--per-joint 500] [--incumbent-draws 5]
                                      [--draws 256] [--out results/integrator_scan.md]

Pairs: uniform 3-D gain vectors in the box, uniform 18-D per-joint vectors, and every distinct
incumbent of `results/bench/paper/runs.jsonl` on `--incumbent-draws` draws each, each on a
held-out (`validation`) draw of `paper` picked uniformly from the first `--draws` (beyond the
bench's 128). Every pair runs with the default step control; the report counts the runs by how
they ended (finished, or the divergence cause). Every run that ends as an integrator failure is
rerun with a finer reference step control (REFERENCE_STEP: base step /4, two more halvings, three
times the Newton iterations): if it finishes there, the default's failure is a step-control
failure; if it diverges there too, it is a genuine blow-up. The draws and gains come from fixed
seeds, so the scan is the same on every machine; its per-pair rows are kept in `--out`'s folder
(`integrator_scan.jsonl`) and a rerun resumes from them.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fj_gym.bench.runner import provenance  # noqa: E402
from fj_gym.bench.storage import read_runs  # noqa: E402
from fj_gym.constants import PID_HIGH, PID_LOW  # noqa: E402
from fj_gym.envs.options import resolve_scenario  # noqa: E402
from fj_gym.sim.closed_loop import DIVERGENCE_CAUSES, INTEGRATOR_FAILURE  # noqa: E402
from fj_gym.sim.stepping import StepControl  # noqa: E402
from fj_gym.task.episode import evaluate, evaluate_many  # noqa: E402
from fj_gym.task.scenario_sets import scenario_set  # noqa: E402

REFERENCE_STEP = StepControl(base_step=2.5e-5, max_level=8, max_newton=60)
SCAN_SEED = 20261222
BATCH = 32


def scan_pairs(uniform: int, per_joint: int, incumbent_draws: int, draws: int, bench: Path) -> list[dict]:
    """The scan's (kind, gains, draw) pairs, from fixed seeds."""
    rng = np.random.default_rng(SCAN_SEED)
    pairs = [{"kind": "uniform", "gains": rng.uniform(PID_LOW, PID_HIGH).tolist()} for _ in range(uniform)]
    pairs += [{"kind": "per-joint", "gains": rng.uniform(np.tile(PID_LOW, 6), np.tile(PID_HIGH, 6)).tolist()}
              for _ in range(per_joint)]
    incumbents = []
    if (bench / "runs.jsonl").is_file():
        seen = set()
        for row in read_runs(bench / "runs.jsonl"):
            gains = row.get("best_gains")
            if row.get("kind") == "tuner" and gains and tuple(gains) not in seen:
                seen.add(tuple(gains))
                incumbents.append(list(map(float, gains)))
    pairs += [{"kind": "incumbent", "gains": gains} for gains in incumbents for _ in range(incumbent_draws)]
    for pair in pairs:
        pair["draw"] = int(rng.integers(draws))
    return pairs


def pair_key(pair: dict) -> str:
    return json.dumps([pair["kind"], pair["gains"], pair["draw"]])


def run_pairs(pairs: list[dict], draws: tuple, rows_path: Path, progress: bool) -> list[dict]:
    """Each pair's outcome with the default step control, resumed from rows_path (matched by kind,
    gains and draw); rows_path is rewritten to hold exactly these pairs' rows, in order."""
    done = {}
    if rows_path.is_file():
        for line in rows_path.read_text().splitlines():
            row = json.loads(line)
            done[pair_key(row)] = row
    todo = [pair for pair in pairs if pair_key(pair) not in done]
    with rows_path.open("a") as out:
        for start in range(0, len(todo), BATCH):
            batch = todo[start:start + BATCH]
            metrics = evaluate_many([draws[pair["draw"]] for pair in batch], [pair["gains"] for pair in batch])
            for pair, m in zip(batch, metrics):
                row = {**pair, "cost": m.cost, "diverged": m.diverged, "reason": m.diverged_reason}
                done[pair_key(pair)] = row
                out.write(json.dumps(row) + "\n")
            out.flush()
            if progress:
                print(f"{start + len(batch)}/{len(todo)} new pairs", flush=True)
    rows = [done[pair_key(pair)] for pair in pairs]
    rows_path.write_text("".join(json.dumps(row) + "\n" for row in rows))
    return rows


def cause_of(row: dict) -> str:
    if not row["diverged"]:
        return "finished"
    for cause in DIVERGENCE_CAUSES[1:]:
        if f"({cause})" in row["reason"]:
            return cause
    return row["reason"] or "diverged"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--uniform", type=int, default=1000, help="uniform 3-D gain vectors")
    parser.add_argument("--per-joint", type=int, default=500, help="uniform 18-D gain vectors")
    parser.add_argument("--incumbent-draws", type=int, default=5, help="draws per bench incumbent")
    parser.add_argument("--draws", type=int, default=256, help="pick draws from the first N validation draws")
    parser.add_argument("--bench", default=str(ROOT / "results" / "bench" / "paper"))
    parser.add_argument("--out", default=str(ROOT / "results" / "integrator_scan.md"))
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    for name in ("uniform", "per_joint", "incumbent_draws"):
        if getattr(args, name) < 0:
            parser.error(f"--{name.replace('_', '-')}: expected an integer >= 0, got {getattr(args, name)}")
    if args.draws < 1:
        parser.error(f"--draws: expected a positive integer, got {args.draws}")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    source = provenance()
    pairs = scan_pairs(args.uniform, args.per_joint, args.incumbent_draws, args.draws, Path(args.bench))
    if not pairs:
        parser.error("nothing to scan: every count is 0")
    draws = scenario_set(resolve_scenario("paper"), "validation", args.draws)
    rows = run_pairs(pairs, draws, out.with_suffix(".jsonl"), not args.no_progress)
    failures = [row for row in rows if cause_of(row) == DIVERGENCE_CAUSES[INTEGRATOR_FAILURE]]
    reruns = []
    for row in failures:
        finer, _ = evaluate(draws[row["draw"]], row["gains"], step=REFERENCE_STEP)
        reruns.append((row, finer))
    wall = time.perf_counter() - started
    write_report(out, args, rows, reruns, wall, source)
    finishing = sum(not finer.diverged for _, finer in reruns)
    print(f"wrote {out}: {len(rows)} pairs, {len(failures)} integrator failures, {finishing} of them finish "
          "with the finer reference step control")
    return 0


def write_report(out: Path, args, rows: list[dict], reruns: list, wall: float, source) -> None:
    kinds = list(dict.fromkeys(row["kind"] for row in rows))
    causes = ["finished"] + list(DIVERGENCE_CAUSES[1:])
    counts = {kind: Counter(cause_of(row) for row in rows if row["kind"] == kind) for kind in kinds}
    total = Counter(cause_of(row) for row in rows)
    command = (f"python scripts/integrator_scan.py --uniform {args.uniform} --per-joint {args.per_joint} "
               f"--incumbent-draws {args.incumbent_draws} --draws {args.draws}")
    lines = ["# Integrator-failure scan: how closed-loop runs end", "",
             f"Rebuilt by `{command}` ({wall:.0f} s on this machine; the per-pair rows are in "
             f"`{out.with_suffix('.jsonl').name}`, and a rerun resumes from them). Commit "
             f"{source.git_commit} (dirty tree: {source.git_dirty}).", "",
             f"{len(rows)} (gains, draw) pairs on held-out draws of `paper` (indices 0 to {args.draws - 1}), "
             f"default step control ({StepControl()}).", "",
             "| how the run ended | " + " | ".join(kinds) + " | all |", "|---" * (len(kinds) + 2) + "|"]
    for cause in causes:
        lines.append(f"| {cause} | " + " | ".join(str(counts[kind][cause]) for kind in kinds) +
                     f" | {total[cause]} |")
    finishing = [(row, finer) for row, finer in reruns if not finer.diverged]
    lines += ["", f"**Integrator failures: {len(reruns)}; of them {len(finishing)} finish with the finer reference "
              f"step control** ({REFERENCE_STEP}), so {len(reruns) - len(finishing)} are genuine blow-ups "
              "that no finer step gets through."]
    if reruns:
        lines += ["", "| kind | draw | gains | default | finer reference |", "|---|---|---|---|---|"]
        for row, finer in reruns:
            gains = ", ".join(f"{g:.3g}" for g in row["gains"])
            lines.append(f"| {row['kind']} | {row['draw']} | ({gains}) | {row['reason']} | "
                         f"{finer.diverged_reason or f'finished, J = {finer.cost:.4g}'} |")
    out.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    sys.exit(main())
