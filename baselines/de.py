"""Differential evolution: scipy.optimize.differential_evolution, driven in ask/tell style.

Sources
-------
* Storn & Price (1997), "Differential evolution -- a simple and efficient
  heuristic for global optimization over continuous spaces", J. Global
  Optimization 11:341-359.
* scipy.optimize.differential_evolution (Virtanen et al. 2020).

Settings and why
----------------
* scipy's defaults for the algorithm: strategy ``best1bin``, mutation F
  dithered in [0.5, 1), crossover CR = 0.7, population 15 * d, Latin
  hypercube initialisation, convergence tol = 0.01: the library's baseline,
  not a tuned variant.
* ``updating='deferred'`` and ``vectorized=True``: the whole trial population
  of a generation is one objective call, hence one ask() batch (a vector env
  runs it in parallel); with deferred updating this is the classic
  synchronous DE of Storn & Price.
* ``polish=False``: scipy would finish with L-BFGS-B, a different algorithm
  with one-point finite-difference calls; the baseline stays DE.
* Bounds: scipy keeps every trial inside the box (a coordinate that leaves
  it is redrawn uniformly inside).
* Runs through a thread bridge (``baselines.scipy_bridge``), with restarts
  after convergence while budget remains (``restarts=True``).
"""

from __future__ import annotations

import inspect

import numpy as np
from scipy.optimize import differential_evolution

from optimizers.budget import budget_free_from, budget_size
from optimizers.registry import register
from optimizers.checks import float_in, one_of, positive_int

from .scipy_tuner import RestartingScipyTuner

# scipy >= 1.15 takes a Generator seed as ``rng``; older versions only ``seed``.
_SEED_KEYWORD = "rng" if "rng" in inspect.signature(differential_evolution).parameters else "seed"

#: scipy's named strategies (a callable strategy is not supported here)
STRATEGIES = ("best1bin", "best1exp", "rand1bin", "rand1exp", "rand2bin", "rand2exp", "randtobest1bin",
              "randtobest1exp", "currenttobest1bin", "currenttobest1exp", "best2bin", "best2exp")
#: scipy's named initialisations (an initial population array is not supported here)
INITS = ("latinhypercube", "sobol", "halton", "random")


def _mutation(mutation):
    """scipy's rule: F in [0, 2), or a dither range (min, max) with 0 <= min < max < 2."""
    if np.ndim(mutation) == 0:
        return float_in("mutation", mutation, 0.0, 2.0, high_open=True)
    if np.ndim(mutation) != 1 or len(mutation) != 2:
        raise ValueError(f"mutation must be a number or a (min, max) pair, got {mutation!r}")
    low, high = (float_in("mutation", value, 0.0, 2.0, high_open=True) for value in mutation)
    if not low < high:
        raise ValueError(f"mutation range must satisfy min < max, got {mutation!r}")
    return (low, high)


@register("de")
class DifferentialEvolution(RestartingScipyTuner):
    """scipy DE (defaults: best1bin, F in [0.5, 1), CR 0.7, 15 d members, fewer at a small budget), one
    generation per ask()."""

    @classmethod
    def anytime_from(cls, dim: int) -> int:
        """From the budget at which the budget rule leaves scipy's 15 d members alone."""
        return budget_free_from(15, dim)

    def __init__(self, bounds, seed, budget=None, *, strategy: str = "best1bin", popsize: int | None = None,
                 mutation=(0.5, 1.0), recombination: float = 0.7, tol: float = 0.01,
                 init: str = "latinhypercube", restarts: bool = True):
        # Settings must exist before the base class starts the first run, and are
        # checked here: scipy would only complain in the worker, at the first ask().
        self.strategy = one_of("strategy", strategy, STRATEGIES)
        # popsize is scipy's multiplier: the population is max(5, popsize * d) members. None: 15,
        # at most budget / (5 d) (at least 1; optimizers.budget), so the default population
        # completes 5 generations where it can (the bench lists DE at budgets >= 5 max(5, d)).
        dim = len(bounds)
        self.popsize = budget_size(15, budget, 1, dim) if popsize is None else positive_int("popsize", popsize)
        self.mutation = _mutation(mutation)
        self.recombination = float_in("recombination", recombination, 0.0, 1.0)
        self.tol = float_in("tol", tol, 0.0, np.inf)
        self.init = one_of("init", init, INITS)
        super().__init__(bounds, seed, budget, restarts=restarts)

    def _new_run(self):
        run_seed = int(self.rng.integers(2**32 - 1))
        bounds = [tuple(row) for row in self.bounds]

        def run(objective):
            return differential_evolution(
                lambda population: objective(population.T),
                bounds,
                strategy=self.strategy,
                maxiter=10**9,
                popsize=self.popsize,
                tol=self.tol,
                mutation=self.mutation,
                recombination=self.recombination,
                **{_SEED_KEYWORD: run_seed},
                polish=False,
                init=self.init,
                updating="deferred",
                vectorized=True,
            )

        return run
