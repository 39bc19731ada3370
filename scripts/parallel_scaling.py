"""How much of a second core this machine delivers: one closed-loop `paper` episode alone, two at
once as threads (one `run_episodes` call, the vector env's path) and two at once as processes.

If two threads are as slow as two processes, the loss is the host's (shared physical cores,
memory bandwidth, a busy neighbour), not the simulator's; every evaluations-per-second figure
on two cores scales with it.

    python scripts/parallel_scaling.py [--rounds 5] [--write results/parallel_scaling.md]
"""
from __future__ import annotations

import argparse
import datetime
import multiprocessing as mp
import time
from pathlib import Path

import numpy as np

from fj_gym.constants import PAPER_GAINS as GAINS


def _episodes(count: int) -> float:
    """Wall time [s] of `count` fresh `paper` episodes at GAINS in one run_episodes call."""
    from fj_gym.sim.closed_loop import pid_gain_matrix, run_episodes
    from fj_gym.task.episode import start_episode
    from fj_gym.task.scenario import make_scenario

    scenario = make_scenario("paper")
    episodes = [start_episode(scenario) for _ in range(count)]
    pid = np.stack([pid_gain_matrix(GAINS)] * count)
    return run_episodes(episodes, pid, np.ones(count, dtype=bool))


def _process(rounds: int, barrier, results) -> None:
    _episodes(1)  # compile and caches
    barrier.wait()  # everyone warm before the first round
    for _ in range(rounds):
        barrier.wait()
        results.put(_episodes(1))


def measure(rounds: int) -> dict:
    """Each round runs the three cases back to back, so drift in the host's speed hits all three."""
    context = mp.get_context("spawn")
    barrier, results = context.Barrier(3), context.Queue()  # this process + two workers
    workers = [context.Process(target=_process, args=(rounds, barrier, results)) for _ in range(2)]
    for worker in workers:
        worker.start()
    _episodes(1)
    barrier.wait()  # the workers' warm-up must not overlap the first round
    alone, threads, processes = [], [], []
    for _ in range(rounds):
        alone.append(_episodes(1))
        threads.append(_episodes(2))
        barrier.wait()  # the workers start their episode together; this process waits for both
        processes.append(max(results.get(), results.get()))
    for worker in workers:
        worker.join()
    alone, threads, processes = map(np.array, (alone, threads, processes))
    return {"alone_s": np.median(alone), "threads_s": np.median(threads), "processes_s": np.median(processes),
            "thread_speedup": 2 * alone / threads, "process_speedup": 2 * alone / processes, "rounds": rounds}


def markdown(fig: dict) -> str:
    stamp = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    return "\n".join([
        "# Two-core scaling of this machine", "",
        f"`python scripts/parallel_scaling.py --rounds {fig['rounds']}`, {stamp}; medians of "
        f"{fig['rounds']} rounds, one `paper` episode at gains {GAINS}.", "",
        "| run | wall, median [s] | throughput vs one core: median (range over rounds) |", "|---|---|---|",
        f"| one episode, one thread | {fig['alone_s']:.3f} | 1.00× |",
        f"| two episodes, two threads (one `run_episodes` call) | {fig['threads_s']:.3f} "
        f"| {_spread(fig['thread_speedup'])} |",
        f"| two processes, one episode each, started together | {fig['processes_s']:.3f} "
        f"| {_spread(fig['process_speedup'])} |", "",
        "Two processes share no memory, so a shortfall from 2× that they show as well is the host's.", ""])


def _spread(ratios) -> str:
    return f"{np.median(ratios):.2f}× ({ratios.min():.2f}–{ratios.max():.2f})"


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--write", type=Path, default=None)
    args = parser.parse_args(argv)
    if args.rounds < 1:
        parser.error("--rounds must be >= 1")
    text = markdown(measure(args.rounds))
    print(text)
    if args.write:
        args.write.write_text(text)


if __name__ == "__main__":
    main()
