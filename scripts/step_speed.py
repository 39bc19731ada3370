"""Speed of candidate step controls, A/B interleaved in one process (the figures behind issue 27's levers).

    python scripts/step_speed.py [--rounds 5] [--candidate NAME=FIELD:VALUE,...] ...
                                 [--out results/step_speed.md]

Two figures per step control, measured round by round in turn (so a change of machine load
touches every candidate alike), each the median over rounds: one `paper` episode on one core
(held-out draw r of round r, gains (0, 0, 15)), and one charged evaluation (the 8 training draws,
batched on every core, gains (0, 0, 15)). The no-PID baselines are computed before the clock
starts. Ratios are against the default step control of the same run; the step counts come from
the trajectories, so they do not depend on the machine. Candidates use `accuracy_contract.py`'s
syntax; its results say which of them keep the accuracy contract.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fj_gym.bench.runner import provenance  # noqa: E402
from fj_gym.sim.closed_loop import pid_gain_matrix, run_episodes, trajectory  # noqa: E402
from fj_gym.sim.stepping import StepControl, named_step_control  # noqa: E402
from fj_gym.task.episode import prepare_baselines, start_episode  # noqa: E402
from fj_gym.task.scenario import make_scenario  # noqa: E402
from fj_gym.task.scenario_sets import scenario_set  # noqa: E402

GAINS = (0.0, 0.0, 15.0)


def timed_batch(scenarios, step: StepControl) -> tuple[float, list]:
    """Wall seconds of one batched run of the scenarios at GAINS, and their trajectories."""
    episodes = [start_episode(scenario, step=step) for scenario in scenarios]
    pid = np.stack([pid_gain_matrix(GAINS)] * len(episodes))
    wall = run_episodes(episodes, pid, np.ones(len(episodes), dtype=bool))
    return wall, [trajectory(episode) for episode in episodes]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--candidate", action="append", default=[], metavar="NAME=FIELD:VALUE,...")
    parser.add_argument("--out", default=str(ROOT / "results" / "step_speed.md"))
    args = parser.parse_args(argv)
    if args.rounds < 1:
        parser.error(f"--rounds: expected a positive integer, got {args.rounds}")
    base = make_scenario("paper")
    try:
        candidates = [("default", StepControl())] + [named_step_control(text, base.control_period_s)
                                                     for text in args.candidate]
    except (ValueError, TypeError) as error:
        parser.error(f"--candidate {error}")
    source = provenance()
    held_out = scenario_set(base, "validation", args.rounds)
    training = scenario_set(base, "train")
    for _, step in candidates:  # baselines and compiled code first, off the clock
        prepare_baselines(list(held_out) + list(training), step=step)
        timed_batch(held_out[:1], step)
    episode_s = {name: [] for name, _ in candidates}
    evaluation_s = {name: [] for name, _ in candidates}
    work = {name: [] for name, _ in candidates}
    for round_index in range(args.rounds):
        for name, step in candidates:
            wall, (traj,) = timed_batch(held_out[round_index:round_index + 1], step)
            episode_s[name].append(wall)
            work[name].append((traj.steps, traj.newton_iterations, traj.factorizations, traj.rejected_steps))
            wall, _ = timed_batch(training, step)
            evaluation_s[name].append(wall)
    write_report(Path(args.out), args, candidates, episode_s, evaluation_s, work, source)
    for name, _ in candidates:
        print(f"{name}: episode {np.median(episode_s[name]):.3f} s, evaluation {np.median(evaluation_s[name]):.3f} s")
    return 0


def write_report(out: Path, args, candidates, episode_s, evaluation_s, work, source) -> None:
    command = f"python scripts/step_speed.py --rounds {args.rounds}" + "".join(f" --candidate {c}"
                                                                           for c in args.candidate)
    episode0, evaluation0 = np.median(episode_s["default"]), np.median(evaluation_s["default"])
    lines = ["# Step-control speed, A/B interleaved", "",
             f"Rebuilt by `{command}`. Commit {source.git_commit} (dirty tree: {source.git_dirty}). "
             f"Medians over {args.rounds} interleaved rounds on this machine; speed-up = default's time / "
             "the candidate's, same run. Whether a candidate keeps the accuracy contract is in "
             "[accuracy_contract.md](accuracy_contract.md).", "",
             "| step control | episode, 1 core [s] | speed-up | charged evaluation, 8 episodes batched [s] | "
             "speed-up | steps / episode | Newton iterations / step | factorisations / step | rejected / episode |",
             "|---|---|---|---|---|---|---|---|---|"]
    for name, step in candidates:
        steps, newton, factors, rejected = np.array(work[name], dtype=float).sum(axis=0)
        n = len(work[name])
        episode, evaluation = np.median(episode_s[name]), np.median(evaluation_s[name])
        lines.append(f"| {name}: base {step.base_step:g} s, Newton tol {step.newton_tol:g} | {episode:.3f} | "
                     f"{episode0 / episode:.2f}× | {evaluation:.3f} | {evaluation0 / evaluation:.2f}× | "
                     f"{steps / n:.0f} | {newton / steps:.2f} | {factors / steps:.3f} | {rejected / n:.0f} |")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    sys.exit(main())
