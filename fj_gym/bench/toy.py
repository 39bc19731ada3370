"""A cheap analytic stand-in for `TuningProblem`: a noisy shifted sphere on the PID box.

It has the scoring API the harness codes against (``bounds``, ``dim``,
``budget``, ``evaluations``, ``evaluate``, ``validate``,
``validation_evaluations``, ``close``), so the harness tests and the overhead
script run in seconds without the simulator.

Each scenario draw k perturbs the sphere multiplicatively and with a small
ripple, J_k(x) = (1 + f(x)) (1 + a z_k) + b sin(w_k . u), where f is the
sphere in box-normalised coordinates u. The training set (``n_train`` draws)
depends on the seed; the held-out set (``n_validation`` draws) does not, so
every tuner is scored on the same draws, as in the real problem.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from fj_gym.constants import N_JOINTS, PID_BOUNDS
from optimizers.problem import FunctionProblem

#: seed of the held-out draws: fixed, shared by every cell
VALIDATION_SEED = 2**20 + 7


@dataclass(frozen=True)
class Validation:
    """Held-out score of n gain vectors: ``mean`` (n,), ``se`` (n,), ``costs`` (n, n_draws), ``infos`` (n dicts)."""

    mean: np.ndarray
    se: np.ndarray
    costs: np.ndarray
    infos: list


class ToyProblem(FunctionProblem):
    """Noisy shifted sphere over the paper's PID box (3-D) or its per-joint tile (18-D).

    Parameters
    ----------
    budget : int > 0
        Charged evaluations allowed.
    seed : int >= 0
        Seed of the training draws.
    per_joint : bool
        18-D gains (6 joints x Kp, Ki, Kd) instead of 3-D.
    n_train, n_validation : int
        Training and held-out draws per score.
    seconds_per_evaluation : float
        Sleep per charged evaluation [s], to stand in for a simulator (overhead measurement).
    """

    def __init__(self, budget: int, seed: int = 0, *, per_joint: bool = False, n_train: int = 4,
                 n_validation: int = 8, seconds_per_evaluation: float = 0.0):
        bounds = np.tile(PID_BOUNDS, (N_JOINTS, 1)) if per_joint else np.array(PID_BOUNDS)
        super().__init__(self._train_cost, bounds, budget)
        self.seconds_per_evaluation = float(seconds_per_evaluation)
        dim = bounds.shape[0]
        self._centre = np.full(dim, 0.3)  # optimum in the unit box; paper-like gains sit near it
        self._train = _Draws(np.random.default_rng(seed), n_train, dim)
        self._validation = _Draws(np.random.default_rng(VALIDATION_SEED), n_validation, dim)
        self.train_size = int(n_train)  # draws per charged evaluation, as TuningProblem's
        self.validation_evaluations = 0

    def _unit(self, X):
        return (np.atleast_2d(X) - self.bounds[:, 0]) / (self.bounds[:, 1] - self.bounds[:, 0])

    def _per_draw(self, X, draws) -> np.ndarray:
        U = self._unit(X)
        base = 1.0 + 4.0 * np.sum((U - self._centre) ** 2, axis=1)
        return base[:, None] * (1.0 + 0.05 * draws.z[None, :]) + 0.02 * np.sin(U @ draws.w.T)

    def _train_cost(self, X) -> np.ndarray:
        if self.seconds_per_evaluation:
            time.sleep(self.seconds_per_evaluation * len(X))
        return self._per_draw(X, self._train).mean(axis=1)

    def validate(self, X) -> Validation:
        """Mean J over the held-out draws (not charged), its SE, per-draw costs and metric infos."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        costs = self._per_draw(X, self._validation)
        n_draws = costs.shape[1]
        self.validation_evaluations += X.shape[0] * n_draws
        if self.seconds_per_evaluation:
            time.sleep(self.seconds_per_evaluation * len(X))
        mean = costs.mean(axis=1)
        se = costs.std(axis=1, ddof=1) / np.sqrt(n_draws)
        infos = [{
            "ripple_Nm": np.full(6, 0.01 * m),
            "settling_s": np.linspace(0.1, 0.6, 6) * m,
            "tracking_rms_rad": np.full(6, 1e-4 * m),
            "diverged_fraction": 0.0,
        } for m in mean]
        return Validation(mean=mean, se=se, costs=costs, infos=infos)

    def close(self) -> None:
        pass


@dataclass(frozen=True)
class _Draws:
    """Scenario draws: a multiplicative factor z (k,) and ripple frequencies w (k, d)."""

    z: np.ndarray
    w: np.ndarray

    def __init__(self, rng, count, dim):
        object.__setattr__(self, "z", rng.standard_normal(count))
        object.__setattr__(self, "w", rng.uniform(5.0, 15.0, (count, dim)))
