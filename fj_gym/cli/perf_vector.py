"""Evaluations per second of a gain population: native vector env against serial single envs.

`fj-perf --vector` prints these figures (issue: a population of 50 on 2 cores must be ≥ 1.7×
faster through the vector env than 50 serial evaluations).
"""
from __future__ import annotations

import time

import gymnasium as gym
import numba
import numpy as np

from ..envs import ENV_ID
from ..constants import PID_HIGH, PID_LOW


def population(size: int, seed: int = 0) -> np.ndarray:
    """Gain vectors drawn uniformly in the paper's box (float32, as the action space)."""
    rng = np.random.default_rng(seed)
    return rng.uniform(PID_LOW, PID_HIGH, size=(size, 3)).astype(np.float32)


def vector_figures(size: int = 50, scenario: str = "paper", seed: int = 0) -> dict:
    """Wall time of `size` evaluations serially (one env, one step per gain vector) and in one
    vector-env step; both after a warm-up that fills the compile and baseline caches."""
    gains = population(size, seed)
    single = gym.make(ENV_ID, scenario=scenario)
    single.reset(seed=seed)
    single.step(gains[0])  # compile + baseline
    vec = gym.make_vec(ENV_ID, num_envs=size, vectorization_mode="vector_entry_point", scenario=scenario)
    started = time.perf_counter()
    serial_rewards = []
    for g in gains:
        single.reset(seed=seed)
        serial_rewards.append(single.step(g)[1])
    serial_s = time.perf_counter() - started
    started = time.perf_counter()
    vec.reset(seed=[seed] * size)
    _, rewards, _, _, infos = vec.step(gains)
    vector_s = time.perf_counter() - started
    return {
        "population": size, "scenario": scenario, "threads": numba.get_num_threads(),
        "serial_s": serial_s, "vector_s": vector_s, "speedup": serial_s / vector_s,
        "serial_evals_per_s": size / serial_s, "vector_evals_per_s": size / vector_s,
        "bitwise_equal_rewards": bool(np.array_equal(np.array(serial_rewards), rewards)),
        "diverged": int(np.sum(infos["diverged"])),
    }


def markdown(fig: dict) -> str:
    return "\n".join([
        f"## Vector env: a population of {fig['population']} on `{fig['scenario']}` ({fig['threads']} threads)",
        "",
        "| path | wall [s] | evaluations/s |",
        "|---|---|---|",
        f"| {fig['population']} serial single-env steps | {fig['serial_s']:.2f} | {fig['serial_evals_per_s']:.2f} |",
        f"| one vector-env step (prange) | {fig['vector_s']:.2f} | {fig['vector_evals_per_s']:.2f} |",
        "",
        f"Speed-up {fig['speedup']:.2f}×; rewards bitwise equal to the serial ones: "
        f"{fig['bitwise_equal_rewards']}; diverged: {fig['diverged']} of {fig['population']}.",
    ])
