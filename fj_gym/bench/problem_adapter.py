"""`UnitBoxProblem`: any problem offered to a tuner in normalised coordinates [0, 1]^d.

The tuner sees the unit box; each point u maps onto the gains box as
x = low + u (high - low). The adapter also keeps what the harness needs and
the tuner must not see: the incumbent (best in-sample gains) after every
charged evaluation, for the anytime checkpoints and the best-so-far trace
(`improvements`), the wall time spent inside the wrapped problem, for the
overhead figure, and the wall and CPU clocks at every charged evaluation, for
the cost of the rows an anytime run gives at its smaller budgets.
"""
from __future__ import annotations

import time

import numpy as np

from optimizers.points import BestSoFar


class UnitBoxProblem:
    """Wrap ``problem`` (bounds (d, 2) in gains) so that tuners search [0, 1]^d.

    ``bounds``, ``dim``, ``budget``, ``evaluations``, ``evaluate`` and
    ``unseen_mask`` follow the wrapped problem's counting rules; points are
    mapped, never re-scored. ``incumbent_at(k)`` gives the best gains after
    k charged evaluations. ``native=True`` offers the gains box itself (identity map) with
    the same bookkeeping, for tuners whose settings are defined in gains units.
    """

    def __init__(self, problem, native: bool = False, clock=time.process_time):
        self.problem = problem
        self.clock = clock  # CPU seconds of this process [s]
        self.gains_bounds = np.asarray(problem.bounds, dtype=float)
        self.dim = self.gains_bounds.shape[0]
        self.native = bool(native)
        if self.native:  # identity map: for tuners whose settings are in gains units
            self.low, self.width = np.zeros(self.dim), np.ones(self.dim)
            self.bounds = self.gains_bounds.copy()
        else:
            self.low = self.gains_bounds[:, 0]
            self.width = self.gains_bounds[:, 1] - self.low
            self.bounds = np.column_stack([np.zeros(self.dim), np.ones(self.dim)])
        self.evaluate_wall_s = 0.0  # wall seconds inside problem.evaluate
        self._incumbents: list[np.ndarray] = []  # [k - 1]: best gains after k charged evaluations
        self._incumbent_costs: list[float] = []
        self._clocks: list[tuple] = []  # [k - 1]: (wall, CPU, wall inside evaluate) after k charged evaluations [s]
        self._best = BestSoFar()  # in gains units

    @property
    def budget(self) -> int:
        return int(self.problem.budget)

    @property
    def evaluations(self) -> int:
        return int(self.problem.evaluations)

    def to_gains(self, U) -> np.ndarray:
        """Map unit-box points (n, d) onto the gains box, clipped against round-off."""
        U = np.atleast_2d(np.asarray(U, dtype=float))
        return np.clip(self.low + U * self.width, self.gains_bounds[:, 0], self.gains_bounds[:, 1])

    def to_unit(self, X) -> np.ndarray:
        """Map gains-box points (n, d) onto the tuner's coordinates (the inverse of `to_gains`)."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        return np.clip((X - self.low) / self.width, self.bounds[:, 0], self.bounds[:, 1])

    def unseen_mask(self, U) -> np.ndarray:
        X = self.to_gains(U)
        if hasattr(self.problem, "unseen_mask"):
            return self.problem.unseen_mask(X)
        return np.ones(X.shape[0], dtype=bool)

    def evaluate(self, U):
        X = self.to_gains(U)
        start = time.perf_counter()
        costs, infos = self.problem.evaluate(X)
        self.evaluate_wall_s += time.perf_counter() - start
        for row, info in enumerate(infos):
            if info.get("cached", False):
                continue
            cost = float(costs[row])
            # NaN never becomes the incumbent; +inf only while nothing better exists.
            self._best.offer(X[row], cost)
            self._incumbents.append(self._best.x)
            self._incumbent_costs.append(self._best.cost)
        if len(self._incumbents) > len(self._clocks):
            # A batch's evaluations finish together: each of them is charged the batch's end.
            now = (time.perf_counter(), self.clock(), self.evaluate_wall_s)
            self._clocks += [now] * (len(self._incumbents) - len(self._clocks))
        return costs, infos

    def _clock_after(self, evaluations: int, which: int) -> float:
        k = min(max(int(evaluations), 1), len(self._clocks)) - 1
        return self._clocks[k][which]

    def wall_after(self, evaluations: int) -> float:
        """`time.perf_counter` when the first ``evaluations`` charged evaluations were done [s]."""
        return self._clock_after(evaluations, 0)

    def cpu_after(self, evaluations: int) -> float:
        """The CPU clock (``clock``) when the first ``evaluations`` charged evaluations were done [s]."""
        return self._clock_after(evaluations, 1)

    def evaluate_wall_after(self, evaluations: int) -> float:
        """Wall seconds inside ``problem.evaluate`` until the first ``evaluations`` were done [s]."""
        return self._clock_after(evaluations, 2)

    @property
    def charged(self) -> int:
        """Charged evaluations seen through this adapter."""
        return len(self._incumbents)

    def incumbent_at(self, evaluations: int):
        """(gains (d,), in-sample cost) of the incumbent after ``evaluations`` charged evaluations.

        Past the last charged evaluation it is the final incumbent (a tuner that
        stopped early keeps its best); None before the first evaluation.
        """
        if not self._incumbents or evaluations < 1:
            return None
        k = min(int(evaluations), len(self._incumbents)) - 1
        return self._incumbents[k], self._incumbent_costs[k]

    def improvements(self) -> list:
        """The best-so-far training cost as a step function: [evaluations, cost] pairs.

        One pair at the first charged evaluation, then one at each charged evaluation
        whose cost is strictly below every earlier one; between pairs the best cost is
        that of the pair before. Empty before the first evaluation. A cost is +inf while
        every evaluation so far failed.
        """
        pairs = []
        for evaluations, cost in enumerate(self._incumbent_costs, start=1):
            if not pairs or cost < pairs[-1][1]:
                pairs.append([evaluations, cost])
        return pairs
