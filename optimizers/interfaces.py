"""The ask/tell interface that every tuner implements (pycma style).

A tuner proposes a batch of candidate points with :meth:`AskTellTuner.ask`,
receives their costs with :meth:`AskTellTuner.tell`, and says with
:meth:`AskTellTuner.stop` whether it wants to go on. Nothing here evaluates
anything: the caller (``optimizers.run.minimize_problem``, a vector env, a
benchmark worker) owns the evaluations and the budget.

Contract
--------
* ``ask()`` returns an (n, d) float array, every row inside the box. It may be
  called again only after ``tell``. n may differ from call to call; n == 0
  means the tuner has nothing left to propose (``stop()`` then says why).
* ``tell(X, costs)`` must pass the rows of the last ``ask()`` in order. It may
  pass only the first k rows (the caller ran out of budget): those costs are
  recorded in :attr:`result`, but an incomplete batch is not handed to the
  algorithm (most algorithms need the whole batch), and ``stop()`` reports
  ``'truncated_batch'`` from then on.
* Costs are minimized. NaN is treated as +inf (a failed evaluation that ranks
  behind everything); +inf is allowed and means the same.
* ``stop()`` returns a dict of reasons, empty while the tuner wants to go on.
  ``'budget'`` appears once the number of *distinct* points told reaches the
  budget given at construction: the count a caching problem such as
  ``FunctionProblem`` charges (a point asked again is a free cache hit). The
  caller's problem remains the authority on the budget.
* ``result`` gives the best point told so far, its cost, and the number of
  distinct points told.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from .points import BestSoFar, point_keys
from .checks import as_batch, as_bounds, as_budget, as_seed, sanitize_costs


@dataclass(frozen=True)
class TunerResult:
    """Best point a tuner has been told about.

    ``best_x`` is None until some cost has been told; ``evaluations`` counts
    distinct points told (what a caching problem charges).
    """

    best_x: np.ndarray | None
    best_cost: float
    evaluations: int


class AskTellTuner(ABC):
    """Base class: validation, bookkeeping of the best point, the ask/tell handshake.

    Subclasses implement ``_ask`` (return the next batch), ``_tell`` (consume a
    complete batch) and optionally ``_stop`` (own stop reasons) and ``close``.

    Parameters
    ----------
    bounds : array-like (d, 2)
        Box to search, in the problem's own units; lower < upper per row.
    seed : int >= 0
        Root of all randomness (a ``numpy.random.Generator`` is made from it).
    budget : int > 0 or None
        Evaluations the caller intends to spend; used for ``stop()`` and, by
        some tuners, to size their internal schedules.
    """

    #: registry name, set by ``optimizers.registry.register``
    name: str = "tuner"

    def __init__(self, bounds, seed, budget=None):
        self.bounds = as_bounds(bounds)
        self.dim = self.bounds.shape[0]
        self.lower = self.bounds[:, 0].copy()
        self.upper = self.bounds[:, 1].copy()
        self.width = self.upper - self.lower
        self.seed = as_seed(seed)
        self.budget = None if budget is None else as_budget(budget)
        self.rng = np.random.default_rng(self.seed)
        self._pending: np.ndarray | None = None
        self._told_points: set[bytes] = set()
        self._best = BestSoFar()
        self._worst_finite_cost: float | None = None
        self._truncated_at: int | None = None

    @classmethod
    def anytime_from(cls, dim: int) -> int | None:
        """The smallest budget from which this tuner's moves no longer depend on the budget, with
        its default settings on a ``dim``-D box: a run at any larger budget then begins with the
        very points of a run at this one (so one long run answers every such budget; tested for
        every registered tuner). None: the budget sets a horizon (a schedule, a population, an
        algorithm choice) at every budget. The base class says None, the safe answer."""
        return None

    # ----------------------------------------------------------------- public
    def ask(self) -> np.ndarray:
        """Return the next batch of candidates, shape (n, d), inside the box."""
        if self._pending is not None:
            raise RuntimeError("ask() called twice without tell() in between")
        if self._truncated_at is not None:
            batch = np.empty((0, self.dim))
        else:
            batch = as_batch(self._ask(), self.dim)
        outside = ~np.all((batch >= self.lower) & (batch <= self.upper), axis=1)
        if np.any(outside):
            # A tuner bug, not a user error: never let it reach the objective.
            raise RuntimeError(
                f"{type(self).__name__} proposed {int(outside.sum())} point(s) outside the box"
            )
        self._pending = batch
        return batch.copy()

    def tell(self, X, costs) -> None:
        """Record the costs of (a prefix of) the last batch; NaN counts as +inf."""
        if self._pending is None:
            raise RuntimeError("tell() called without a preceding ask()")
        X = np.asarray(X, dtype=float).reshape(-1, self.dim)
        k = X.shape[0]
        pending = self._pending
        if k > pending.shape[0] or not np.array_equal(X, pending[:k]):
            raise ValueError("tell() must receive the rows of the last ask(), in order")
        costs = sanitize_costs(costs, k)
        self._pending = None
        self._record(X, costs)
        if k == pending.shape[0]:
            if k:
                self._tell(X, costs)
        else:
            self._truncated_at = len(self._told_points)

    def stop(self) -> dict:
        """Return a dict of stop reasons; empty while the tuner wants to continue."""
        reasons = {}
        if self.budget is not None and len(self._told_points) >= self.budget:
            reasons["budget"] = self.budget
        if self._truncated_at is not None:
            reasons["truncated_batch"] = self._truncated_at
        reasons.update(self._stop())
        return reasons

    @property
    def result(self) -> TunerResult:
        """Best point told so far (a copy), its cost, and the number of costs told."""
        best_x = None if self._best.x is None else self._best.x.copy()
        return TunerResult(best_x=best_x, best_cost=self._best.cost, evaluations=len(self._told_points))

    def reported_points(self) -> dict[str, np.ndarray]:
        """Named points (d,) the tuner reports beside its incumbent, in its own coordinates.

        For a point the caller should score besides ``result.best_x`` (an RL tuner's final
        deterministic policy, say); fj-bench validates each on the same held-out draws. Default none.
        """
        return {}

    def close(self) -> None:
        """Release resources (threads, studies). Safe to call more than once."""

    # ------------------------------------------------------ for subclasses
    @abstractmethod
    def _ask(self) -> np.ndarray:
        """Return the next batch (n, d); called only when no batch is pending."""

    @abstractmethod
    def _tell(self, X: np.ndarray, costs: np.ndarray) -> None:
        """Consume the costs (NaN already mapped to +inf) of the complete last batch."""

    def _stop(self) -> dict:
        """Own stop reasons of the algorithm (e.g. convergence); default none."""
        return {}

    def clip_to_box(self, X: np.ndarray) -> np.ndarray:
        """Clip points to the box (guards round-off in scaled coordinates too)."""
        return np.clip(X, self.lower, self.upper)

    def with_failures_replaced(self, costs: np.ndarray) -> np.ndarray:
        """Return ``costs`` with +inf replaced by a finite stand-in worse than any cost seen.

        For library optimizers whose internals (means, standard deviations)
        cannot digest inf. The stand-in is ``worst + max(1, |worst|)`` where
        ``worst`` is the worst finite cost told so far (1.0 if none yet); it is
        chosen per call, so it only ever ranks failures behind successes.
        """
        worst = 1.0 if self._worst_finite_cost is None else self._worst_finite_cost
        stand_in = worst + max(1.0, abs(worst))
        return np.where(np.isfinite(costs), costs, stand_in)

    # ---------------------------------------------------------------- private
    def _record(self, X: np.ndarray, costs: np.ndarray) -> None:
        if X.shape[0] == 0:
            return
        self._told_points.update(point_keys(X))
        finite = costs[np.isfinite(costs)]
        if finite.size:
            worst = float(finite.max())
            if self._worst_finite_cost is None or worst > self._worst_finite_cost:
                self._worst_finite_cost = worst
        self._best.offer_batch(X, costs)
