"""CMA-ES through pycma, with independent restarts until the budget is spent.

Sources
-------
* Hansen & Ostermeier (2001), "Completely derandomized self-adaptation in
  evolution strategies", Evolutionary Computation 9(2):159-195; Hansen (2016),
  "The CMA evolution strategy: a tutorial", arXiv:1604.00772.
* pycma (``cma.CMAEvolutionStrategy``, ask/tell), N. Hansen et al.

Settings and why
----------------
* Search runs in the unit cube, x = lower + z * width, so one sigma fits
  coordinates of different widths (the PID box is 40 x 60 x 60).
* ``sigma0=0.25`` of the width: pycma's advice (about 1/4 of the domain).
* x0 uniform in the box, or the first run from a given point (``x0``: a search that
  starts at a known controller, as `scripts/rl_study.py`'s baselines start at the untuned
  one); popsize pycma's default 4 + floor(3 ln d).
* Bounds via pycma's ``bounds=[0, 1]`` option with its default
  ``BoundTransform`` (a smooth map into the box): every point pycma's ask()
  returns is feasible, and tell() gets those same points back.
* When pycma's own stop criteria fire (tolfun, tolx, ...), a fresh run starts
  from a new random x0 with a new seed (``restarts=True``), so the tuner uses
  its whole budget like the others; each run's stop reasons are kept in
  ``run_log``. pycma's seed comes from this tuner's generator (pycma treats
  seed 0 as "random", so 0 is never passed).
* One-dimensional boxes: pycma's diagonal step-size update fails in
  dimension 1 ("not yet initialized (dimension needed)" from its
  ``DiagonalDecoding``), so a 1-D box is searched in 2-D with a second,
  ignored coordinate; the points asked are the first coordinate only.
"""

from __future__ import annotations

import warnings

import math

import numpy as np

from optimizers.budget import budget_free_from, budget_size
from optimizers.interfaces import AskTellTuner
from optimizers.registry import register
from optimizers.checks import as_points_in_box, positive_float, positive_int

from .optional import require


@register("cmaes")
class CMAES(AskTellTuner):
    """pycma CMA-ES in the unit cube with BoundTransform; restarts on convergence.

    Parameters
    ----------
    sigma0 : float
        Initial step size as a fraction of the box width (0.25).
    popsize : int >= 2 or None
        Offspring per generation (None: pycma's 4 + floor(3 ln d), at most budget / 5, at least 2;
        ``optimizers.budget``).
    restarts : bool
        Start a new run when pycma stops (True) or stop the tuner (False).
    options : dict or None
        Extra pycma options (merged over the ones above).
    x0 : sequence of d floats or None
        The first run's start, a point of ``bounds`` (None: uniform in the box); restarts start
        uniformly at random either way.
    """

    @classmethod
    def anytime_from(cls, dim: int) -> int:
        """From the budget at which the budget rule leaves pycma's default population alone."""
        return budget_free_from(4 + int(math.floor(3.0 * math.log(max(2, dim)))))

    def __init__(self, bounds, seed, budget=None, *, sigma0: float = 0.25, popsize: int | None = None,
                 restarts: bool = True, options: dict | None = None, x0=None):
        super().__init__(bounds, seed, budget)
        require("cma", "cma", "cmaes")  # fail at construction, not at the first ask
        self.sigma0 = positive_float("sigma0", sigma0)
        self.popsize = None if popsize is None else positive_int("popsize", popsize, 2)
        self._search_dim = max(2, self.dim)  # see "One-dimensional boxes"
        pycma_default = 4 + int(math.floor(3.0 * math.log(self._search_dim)))
        if self.popsize is None and budget_size(pycma_default, budget, 2) < pycma_default:
            self.popsize = budget_size(pycma_default, budget, 2)  # else pycma's own default, as before
        self.restarts = bool(restarts)
        self.extra_options = dict(options or {})
        self._first_x0 = None if x0 is None else (self._point_in_box("x0", x0) - self.lower) / self.width
        self.run_log: list[dict] = []
        self._es = None
        self._asked = None
        self._done_reasons: dict = {}
        self._start_run()

    def _point_in_box(self, name: str, point) -> np.ndarray:
        try:
            return as_points_in_box(np.asarray(point, dtype=float).reshape(1, -1), self.bounds)[0]
        except (TypeError, ValueError) as error:
            raise ValueError(f"{name} must be one point of the box ({self.dim} finite floats inside it): "
                             f"{error}") from None

    def _start_run(self) -> None:
        cma = require("cma", "cma", "cmaes")
        options = {
            "bounds": [0.0, 1.0],
            "seed": int(self.rng.integers(1, 2**31 - 1)),
            "verbose": -9,
            "maxfevals": np.inf,
        }
        if self.popsize is not None:
            options["popsize"] = self.popsize
        options.update(self.extra_options)
        x0 = self.rng.random(self._search_dim)  # drawn either way, so a given x0 leaves the seeds' stream alone
        if self._first_x0 is not None:
            x0[: self.dim], self._first_x0 = self._first_x0, None
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self._es = cma.CMAEvolutionStrategy(x0, self.sigma0, options)

    def _ask(self) -> np.ndarray:
        if self._done_reasons:
            return np.empty((0, self.dim))
        reasons = dict(self._es.stop())
        if reasons:
            self.run_log.append({"stop": reasons, "evaluations": self._es.countevals})
            if not self.restarts:
                self._done_reasons = {f"cma_{key}": value for key, value in reasons.items()}
                return np.empty((0, self.dim))
            self._start_run()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self._asked = self._es.ask()
        unit = np.clip(np.array(self._asked)[:, : self.dim], 0.0, 1.0)
        return self.clip_to_box(self.lower + unit * self.width)

    def _tell(self, X: np.ndarray, costs: np.ndarray) -> None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self._es.tell(self._asked, self.with_failures_replaced(costs).tolist())

    def _stop(self) -> dict:
        return dict(self._done_reasons)
