"""Closed-loop speed of this tree against another commit, A/B interleaved (issue 27's acceptance figure).

    python scripts/speed_ab.py [--base 41f691b] [--rounds 5] [--vector 16] [--evaluations 8]
                               [--out results/speed_ab.md]

Each tree runs with its own default step control, in its own process (its own packages first on
sys.path), one tree at a time: round r runs the base tree, then this one (the order alternates by
round, so a drift of the machine's load touches both alike). A run measures, through each tree's
own public code: one `paper` episode on one core (`fj_gym.cli.perf.measure_closed_loop`, gains
(10, 23, 25), median of 3), N `paper` evaluations through the vector env on every core
(`fj_gym.cli.perf_vector.vector_figures`) and charged evaluations of the tuning objective (8
training draws each, batched; `TuningProblem.evaluate`). The base commit is checked out as a
detached git worktree under a temporary folder; the first run of each tree only fills numba's
cache and is not counted. Speed-up = base time / this tree's time, medians over rounds.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fj_gym.bench.runner import provenance  # noqa: E402

WORKER = """
import json, sys, time
import numpy as np
from fj_gym.cli.perf import measure_closed_loop
from fj_gym.cli.perf_vector import vector_figures
from fj_gym.constants import PID_HIGH, PID_LOW
from fj_gym.sim.stepping import StepControl
from fj_gym.tuning.problem import TuningProblem
vector, evaluations = int(sys.argv[1]), int(sys.argv[2])
closed = measure_closed_loop(repeats=3)
vec = vector_figures(vector) if vector else None
points = np.asarray(PID_LOW) + (np.asarray(PID_HIGH) - np.asarray(PID_LOW)) * np.random.default_rng(0).random((evaluations, 3))
problem = TuningProblem({"scenario": "paper"}, budget=evaluations + 1, seed=0)
problem.evaluate(points[:1])  # the no-PID baselines of the training draws, off the clock
started = time.perf_counter()
problem.evaluate(points)
evaluation_s = (time.perf_counter() - started) / evaluations
problem.close()
print(json.dumps({"episode_s": closed["closed_loop_wall_s_paper_gains"], "episode_sim_s": closed["closed_loop_episode_s"],
                  "vector_s_per_evaluation": vec["vector_s"] / vec["population"] if vec else None,
                  "charged_evaluation_s": evaluation_s, "step_control": repr(StepControl())}))
"""
FIGURES = (("episode_s", "one `paper` episode, 1 core [s]"),
           ("vector_s_per_evaluation", "vector env, per evaluation, all cores [s]"),
           ("charged_evaluation_s", "charged evaluation (8 training draws), all cores [s]"))


def run_tree(tree: Path, vector: int, evaluations: int) -> dict:
    """One measurement in a fresh process whose imports come from `tree`."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    done = subprocess.run([sys.executable, "-c", WORKER, str(vector), str(evaluations)], cwd=tree, env=env,
                          capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"speed_ab: the run in {tree} failed: {done.stderr.strip().splitlines()[-1:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", default="41f691b", help="the commit to compare against")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--vector", type=int, default=16, help="vector-env evaluations per run (0: skip)")
    parser.add_argument("--evaluations", type=int, default=8, help="charged evaluations per run")
    parser.add_argument("--out", default=str(ROOT / "results" / "speed_ab.md"))
    args = parser.parse_args(argv)
    for name in ("rounds", "evaluations"):
        if getattr(args, name) < 1:
            parser.error(f"--{name}: expected a positive integer, got {getattr(args, name)}")
    if args.vector < 0:
        parser.error(f"--vector: expected an integer >= 0, got {args.vector}")
    source = provenance()
    base_commit = subprocess.run(["git", "rev-parse", args.base], cwd=ROOT, capture_output=True, text=True)
    if base_commit.returncode != 0:
        parser.error(f"--base: {args.base!r} is not a commit of this repository")
    base_commit = base_commit.stdout.strip()
    with tempfile.TemporaryDirectory(prefix="speed_ab_") as folder:
        base_tree = Path(folder) / "base"
        subprocess.run(["git", "worktree", "add", "--detach", str(base_tree), base_commit], cwd=ROOT, check=True,
                       capture_output=True)
        try:
            trees = {"base": base_tree, "head": ROOT}
            for tree in trees.values():  # fill each tree's numba cache, off the record
                run_tree(tree, 0, 1)
            runs = {name: [] for name in trees}
            for round_index in range(args.rounds):
                order = ("base", "head") if round_index % 2 == 0 else ("head", "base")
                for name in order:
                    runs[name].append(run_tree(trees[name], args.vector, args.evaluations))
                    print(f"round {round_index + 1}/{args.rounds} {name}: {runs[name][-1]}", file=sys.stderr)
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(base_tree)], cwd=ROOT, capture_output=True)
    write_report(Path(args.out), args, base_commit, source, runs)
    return 0


def write_report(out: Path, args, base_commit: str, source, runs: dict) -> None:
    command = ("python scripts/speed_ab.py " + f"--base {args.base} --rounds {args.rounds} --vector {args.vector} "
               f"--evaluations {args.evaluations}")
    lines = ["# Closed-loop speed against the commit before issue 27, A/B interleaved", "",
             f"Rebuilt by `{command}`. This tree: commit {source.git_commit} (dirty tree: {source.git_dirty}); "
             f"base: commit {base_commit}. Each tree at its own default step control "
             f"(base: `{runs['base'][0]['step_control']}`; this tree: `{runs['head'][0]['step_control']}`). "
             f"Medians over {args.rounds} interleaved rounds on this machine; speed-up = base / this tree.", "",
             "| figure | base | this tree | speed-up | per round |", "|---|---|---|---|---|"]
    for key, label in FIGURES:
        base = [run[key] for run in runs["base"] if run[key] is not None]
        head = [run[key] for run in runs["head"] if run[key] is not None]
        if not base or not head:
            continue
        ratios = ", ".join(f"{b / h:.2f}" for b, h in zip(base, head))
        lines.append(f"| {label} | {np.median(base):.4f} | {np.median(head):.4f} | "
                     f"{np.median(base) / np.median(head):.2f}× | {ratios} |")
    out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    raise SystemExit(main())
