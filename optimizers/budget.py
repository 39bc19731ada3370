"""How a population tuner's default size follows its budget (docs/tuners.md, "Budgets").

Rule: a tuner built with a budget and without an explicit size takes

    size = max(minimum, min(default, budget // (MIN_GENERATIONS · evaluations per member)))

so that its default settings complete at least ``MIN_GENERATIONS`` generations within the
budget (a population of at most budget / 5 for tuners that spend one evaluation per member and
generation), while at budgets large enough for the default size nothing changes, bit for bit.
Without a budget the default stands. A tuner whose smallest workable population cannot do this
at some budget is not listed there by ``fj-bench`` (``fj_gym.bench.plans.min_budget``).

From ``budget_free_from(default)`` on, the rule leaves the default alone, so a tuner whose only
use of the budget is this rule makes the same moves at every larger budget: a run at a larger
budget passes through the run at the smaller one (its first evaluations are the same points).
Such a tuner declares that budget as ``AskTellTuner.anytime_from(dim)``, and ``fj-bench`` then
runs one *anytime* run to a plan's largest budget and reads the smaller budgets off it.
"""
from __future__ import annotations

import numpy as np

#: the fewest generations a population tuner's default settings complete within its budget
MIN_GENERATIONS = 5


def budget_size(default: int, budget: int | None, minimum: int, evaluations_per_member: float = 1.0) -> int:
    """The population size for ``budget`` by the rule above; ``default`` when budget is None, or not
    a positive integer, or evaluations_per_member not positive (the tuner's own checks then name
    the bad argument)."""
    valid = isinstance(budget, (int, np.integer)) and not isinstance(budget, bool) and budget > 0
    if not valid or not evaluations_per_member > 0:
        return int(default)
    affordable = int(budget // (MIN_GENERATIONS * evaluations_per_member))
    return int(max(minimum, min(default, affordable)))


def budget_free_from(default: int, evaluations_per_member: float = 1.0) -> int:
    """The smallest budget at which `budget_size` gives ``default`` itself (the budget no longer
    changes the tuner's settings)."""
    return int(np.ceil(MIN_GENERATIONS * evaluations_per_member * int(default)))
