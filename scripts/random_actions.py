"""1,000 random actions, in and beyond the gain box, on the full `paper` scenario (issue 4).

Every reward must be finite and every diverged run flagged. Runs through the native vector env
in batches; writes results/random_actions.md.

    python scripts/random_actions.py [--count 1000] [--batch 50] [--write results/random_actions.md]
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import fj_gym
from fj_gym.constants import PID_HIGH as HIGH, PID_LOW as LOW
from fj_gym.task.metrics import is_divergence_cost


def actions(count: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Half uniform in the box, half uniform in the box scaled ×3 (mostly outside, to be clipped)."""
    rng = np.random.default_rng(seed)
    inside = rng.uniform(LOW, HIGH, size=(count // 2, 3))
    beyond = rng.uniform(3 * LOW, 3 * HIGH, size=(count - count // 2, 3))
    group = np.array(["in box"] * len(inside) + ["box ×3"] * len(beyond))
    return np.vstack([inside, beyond]), group


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=1000)
    parser.add_argument("--batch", type=int, default=50)
    parser.add_argument("--scenario", default="paper")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--write", type=Path, default=None)
    args = parser.parse_args(argv)
    gains, group = actions(args.count, args.seed)
    rewards = np.empty(args.count)
    diverged = np.zeros(args.count, dtype=bool)
    clipped = np.zeros(args.count, dtype=bool)
    obs_finite = np.zeros(args.count, dtype=bool)
    vec = gym.make_vec(fj_gym.ENV_ID, num_envs=args.batch, vectorization_mode="vector_entry_point",
                       scenario=args.scenario)
    started = time.perf_counter()
    for start in tqdm(range(0, args.count, args.batch), desc="random actions", unit="batch"):
        chunk = gains[start:start + args.batch]
        if len(chunk) < args.batch:
            vec = gym.make_vec(fj_gym.ENV_ID, num_envs=len(chunk), vectorization_mode="vector_entry_point",
                               scenario=args.scenario)
        vec.reset(seed=args.seed)
        obs, reward, terminated, _, infos = vec.step(chunk)
        rows = slice(start, start + len(chunk))
        rewards[rows], diverged[rows], clipped[rows] = reward, infos["diverged"], infos["action_clipped"]
        obs_finite[rows] = np.all(np.isfinite(obs), axis=1) & terminated
    wall = time.perf_counter() - started
    lines = [f"# {args.count} random actions on `{args.scenario}`", "",
             f"`python scripts/random_actions.py --count {args.count} --batch {args.batch} "
             f"--scenario {args.scenario} --seed {args.seed}`: {wall:.0f} s wall through the vector env "
             f"({args.count / wall:.2f} evaluations/s).", "",
             "| actions | n | clipped | finite reward | finite obs | diverged (−reward a divergence cost) "
             "| reward min | median | max |", "|---|---|---|---|---|---|---|---|---|"]
    for name in ("in box", "box ×3", "all"):
        mask = np.ones(args.count, dtype=bool) if name == "all" else group == name
        r = rewards[mask]
        lines.append(f"| {name} | {mask.sum()} | {clipped[mask].sum()} | {np.isfinite(r).sum()} "
                     f"| {obs_finite[mask].sum()} | {diverged[mask].sum()} | {r.min():.2f} | {np.median(r):.3f} "
                     f"| {r.max():.3f} |")
    costs = -rewards
    flagged_ok = bool(all(is_divergence_cost(c) for c in costs[diverged])
                      and not any(is_divergence_cost(c) for c in costs[~diverged]))
    lines += ["", f"Every reward finite: {bool(np.all(np.isfinite(rewards)))}. Diverged runs are exactly the "
              f"ones whose cost is a divergence cost (metrics.is_divergence_cost): {flagged_ok}. Clipped exactly when outside the box: "
              f"{bool(np.array_equal(clipped, np.any((gains < LOW) | (gains > HIGH), axis=1)))}.", ""]
    text = "\n".join(lines)
    print(text)
    if args.write:
        args.write.write_text(text)


if __name__ == "__main__":
    main()
