"""Reinforcement learning on `FlexJointClearance-v0` with stable-baselines3 (PPO, SAC, TD3).

Modules (none imports torch or stable-baselines3 at import time; they do so inside the
functions that need them, so registering the RL tuners stays cheap):

* ``baselines.rl.vec_env``: the native Gymnasium vector env seen as an SB3 ``VecEnv``;
* ``baselines.rl.algorithms``: the SB3 algorithms by name and ``UsageError`` (``train`` and
  ``evaluate`` both import it, not each other);
* ``baselines.rl.train``: the ``fj-train`` command (tuning mode, amortized, scheduling mode);
* ``baselines.rl.evaluate``: scores any ``predict(obs)`` predictor in the fj-bench row format;
* ``baselines.rl.tuner``: RL as a budgeted ask/tell tuner (``ppo-tuner`` in the registry);
* ``baselines.rl.offpolicy_tuners``: a bench plugin that registers ``sac-tuner`` and ``td3-tuner``.

This package sits above ``fj_gym`` in the layer order (tests/test_layers.py): it trains on the
env, so it imports ``fj_gym``; ``fj_gym`` and the other baselines never import it.
"""
