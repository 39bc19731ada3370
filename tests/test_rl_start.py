"""fj-train from chosen gains: the learning curve's t = 0 point is the start, the best model is kept."""
from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.rl

START = (2.0, 1.0, 12.0)
HYPERPARAMS = {"ppo": {"n_steps": 4, "batch_size": 8, "n_epochs": 1},
               "sac": {"learning_starts": 8, "batch_size": 8, "gradient_steps": 1}}


@pytest.fixture(autouse=True)
def _sb3_logs_in_tmp(tmp_path, monkeypatch):
    monkeypatch.setenv("SB3_LOGDIR", str(tmp_path))


def _config(tmp_path, algo, tiny, **changes):
    from baselines.rl.train import TrainConfig

    values = dict(algo=algo, mode="tuning", out=str(tmp_path / algo), seed=0, timesteps=32, n_envs=4,
                  env_kwargs={"scenario": tiny, "scenario_set": "train"}, hyperparams_overrides=HYPERPARAMS[algo],
                  eval_scenarios=[{"scenario": tiny}], eval_draws=2, eval_first_draw=3, eval_every=16,
                  start_gains=START, start_sigma=0.05, keep_best=True, progress=False)
    values.update(changes)
    return TrainConfig(**values)


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_the_curve_starts_at_the_start_gains_and_the_best_model_is_kept(tmp_path, algo, tiny_scenario):
    from baselines.rl.evaluate import ConstantGains, NormalizedPolicy, evaluate_predictor
    from baselines.rl.train import train

    summary = train(_config(tmp_path, algo, tiny_scenario))
    curve = summary["learning_curve"]
    start = evaluate_predictor(ConstantGains(START), [{"scenario": tiny_scenario, "mode": "tuning"}], draws=range(3, 5))[0]
    assert curve[0]["timesteps"] == 0
    # PPO's mean is the start's normalised action itself; SAC's is tanh(atanh(.)) of it in float32, gains
    # off by about 1e-7 relative, which the chaotic contact turns into J off by up to a few 0.1%
    assert curve[0]["val_cost"] == pytest.approx(start["val_cost"], rel=1e-9 if algo == "ppo" else 1e-2)
    assert summary["best_selection_cost"] == min(point["val_cost"] for point in curve)
    best = NormalizedPolicy.load(tmp_path / algo, which="best")
    again = evaluate_predictor(best, [{"scenario": tiny_scenario, "mode": "tuning"}], draws=range(3, 5))[0]
    assert again["val_cost"] == pytest.approx(summary["best_selection_cost"], rel=1e-6)
    assert summary["throughput"]["episodes"] >= 32


def test_start_gains_outside_the_box_are_named(tmp_path, tiny_scenario):
    from baselines.rl.algorithms import UsageError
    from baselines.rl.train import train

    with pytest.raises(UsageError, match="start_gains: expected 3 gains inside the box"):
        train(_config(tmp_path, "ppo", tiny_scenario, start_gains=(50.0, 0.0, 0.0)))
