"""`fj-perf --tuning N`: the speed of the tuning objective itself (training set, validation set).

One charged evaluation is the mean J over the 8 training draws, so it costs 8
episodes; the figures below are what a tuner's budget buys per second on this
machine, next to the single-episode time measured in the same run.
"""
from __future__ import annotations

import time

import numpy as np

from ..constants import PID_HIGH, PID_LOW


def tuning_figures(candidates: int = 25, scenario: str = "paper", seed: int = 0) -> dict:
    """Time `candidates` random gain vectors through TuningProblem.evaluate and two through validate."""
    from ..tuning.problem import TuningProblem

    rng = np.random.default_rng(seed)
    points = np.asarray(PID_LOW) + (np.asarray(PID_HIGH) - np.asarray(PID_LOW)) * rng.random((candidates + 2, 3))
    started = time.perf_counter()
    problem = TuningProblem({"scenario": scenario}, budget=candidates, seed=seed)
    setup_s = time.perf_counter() - started
    started = time.perf_counter()
    problem.evaluate(points[:candidates])
    train_s = time.perf_counter() - started
    started = time.perf_counter()
    problem.validate(points[candidates:])
    validate_s = time.perf_counter() - started
    episodes = candidates * problem.train_size
    problem.close()
    return {"scenario": scenario, "candidates": candidates, "train_size": problem.train_size,
            "validation_size": problem.validation_size, "setup_s": setup_s, "train_wall_s": train_s,
            "evaluations_per_s": candidates / train_s, "train_episodes_per_s": episodes / train_s,
            "validation_wall_s": validate_s, "validations_per_s": 2 / validate_s,
            "validation_episodes_per_s": 2 * problem.validation_size / validate_s}


def markdown(fig: dict, single_episode_wall_s: float | None = None) -> str:
    lines = [f"## Tuning objective on `{fig['scenario']}` (all cores)", "",
             "| figure | value |", "|---|---|",
             f"| training evaluations ({fig['candidates']} random gain vectors × {fig['train_size']} draws) | "
             f"{fig['train_wall_s']:.1f} s: **{fig['evaluations_per_s']:.2f} evaluations/s** "
             f"({fig['train_episodes_per_s']:.1f} episodes/s) |",
             f"| validation (2 gain vectors × {fig['validation_size']} held-out draws, not charged) | "
             f"{fig['validation_wall_s']:.1f} s ({fig['validation_episodes_per_s']:.1f} episodes/s) |",
             f"| problem set-up (draws validated, two no-PID baselines) | {fig['setup_s']:.1f} s |"]
    if single_episode_wall_s:
        lines.append(f"| one episode alone, one core, (10, 23, 25) (same run) | {single_episode_wall_s:.2f} s: "
                     f"the batched objective runs {fig['train_episodes_per_s'] * single_episode_wall_s:.2f} "
                     f"episodes in that time |")
    return "\n".join(lines)
