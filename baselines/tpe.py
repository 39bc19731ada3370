"""Tree-structured Parzen estimator (Bayesian optimization) through optuna.

Sources
-------
* Bergstra, Bardenet, Bengio & Kegl (2011), "Algorithms for hyper-parameter
  optimization", NeurIPS: TPE.
* optuna (Akiba et al. 2019), ``optuna.samplers.TPESampler`` driven through
  the ``Study.ask`` / ``Study.tell`` API.

Settings and why
----------------
* optuna's TPE defaults (10 random start-up trials, univariate Parzen
  estimators) so the baseline is the library's, not a tuned variant;
  ``multivariate`` and ``n_startup_trials`` can be set.
* ``batch_size=1``: TPE is a sequential method; a larger batch asks several
  trials before telling any (optuna then samples them from the same model).
* Each coordinate is ``suggest_float('x<k>', lower_k, upper_k)``: every
  point is inside the box.
* Costs go to optuna as they are; a failed evaluation (+inf) is a complete
  trial with value +inf, which TPE ranks last.
* optuna's log is set to WARNING on import (quiet runs); this is optuna's
  global logger.
"""

from __future__ import annotations

import numpy as np

from optimizers.budget import budget_free_from, budget_size
from optimizers.interfaces import AskTellTuner
from optimizers.registry import register
from optimizers.checks import positive_int

from .optional import require


@register("tpe")
class TreeParzen(AskTellTuner):
    """optuna TPE through ask/tell; ``batch_size`` trials per ask()."""

    @classmethod
    def anytime_from(cls, dim: int) -> int:
        """From the budget at which the budget rule leaves optuna's 10 start-up trials alone."""
        return budget_free_from(10)

    def __init__(self, bounds, seed, budget=None, *, batch_size: int = 1, n_startup_trials: int | None = None,
                 multivariate: bool = False):
        super().__init__(bounds, seed, budget)
        optuna = require("optuna", "optuna", "tpe")
        optuna.logging.set_verbosity(optuna.logging.WARNING)
        self.batch_size = positive_int("batch_size", batch_size)
        sampler = optuna.samplers.TPESampler(
            seed=int(self.rng.integers(2**31 - 1)),
            # None: optuna's 10 random start-up trials, at most budget / 5 (optimizers.budget)
            n_startup_trials=budget_size(10, budget, 1) if n_startup_trials is None
            else positive_int("n_startup_trials", n_startup_trials, 0),
            multivariate=bool(multivariate),
        )
        self.study = optuna.create_study(direction="minimize", sampler=sampler)
        self._trials = []

    def _ask(self) -> np.ndarray:
        self._trials = [self.study.ask() for _ in range(self.batch_size)]
        return np.array(
            [
                [trial.suggest_float(f"x{k}", self.lower[k], self.upper[k]) for k in range(self.dim)]
                for trial in self._trials
            ]
        )

    def _tell(self, X: np.ndarray, costs: np.ndarray) -> None:
        for trial, cost in zip(self._trials, costs):
            self.study.tell(trial, float(cost))
        self._trials = []
