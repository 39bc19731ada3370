"""Nelder-Mead simplex: scipy.optimize.minimize(method='Nelder-Mead'), with restarts.

Sources
-------
* Nelder & Mead (1965), "A simplex method for function minimization",
  Computer Journal 7:308-313.
* scipy.optimize.minimize, method 'Nelder-Mead' (Gao & Han 2012 adaptive
  coefficients available with ``adaptive=True``).

Settings and why
----------------
* Start: x0 uniform in the box; initial simplex x0 + h_k e_k with
  h_k = ``initial_step`` (0.1) * width_k, flipped to -h_k where +h_k would
  leave the box. (scipy's default simplex, 5 % of |x0_k|, depends on where the
  origin is, which is meaningless for gains.)
* Bounds: scipy's bounded Nelder-Mead clips every vertex and trial point to
  the box, so every evaluated point is feasible.
* Tolerances: scipy's defaults xatol = fatol = 1e-4 (units of x and of the
  cost). When they are met, a new run starts from a new random x0
  (``restarts=True``): a local method on a multimodal cost needs restarts to
  use a budget, and plain random restarts are the simplest honest choice.
* Nelder-Mead is sequential: each ask() holds one point.
* Runs through a thread bridge (``baselines.scipy_bridge``).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import Bounds, minimize

from optimizers.registry import register
from optimizers.checks import positive_float

from .scipy_tuner import RestartingScipyTuner


@register("nelder-mead")
class NelderMead(RestartingScipyTuner):
    """scipy Nelder-Mead in the box, restarted from random points until the budget is spent."""

    @classmethod
    def anytime_from(cls, dim: int) -> int:
        """Any budget: the simplex and its restarts never look at the budget, which only stops them."""
        return 1

    def __init__(self, bounds, seed, budget=None, *, initial_step: float = 0.1, xatol: float = 1e-4,
                 fatol: float = 1e-4, adaptive: bool = False, restarts: bool = True):
        self.initial_step = positive_float("initial_step", initial_step)
        self.xatol = positive_float("xatol", xatol)
        self.fatol = positive_float("fatol", fatol)
        self.adaptive = bool(adaptive)
        super().__init__(bounds, seed, budget, restarts=restarts)

    def initial_simplex(self, x0: np.ndarray) -> np.ndarray:
        """x0 plus one vertex per axis, ``initial_step`` box widths away, inside the box."""
        steps = self.initial_step * self.width
        steps = np.where(x0 + steps <= self.upper, steps, -steps)
        simplex = np.repeat(x0[None, :], self.dim + 1, axis=0)
        simplex[1:] += np.diag(steps)
        return self.clip_to_box(simplex)

    def _new_run(self):
        x0 = self.clip_to_box(self.lower + self.rng.random(self.dim) * self.width)
        simplex = self.initial_simplex(x0)
        box = Bounds(self.lower, self.upper)
        options = {"initial_simplex": simplex, "xatol": self.xatol, "fatol": self.fatol,
                   "maxiter": 10**9, "maxfev": 10**9, "adaptive": self.adaptive}

        def run(objective):
            return minimize(lambda x: float(objective(x[None, :])[0]), x0, method="Nelder-Mead",
                            bounds=box, options=options)

        return run
