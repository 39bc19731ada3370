"""Bench plugin: registers `sac-tuner` and `td3-tuner` (SB3 SAC and TD3 as budgeted tuners).

They are not in the default registry, so the built-in `fj-bench` plans do not grow by two slow
tuners; add them to a run with `FJ_BENCH_PLUGINS=baselines.rl.offpolicy_tuners fj-bench ...`
(docs/bench.md), which imports this module through `optimizers.registry.load_modules`.
"""
from __future__ import annotations

from optimizers.registry import register

from .tuner import SACTuner, TD3Tuner

register("sac-tuner")(SACTuner)
register("td3-tuner")(TD3Tuner)
