"""The SB3 algorithms `fj-train` trains and `NormalizedPolicy.load` reloads, and the error type
of bad training input.

Its own module so that `train` (which evaluates) and `evaluate` (which loads what `train` saved)
both import it and not each other.
"""
from __future__ import annotations

ALGORITHMS = ("ppo", "sac", "td3")
#: those of ALGORITHMS that log once per rollout (SB3 `OnPolicyAlgorithm`), not per episodes
ON_POLICY_ALGORITHMS = ("ppo",)


class UsageError(ValueError):
    """Bad command-line or configuration input: one line on stderr, exit status 2."""


def algorithm_class(algo: str):
    """The SB3 class of `algo` ("ppo", "sac", "td3"), imported now."""
    if algo not in ALGORITHMS:
        raise UsageError(f"algo: expected one of {ALGORITHMS}, got {algo!r}")
    import stable_baselines3

    return getattr(stable_baselines3, algo.upper())
