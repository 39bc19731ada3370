"""What random gain switching does to the arm: the exploration scale of the gain scheduler.

A gain scheduler explores by perturbing the gains every segment. This script draws each
segment's normalized gains i.i.d. from N(0, σ²) (and, for comparison, one constant draw per
episode) (clipped to [−1, 1]; 0 is the centre of the
box, the no-PID gains) on the 8 training draws of `paper` in scheduling mode (100 ms
segments), for several σ, and reports how often the episode diverges and its J. It is what
sets `log_std_init` of the PPO scheduler (baselines/rl/hyperparams/ppo.yml).

    python scripts/random_schedules.py --write results/random_schedules.md
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

import fj_gym
from fj_gym.task.metrics import COST_CAP, SATURATION_SPAN, is_divergence_cost

COMMAND = "python scripts/random_schedules.py --write results/random_schedules.md"


def random_schedule_costs(sigma: float, scenario: str, segment_s: float, draws: int, seed: int,
                          redraw: bool = True) -> np.ndarray:
    """J of `draws` episodes whose normalized gains are drawn from N(0, σ²): anew every segment
    (`redraw`), or once per episode (constant gains, the tuning mode's episode)."""
    env = gym.make_vec(fj_gym.ENV_ID, num_envs=draws, vectorization_mode="vector_entry_point",
                       scenario=scenario, mode="scheduling", segment_s=segment_s, scenario_set="train",
                       set_size=draws, normalize_actions=True)
    rng = np.random.default_rng(seed)
    env.reset(seed=[seed] * draws, options={"draw": np.arange(draws)})
    costs = np.full(draws, np.nan)
    actions = np.clip(rng.normal(0.0, sigma, (draws, env.single_action_space.shape[0])), -1.0, 1.0)
    while np.isnan(costs).any():
        if redraw:
            actions = np.clip(rng.normal(0.0, sigma, actions.shape), -1.0, 1.0)
        _, _, terminated, _, info = env.step(actions.astype(np.float32))
        for i in np.flatnonzero(terminated & np.isnan(costs)):
            costs[i] = info["episode_metrics"]["cost"][i]
    env.close()
    return costs


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sigmas", type=float, nargs="+", default=[0.05, 0.1, 0.2, 0.37])
    parser.add_argument("--scenario", default="paper")
    parser.add_argument("--segment-s", type=float, default=0.1)
    parser.add_argument("--draws", type=int, default=8)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--write", type=Path, default=None, help="Markdown file to write (default: print)")
    args = parser.parse_args(argv)
    lines = ["# Random gain schedules", "",
             f"Regenerate: `{COMMAND}`", "",
             f"Normalized gains redrawn every {args.segment_s * 1000:.0f} ms from N(0, σ²), clipped to "
             f"[−1, 1] (0: the centre of the box, no PID; σ = 0.37 is `log_std_init = −1`, the tuning mode's PPO setting), "
             f"on the {args.draws} training draws of `{args.scenario}`, one schedule per draw (seed {args.seed}). "
             f"J = 1 is untuned (σ = 0); a finished episode costs at most {COST_CAP + SATURATION_SPAN:g}, a diverged one more.", "",
             "| σ | gains | diverged | median J of the rest | max J of the rest |", "|---|---|---|---|---|"]
    for sigma in args.sigmas:
        for redraw in (True, False):
            costs = random_schedule_costs(sigma, args.scenario, args.segment_s, args.draws, args.seed, redraw)
            diverged = np.array([is_divergence_cost(c) for c in costs], dtype=bool)
            finished = costs[~diverged]
            median = f"{np.median(finished):.2f}" if finished.size else "–"
            worst = f"{np.max(finished):.2f}" if finished.size else "–"
            kind = "redrawn every segment" if redraw else "one draw per episode"
            lines.append(f"| {sigma:g} | {kind} | {int(diverged.sum())}/{args.draws} | {median} | {worst} |")
    text = "\n".join(lines) + "\n"
    if args.write is None:
        sys.stdout.write(text)
    else:
        args.write.write_text(text)
        print(f"wrote {args.write}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
