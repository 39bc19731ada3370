"""Uniform random search: the floor every tuner must beat.

Source: Brooks (1958), "A discussion of random methods for seeking maxima";
Bergstra & Bengio (2012), JMLR 13:281-305, for its role as a tuning baseline.
Settings: ``batch_size=10`` points per ask (any size gives the same sequence
of points; the size only sets how much a vector env can run at once).
"""

from __future__ import annotations

import numpy as np

from optimizers.interfaces import AskTellTuner
from optimizers.registry import register
from optimizers.checks import positive_int


@register("random")
class RandomSearch(AskTellTuner):
    """Independent points, uniform in the box, ``batch_size`` per ask."""

    @classmethod
    def anytime_from(cls, dim: int) -> int:
        """Any budget: it only stops at the budget (batches are cut there)."""
        return 1

    def __init__(self, bounds, seed, budget=None, *, batch_size: int = 10):
        super().__init__(bounds, seed, budget)
        self.batch_size = positive_int("batch_size", batch_size)

    def _ask(self) -> np.ndarray:
        unit = self.rng.random((self.batch_size, self.dim))
        return self.clip_to_box(self.lower + unit * self.width)

    def _tell(self, X: np.ndarray, costs: np.ndarray) -> None:
        pass  # nothing to learn
