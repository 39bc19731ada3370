"""The one run loop every tuner goes through.

``minimize`` is the contract other tools call; ``minimize_problem`` is the loop
itself and works with any problem object that has ``bounds``, ``dim``,
``budget``, ``evaluations`` and ``evaluate(X) -> (costs, infos)``:
``FunctionProblem`` here, ``fj_gym.TuningProblem`` (the env's tuning problem) and
the bench's ``UnitBoxProblem`` are.
"""

from __future__ import annotations

import time

import numpy as np

from .interfaces import AskTellTuner
from .points import point_keys
from .problem import FunctionProblem, Result
from .registry import make

#: a run that gets this many batches in a row without a single new point (every
#: row already evaluated in this run, or answered from the problem's cache) is
#: stopped with ``stop == {'stalled': n}``, so it cannot spin forever
MAX_STALLED_BATCHES = 100


def minimize(name: str, objective, bounds, budget: int, seed: int, **settings) -> Result:
    """Minimize ``objective`` over the box ``bounds`` with the registered tuner ``name``.

    Parameters
    ----------
    name : str
        A name from ``optimizers.available()``, e.g. ``'afsa'``.
    objective : callable
        Maps an (n, d) array to n costs.
    bounds : array-like (d, 2)
        The search box, in the objective's units.
    budget : int > 0
        Maximum number of charged evaluations (see ``FunctionProblem``).
    seed : int >= 0
        Seed of every random stream of the tuner.
    **settings
        Tuner settings, passed to its constructor.
    """
    problem = FunctionProblem(objective, bounds, budget)
    tuner = make(name, bounds=problem.bounds, seed=seed, budget=budget, **settings)
    return minimize_problem(tuner, problem)


def minimize_problem(tuner: AskTellTuner, problem, *, max_stalled_batches: int = MAX_STALLED_BATCHES) -> Result:
    """Run ``tuner`` on ``problem`` until the tuner stops or the budget is spent.

    The last batch is truncated to what the budget can pay for (a problem with
    ``unseen_mask`` lets cache hits through for free; otherwise every row is
    assumed to cost one), so the budget is never exceeded. The tuner is closed
    at the end, whatever happens.

    A candidate whose objective raised comes back from the problem as a failed
    evaluation (``info['failed']``, cost +inf): it is charged, told to the
    tuner as +inf, listed in ``Result.failures`` with its error, and the run
    goes on.

    Stall guard: a batch makes progress only if some row is a point this run
    has not evaluated yet and the problem charged it. ``max_stalled_batches``
    batches in a row without progress stop the run (``{'stalled': n}``). The
    run keeps its own record of evaluated points, so this holds for problems
    without a cache too (they would charge the repeats).
    """
    problem_bounds = np.asarray(problem.bounds, dtype=float)
    if problem_bounds.shape != tuner.bounds.shape or not np.array_equal(problem_bounds, tuner.bounds):
        raise ValueError("the tuner was built for other bounds than the problem's")
    start = time.perf_counter()
    history: list[tuple[int, float]] = []
    charged = int(problem.evaluations)
    best_x, best_cost = None, np.inf
    failures: list[tuple[int, np.ndarray, str]] = []
    stalled = 0
    evaluated_keys: set[bytes] = set()
    reasons: dict = {}
    try:
        while True:
            reasons = tuner.stop()
            if reasons:
                break
            remaining = int(problem.budget) - int(problem.evaluations)
            if remaining <= 0:
                reasons = {"budget": int(problem.budget)}
                break
            batch = tuner.ask()
            keep = _affordable_rows(problem, batch, remaining)
            if batch.shape[0] == 0:
                tuner.tell(batch, np.empty(0))
                reasons = tuner.stop() or {"empty_batch": True}
                break
            costs, infos = problem.evaluate(batch[:keep])
            tuner.tell(batch[:keep], costs)
            new_in_batch = 0
            for row, (key, cost, info) in enumerate(zip(point_keys(batch[:keep]), costs, infos)):
                first_time = key not in evaluated_keys
                evaluated_keys.add(key)
                if info.get("cached", False):
                    continue
                new_in_batch += first_time
                charged += 1
                if info.get("failed", False):
                    failures.append((charged, batch[row].copy(), str(info.get("error"))))
                if best_x is None or cost < best_cost:
                    best_x, best_cost = batch[row].copy(), float(cost)
                history.append((charged, best_cost))
            if keep < batch.shape[0]:
                reasons = {"budget": int(problem.budget)}
                break
            stalled = 0 if new_in_batch else stalled + 1
            if stalled >= max_stalled_batches:
                reasons = {"stalled": stalled}
                break
    finally:
        tuner.close()
    return Result(
        best_x=best_x,
        best_cost=float(best_cost),
        evaluations=int(problem.evaluations),
        history=history,
        stop=dict(reasons),
        wall_s=time.perf_counter() - start,
        failed_evaluations=len(failures),
        failures=failures,
    )


def _affordable_rows(problem, batch: np.ndarray, remaining: int) -> int:
    """Longest prefix of ``batch`` whose charged evaluations fit in ``remaining``."""
    if batch.shape[0] == 0:
        return 0
    if hasattr(problem, "unseen_mask"):
        charged_so_far = np.cumsum(problem.unseen_mask(batch))
        return int(np.searchsorted(charged_so_far, remaining, side="right"))
    return min(batch.shape[0], remaining)
