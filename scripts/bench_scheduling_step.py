"""Wall time of a scheduling-mode step, with and without reusing the loop's typed lists.

Prints one line per configuration and round, and with --write a Markdown table. `_loop_lists`
keeps the typed lists of the last `run_episodes` call; "rebuilt" patches it to build them anew
each call, as before. The figures in results/scheduling_step.md::

    NUMBA_NUM_THREADS=2 python scripts/bench_scheduling_step.py --write results/scheduling_step.md
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def time_steps(num_envs: int, steps: int) -> float:
    import gymnasium as gym

    import fj_gym

    envs = gym.make_vec(fj_gym.ENV_ID, num_envs=num_envs, vectorization_mode="vector_entry_point",
                        scenario="paper", mode="scheduling", segment_s=0.1, normalize_actions=True)
    envs.reset(seed=0)
    actions = np.zeros((num_envs, 3))
    envs.step(actions)
    started = time.perf_counter()
    for _ in range(steps):
        envs.step(actions)
    wall = time.perf_counter() - started
    envs.close()
    return wall / steps


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--envs", default="1,8", help="comma-separated sub-env counts")
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--write", help="Markdown file for the table")
    args = parser.parse_args(argv)
    import fj_gym.sim.closed_loop as closed_loop

    reuse = closed_loop._loop_lists

    def rebuilt(episodes):
        closed_loop._LAST_LOOP_LISTS = None
        return reuse(episodes)

    counts = [int(count) for count in args.envs.split(",")]
    walls: dict = {}
    for round_ in range(args.rounds):
        for count in counts:
            for label, lists in (("reused", reuse), ("rebuilt", rebuilt)):
                closed_loop._loop_lists = lists
                per_step = time_steps(count, args.steps)
                walls.setdefault((count, label), []).append(per_step)
                print(f"round {round_}: {count} envs, {label:8s} {1e3 * per_step:7.2f} ms per step")
    closed_loop._loop_lists = reuse
    if args.write:
        lines = ["# Scheduling-mode step: typed lists reused or rebuilt", "",
                 "Command: `NUMBA_NUM_THREADS=2 python scripts/bench_scheduling_step.py --write "
                 f"{args.write}` (`paper`, 100 ms segments, zero actions, {args.steps} steps a round, "
                 f"{args.rounds} rounds interleaved; numbers from the machine that ran it).", "",
                 "| sub-envs | lists reused [ms/step] | lists rebuilt [ms/step] | ratio |", "|---|---|---|---|"]
        for count in counts:
            reused_ms = 1e3 * float(np.median(walls[(count, "reused")]))
            rebuilt_ms = 1e3 * float(np.median(walls[(count, "rebuilt")]))
            lines.append(f"| {count} | {reused_ms:.2f} | {rebuilt_ms:.2f} | {reused_ms / rebuilt_ms:.2f} |")
        Path(args.write).write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
