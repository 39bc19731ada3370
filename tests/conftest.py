"""Shared fixtures: the demo pose and small scenarios; `load_script` for scripts/ and the
minimal problem `CountingOnlyProblem`.

Imports of fj_gym happen inside the fixtures, so tests of optimizers alone
do not load the simulator.
"""
from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

SCRIPTS = Path(__file__).resolve().parents[1] / "scripts"


class CountingOnlyProblem:
    """The minimal problem protocol (like a vector env wrapper): no cache, no unseen_mask.

    Charges every row, repeats included, raises BudgetExceededError past `budget`, and returns
    `objective(X)` with one empty info dict per row.
    """

    def __init__(self, bounds, budget, objective):
        import numpy as np

        self.bounds = np.asarray(bounds, dtype=float)
        self.dim = self.bounds.shape[0]
        self.budget = budget
        self.evaluations = 0
        self.objective = objective

    def evaluate(self, X):
        from optimizers import BudgetExceededError

        if self.evaluations + len(X) > self.budget:
            raise BudgetExceededError("over budget")
        self.evaluations += len(X)
        return self.objective(X), [{} for _ in range(len(X))]


def load_script(name: str):
    """Import scripts/<name>.py as a module (scripts/ is not a package)."""
    spec = importlib.util.spec_from_file_location(name, SCRIPTS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def pose():
    """The open-loop demo pose [rad] (fj_gym.constants.DEMO_POSE), read-only."""
    from fj_gym.constants import DEMO_POSE

    return DEMO_POSE


@pytest.fixture(scope="session")
def short_scenario():
    """The registered `short` task: 1 s, impact at 0.5 s."""
    from fj_gym.task.scenario import make_scenario

    return make_scenario("short")


@pytest.fixture(scope="session")
def tiny_scenario(short_scenario):
    """0.3 s (impact at 0.2 s): cheap checker, tuner and PPO runs on the full model."""
    return short_scenario.replace(name="tiny", duration_s=0.3, impact_time_s=0.2, ramp_s=0.1)
