"""What makes two points the same, and the best point seen so far.

Every cache and tracker of points (the problem's cost cache, a tuner's record
of told points, AFSA's visited set, the bench's incumbents) keys a point by
`point_key` and keeps its incumbent in a `BestSoFar`, so they agree on what
"the same point" and "better" mean.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["BestSoFar", "point_key", "point_keys"]


def point_key(point) -> bytes:
    """The bytes of ``point`` as float64; +0.0 turns −0.0 into 0.0, the same point with the same key."""
    return np.ascontiguousarray(np.asarray(point, dtype=float) + 0.0).tobytes()


def point_keys(X) -> list[bytes]:
    """`point_key` of every row of ``X`` (n, d)."""
    return [row.tobytes() for row in np.ascontiguousarray(np.asarray(X, dtype=float) + 0.0)]


class BestSoFar:
    """The lowest cost offered so far and its point.

    The first offer is always taken; later ones only when strictly lower, so
    the first of equal costs stays and a NaN never replaces a number.
    """

    __slots__ = ("cost", "x")

    def __init__(self):
        self.x: np.ndarray | None = None
        self.cost: float = math.inf

    def offer(self, x, cost: float) -> bool:
        """Keep (a copy of) ``x`` if ``cost`` beats the best so far; True when it does."""
        if self.x is None or cost < self.cost:
            self.x = np.array(x, dtype=float, copy=True)
            self.cost = float(cost)
            return True
        return False

    def offer_batch(self, X, costs) -> bool:
        """Offer the lowest-cost row of ``X`` (the first of equal ones, as `numpy.argmin`)."""
        costs = np.asarray(costs)
        if costs.size == 0:
            return False
        row = int(np.argmin(costs))
        return self.offer(np.asarray(X)[row], costs[row])
