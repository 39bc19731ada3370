"""Problems that tuners are run on, and the record of one run.

A *problem* is anything with ``bounds`` (d, 2), ``dim``, ``budget``,
``evaluations`` and ``evaluate(X) -> (costs, infos)``. The env wrapper will be
one; :class:`FunctionProblem` is the one for analytic objectives.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .points import BestSoFar, point_keys
from .checks import as_batch, as_bounds, as_budget, as_points_in_box, sanitize_costs


class BudgetExceededError(RuntimeError):
    """A batch asks for more new evaluations than the budget has left.

    Raised before anything in the batch is evaluated, so the count stays exact.
    """


@dataclass
class Result:
    """Outcome of one tuner run.

    Attributes
    ----------
    best_x : (d,) array or None
        Best point evaluated (None if nothing was evaluated).
    best_cost : float
        Its cost (+inf if every evaluation failed).
    evaluations : int
        Evaluations charged to the budget (cache hits excluded).
    history : list of (int, float)
        One entry per charged evaluation: (evaluations so far, best cost so far).
    stop : dict
        Why the run ended, e.g. ``{'budget': 500}`` or ``{'max_generations': 50}``.
    wall_s : float
        Wall-clock seconds of the run loop.
    failed_evaluations : int
        Charged evaluations whose objective raised (recorded with cost +inf).
    failures : list of (int, (d,) array, str)
        One entry per failed evaluation: (its evaluation number, the point,
        the exception text), in the order they were charged.
    """

    best_x: np.ndarray | None
    best_cost: float
    evaluations: int
    history: list = field(default_factory=list)
    stop: dict = field(default_factory=dict)
    wall_s: float = 0.0
    failed_evaluations: int = 0
    failures: list = field(default_factory=list)


class FunctionProblem:
    """An objective over a box, with an exact evaluation count, a budget and a cache.

    Parameters
    ----------
    objective : callable
        Maps an (n, d) array to n costs (lower is better). NaN costs are
        stored as +inf.
    bounds : array-like (d, 2)
        Box in the objective's units; points outside are rejected (ValueError).
    budget : int > 0
        Maximum number of charged evaluations.

    Counting rules
    --------------
    * Every distinct point evaluated is charged once. Identical points (bitwise
      equal coordinates) asked again, in a later batch or twice in one batch,
      are answered from the cache at no budget cost, with ``info['cached']``
      True. The objective is assumed deterministic.
    * A batch needing more new evaluations than remain raises
      :class:`BudgetExceededError` before anything is evaluated.
    * The new points of a batch go to ``objective`` in one call. If that call
      raises, each new point is retried alone; a point whose call raises is a
      *failed evaluation*: charged once, cost +inf, ``info['failed']`` True,
      ``info['error']`` the exception text. The run goes on. Failed points are
      cached too (asking again returns +inf for free).
    * An objective that returns the wrong number of costs, or anything but
      real numbers (None from a forgotten ``return``, strings, booleans), is a
      programming error: ValueError naming the objective, nothing charged.
    """

    def __init__(self, objective: Callable[[np.ndarray], np.ndarray], bounds, budget):
        if not callable(objective):
            raise ValueError(f"objective must be callable, got {type(objective).__name__}")
        self.objective = objective
        self.bounds = as_bounds(bounds)
        self.dim = self.bounds.shape[0]
        self.budget = as_budget(budget)
        self.evaluations = 0
        self.failed_evaluations = 0
        self._best = BestSoFar()
        self.history: list[tuple[int, float]] = []
        self._cache: dict[bytes, tuple[float, str | None]] = {}

    @property
    def best_x(self) -> np.ndarray | None:
        """The lowest-cost point charged so far (None before the first)."""
        return self._best.x

    @property
    def best_cost(self) -> float:
        """Its cost (+inf before the first)."""
        return self._best.cost

    @property
    def remaining(self) -> int:
        """Evaluations left in the budget."""
        return self.budget - self.evaluations

    def unseen_mask(self, X) -> np.ndarray:
        """Boolean mask of rows that would be charged: not cached, first of their kind in X."""
        X = as_batch(X, self.dim)
        mask = np.zeros(X.shape[0], dtype=bool)
        seen: set[bytes] = set()
        for row, key in enumerate(point_keys(X)):
            if key not in self._cache and key not in seen:
                mask[row] = True
                seen.add(key)
        return mask

    def evaluate(self, X):
        """Evaluate the rows of X; return (costs (n,), infos list of n dicts).

        Each info has ``cached`` (answered from the cache, not charged),
        ``failed`` (objective raised for this point) and ``error`` (text or None).
        """
        X = as_points_in_box(X, self.bounds)
        keys = point_keys(X)
        new_rows = np.flatnonzero(self.unseen_mask(X))
        if new_rows.size > self.remaining:
            raise BudgetExceededError(
                f"batch needs {new_rows.size} new evaluations but only {self.remaining} "
                f"of the budget {self.budget} remain"
            )
        if new_rows.size:
            new_costs, errors = self._call_objective(X[new_rows])
            for row, cost, error in zip(new_rows, new_costs, errors):
                self._charge(X[row], keys[row], float(cost), error)
        new_set = set(new_rows.tolist())
        costs = np.empty(X.shape[0])
        infos = []
        for row, key in enumerate(keys):
            cost, error = self._cache[key]
            costs[row] = cost
            infos.append({"cached": row not in new_set, "failed": error is not None, "error": error})
        return costs, infos

    # ---------------------------------------------------------------- private
    def _call_objective(self, X: np.ndarray):
        """Return (costs, errors) for the new points; errors[i] is None or the exception text.

        What the objective returns is checked outside the ``try``: a wrong count or a
        non-numeric answer (None, strings) is a programming error, never a failed evaluation.
        """
        try:
            costs = self.objective(X.copy())
        except Exception:  # retry point by point to find the culprit(s)
            return self._call_one_by_one(X)
        return sanitize_costs(costs, X.shape[0], self._objective_name), [None] * X.shape[0]

    def _call_one_by_one(self, X: np.ndarray):
        costs = np.empty(X.shape[0])
        errors: list[str | None] = []
        for row in range(X.shape[0]):
            try:
                answer = self.objective(X[row : row + 1].copy())
            except Exception as exc:  # noqa: BLE001 - any failure of the objective is data
                costs[row] = np.inf
                errors.append(f"{type(exc).__name__}: {exc}")
                continue
            costs[row] = sanitize_costs(answer, 1, self._objective_name)[0]
            errors.append(None)
        return costs, errors

    @property
    def _objective_name(self) -> str:
        label = getattr(self.objective, "__qualname__", None) or type(self.objective).__name__
        return f"objective {label!r}"

    def _charge(self, x: np.ndarray, key: bytes, cost: float, error: str | None) -> None:
        self._cache[key] = (cost, error)
        self.evaluations += 1
        if error is not None:
            self.failed_evaluations += 1
        self._best.offer(x, cost)
        self.history.append((self.evaluations, self.best_cost))
