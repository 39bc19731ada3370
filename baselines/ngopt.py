"""Nevergrad's NGOpt, its algorithm selector, through nevergrad's ask/tell API.

Sources
-------
* Rapin & Teytaud (2018), Nevergrad, a gradient-free optimization platform;
  Meunier et al. (2022), "Black-box optimization revisited: improving
  algorithm selection wizards through massive benchmarking", IEEE Trans.
  Evolutionary Computation 26(3):490-500: NGOpt, a wizard that picks an
  algorithm (or a chain of them) from the budget, the dimension, the number
  of workers and the noise.

Settings and why
----------------
* Search runs in the unit cube, x = lower + u * width: the parametrization is
  ``ng.p.Array(init=start, lower=0, upper=1)``, so NGOpt sees a bounded,
  continuous d-dimensional problem (nevergrad keeps every candidate inside).
* Start point: uniform in the box, from the tuner's generator (as ``cmaes``'s
  x0). NGOpt's algorithms start from the parametrization's value, the box
  centre by default, and Cobyla, its pick at small budgets, is deterministic:
  every seed would give the same run.
* The budget goes to NGOpt, which needs it: its choice of algorithm, and so
  the size of any population, follows the budget (nevergrad 1.0.12, one
  worker: Cobyla up to budget 100 in 3-D and up to at least 400 in 18-D;
  a CMA-based meta-model from budget 200 in 3-D). A budget of None is refused.
* ``batch_size`` is NGOpt's ``num_workers``: that many candidates per ask()
  (NGOpt picks algorithms that can run them in parallel). The last batch is
  cut to what the budget has left.
* ``noisy=False`` tells NGOpt the function is deterministic: a bench problem's
  training cost is a fixed set of draws per seed, and a repeated point is
  answered from its cache, so re-evaluations (what nevergrad's noise
  handling spends budget on) would bring nothing. ``noisy=True`` declares
  it noisy (NGOpt then picks a noise-handling algorithm such as TBPSA).
* Seeding: the parametrization's ``random_state`` is a
  ``numpy.random.RandomState`` seeded from the tuner's generator; every
  algorithm NGOpt picks draws from it.
* Failed evaluations (+inf) are told as ``AskTellTuner.with_failures_replaced``
  (worse than every cost seen): some of NGOpt's algorithms cannot digest inf.
* Incumbent: the best-observed point is ``result``;
  ``reported_points()['recommended']`` is NGOpt's own recommendation
  (``provide_recommendation``), which fj-bench validates beside it.
* Some algorithms NGOpt picks (Cobyla, through scipy) run in a thread of
  nevergrad's; ``close`` stops every such thread.
* numpy >= 2.4: nevergrad 1.0.12's meta-model (``learn_on_k_best``, which NGOpt
  uses from budget 200 in 3-D) calls ``float()`` on a length-1 array, a
  TypeError since numpy 2.4. `_allow_length_one_float` gives that one module
  a ``float`` that converts a length-1 array as numpy < 2.4 did (the same
  number), and nothing else changes.
"""

from __future__ import annotations

import builtins
import warnings

import numpy as np

from optimizers.checks import positive_int
from optimizers.interfaces import AskTellTuner
from optimizers.registry import register

from .optional import require


@register("ngopt")
class NGOpt(AskTellTuner):
    """nevergrad's NGOpt on the unit cube, told the budget; ``batch_size`` candidates per ask().

    Parameters
    ----------
    batch_size : int >= 1
        Candidates per ask(), NGOpt's ``num_workers`` (1).
    noisy : bool
        Declare the cost noisy to NGOpt (False; see the module docstring).
    """

    def __init__(self, bounds, seed, budget=None, *, batch_size: int = 1, noisy: bool = False):
        super().__init__(bounds, seed, budget)
        self.batch_size = positive_int("batch_size", batch_size)
        self.noisy = bool(noisy)
        if self.budget is None:
            raise ValueError("budget must be a positive integer for 'ngopt' (NGOpt picks its algorithm "
                             "by the budget), got None")
        ng = require("nevergrad", "nevergrad", "ngopt")
        _allow_length_one_float()
        start = self.rng.random(self.dim)  # see "Start point"
        parametrization = ng.p.Array(init=start, lower=0.0, upper=1.0)
        parametrization.random_state = np.random.RandomState(int(self.rng.integers(2**31 - 1)))
        parametrization.function.deterministic = not self.noisy
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self.optimizer = ng.optimizers.NGOpt(parametrization=parametrization, budget=self.budget,
                                                 num_workers=self.batch_size)
        self._candidates: list = []

    def _ask(self) -> np.ndarray:
        size = min(self.batch_size, max(1, self.budget - len(self._told_points)))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # e.g. "underlying optimizer has already converged"
            self._candidates = [self.optimizer.ask() for _ in range(size)]
        unit = np.array([np.asarray(candidate.value, dtype=float) for candidate in self._candidates])
        return self.clip_to_box(self.lower + np.clip(unit, 0.0, 1.0) * self.width)

    def _tell(self, X: np.ndarray, costs: np.ndarray) -> None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for candidate, cost in zip(self._candidates, self.with_failures_replaced(costs)):
                self.optimizer.tell(candidate, float(cost))
        self._candidates = []

    def reported_points(self) -> dict[str, np.ndarray]:
        """``{'recommended': x}``: NGOpt's recommendation, in box units (none before a cost is told)."""
        if not self._told_points:
            return {}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            unit = np.asarray(self.optimizer.provide_recommendation().value, dtype=float)
        return {"recommended": self.clip_to_box(self.lower + np.clip(unit, 0.0, 1.0) * self.width)}

    @property
    def selected(self) -> str:
        """Name of the algorithm NGOpt picked for this budget, dimension and batch size."""
        return str(self.optimizer.optim.name)

    def close(self) -> None:
        """Stop the threads of the algorithms nevergrad runs in the background (Cobyla's); idempotent."""
        for optimizer in _sub_optimizers(self.optimizer):
            thread = getattr(optimizer, "_messaging_thread", None)
            if thread is not None and thread.is_alive():
                thread.stop()
                thread._thread.join(timeout=5.0)


def _sub_optimizers(root) -> list:
    """``root`` and every nevergrad optimizer it holds (NGOpt's pick, a chain's or portfolio's members)."""
    from nevergrad.optimization.base import Optimizer

    found, stack, seen = [], [root], set()
    while stack:
        optimizer = stack.pop()
        if id(optimizer) in seen:
            continue
        seen.add(id(optimizer))
        found.append(optimizer)
        for value in vars(optimizer).values():
            members = value if isinstance(value, (list, tuple)) else [value]
            stack.extend(member for member in members if isinstance(member, Optimizer))
    return found


def _length_one_float(value) -> float:
    """``float(value)``, with a length-1 array taken as its one element (numpy < 2.4's rule)."""
    if isinstance(value, np.ndarray) and value.size == 1:
        return builtins.float(value.reshape(-1)[0])
    return builtins.float(value)


def _allow_length_one_float() -> None:
    """Give nevergrad's meta-model module `_length_one_float` as its ``float`` (see the module docstring)."""
    from nevergrad.optimization import metamodel

    metamodel.float = _length_one_float
