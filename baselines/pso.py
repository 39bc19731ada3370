"""Particle swarm optimization with Clerc's constriction (own implementation).

Sources
-------
* Kennedy & Eberhart (1995), "Particle swarm optimization", Proc. ICNN: the
  algorithm (personal best, global best).
* Clerc & Kennedy (2002), "The particle swarm -- explosion, stability, and
  convergence in a multidimensional complex space", IEEE TEC 6(1):58-73:
  constriction chi = 0.7298 with phi = 4.1, i.e. inertia 0.7298 and
  acceleration coefficients c1 = c2 = 1.49618, the most used "standard"
  setting (also Eberhart & Shi 2000, who add vmax = box width).
* Standard PSO 2007 (Clerc et al., particleswarm.info): swarm size
  10 + floor(2 sqrt(d)), initial velocity (u - x) / 2 with u uniform in the
  box, and confinement: a coordinate leaving the box is set on the wall and
  its velocity to zero.

Why own: no well-kept PSO library is installed, and the algorithm is a few
lines; the ask/tell form batches the whole swarm, so a vector env evaluates
every particle of an iteration in parallel (synchronous update: the global
best changes between iterations, not during one).
"""

from __future__ import annotations

import math

import numpy as np

from optimizers.budget import budget_free_from, budget_size
from optimizers.interfaces import AskTellTuner
from optimizers.registry import register
from optimizers.checks import positive_float, positive_int


@register("pso")
class ParticleSwarm(AskTellTuner):
    """Global-best PSO with constriction; one ask() = the whole swarm.

    Parameters
    ----------
    swarm_size : int >= 2 or None
        Particles; None gives SPSO-2007's 10 + floor(2 sqrt(d)), at most budget / 5 (at least 2;
        ``optimizers.budget``).
    inertia, cognitive, social : float
        chi, chi*phi1, chi*phi2 of Clerc & Kennedy (0.7298, 1.49618, 1.49618).
    max_velocity : float
        Velocity clamp as a fraction of the box width per coordinate (1.0).
    """

    @classmethod
    def anytime_from(cls, dim: int) -> int:
        """From the budget at which the budget rule leaves SPSO-2007's swarm size alone."""
        return budget_free_from(10 + int(math.floor(2.0 * math.sqrt(dim))))

    def __init__(
        self,
        bounds,
        seed,
        budget=None,
        *,
        swarm_size: int | None = None,
        inertia: float = 0.7298,
        cognitive: float = 1.49618,
        social: float = 1.49618,
        max_velocity: float = 1.0,
    ):
        super().__init__(bounds, seed, budget)
        default_size = budget_size(10 + int(math.floor(2.0 * math.sqrt(self.dim))), budget, 2)
        self.swarm_size = positive_int("swarm_size", default_size if swarm_size is None else swarm_size, 2)
        self.inertia = positive_float("inertia", inertia)
        self.cognitive = positive_float("cognitive", cognitive)
        self.social = positive_float("social", social)
        self.vmax = positive_float("max_velocity", max_velocity) * self.width
        shape = (self.swarm_size, self.dim)
        self.x = self.clip_to_box(self.lower + self.rng.random(shape) * self.width)
        other = self.lower + self.rng.random(shape) * self.width
        self.v = np.clip((other - self.x) / 2.0, -self.vmax, self.vmax)
        self.personal_x = self.x.copy()
        self.personal_cost = np.full(self.swarm_size, np.inf)
        self.global_x = self.x[0].copy()
        self.global_cost = np.inf
        self.iteration = 0

    def _ask(self) -> np.ndarray:
        if self.iteration > 0:
            self._move()
        return self.x.copy()

    def _tell(self, X: np.ndarray, costs: np.ndarray) -> None:
        improved = costs < self.personal_cost
        self.personal_x[improved] = X[improved]
        self.personal_cost[improved] = costs[improved]
        best = int(np.argmin(self.personal_cost))
        if self.personal_cost[best] < self.global_cost or self.iteration == 0:
            self.global_cost = float(self.personal_cost[best])
            self.global_x = self.personal_x[best].copy()
        self.iteration += 1

    def _move(self) -> None:
        r1 = self.rng.random(self.x.shape)
        r2 = self.rng.random(self.x.shape)
        self.v = (
            self.inertia * self.v
            + self.cognitive * r1 * (self.personal_x - self.x)
            + self.social * r2 * (self.global_x - self.x)
        )
        self.v = np.clip(self.v, -self.vmax, self.vmax)
        moved = self.x + self.v
        # Confinement (SPSO 2007): stop on the wall, lose the velocity component.
        outside = (moved < self.lower) | (moved > self.upper)
        self.x = self.clip_to_box(moved)
        self.v[outside] = 0.0
