"""Adaptive AFSA: Li's fish in the unit cube, visual sized to the school, visual and step shrinking.

The behaviours (prey, swarm, follow, random), the bulletin board, the batched
and sequential schedules and the honest counting are those of ``afsa``
(``optimizers.afsa``, ``optimizers.afsa_behaviours``). Three things differ:

1. **Box-normalised coordinates.** The fish live in the unit cube [0, 1]^d:
   fish position u maps to the asked point ``x = lower + u * (upper - lower)``
   (clipped to the box against round-off). Distances, visual and step are
   measured in the cube, so every coordinate counts alike whatever its units.
   Known points are keyed by the asked point x, so two positions that round to
   the same x are asked once.

2. **Visual sized to the school.** For N fish uniform in the unit cube, the
   expected number of other fish inside a ball of radius r around a fish is
   about ``(N - 1) * V_d * r**d`` (V_d = pi**(d/2) / Gamma(d/2 + 1), the
   volume of the unit d-ball; walls ignored). The initial visual makes that
   count ``expected_neighbours`` (default 1), so swarm and follow have
   about one partner to work with from the first generation, instead of none
   (visual too small: every fish only preys) or all (too large: the school
   collapses onto one centre):

       visual_0 = (expected_neighbours / ((N - 1) * V_d)) ** (1 / d),

   clipped to [``VISUAL_FLOOR``, sqrt(d) / 2]: sqrt(d) / 2 is the cube's
   half-diagonal (a fish at the centre then sees the whole cube; the cap
   binds only when more neighbours are asked for than a school that small
   can give), and the floor keeps the visual above round-off for huge
   schools in one dimension. ``step_0 = step_ratio * visual_0``. The walls
   make the true count smaller, more so in high dimensions, where the ball
   reaches out of the cube (visual_0 grows like sqrt(d / (2 pi e))).

3. **Visual and step shrink over the run**, following Wang, Zhou and Ma
   (2005): Wang Cui-Ru, Zhou Chun-Lei, Ma Jian-Wei, "An improved artificial
   fish-swarm algorithm and its application in feed-forward neural
   networks", Proc. 4th Int. Conf. on Machine Learning and Cybernetics
   (ICMLC 2005), Guangzhou; one of the parameter-adaptive variants reviewed
   by Neshat et al., "Artificial fish swarm algorithm: a survey of the
   state-of-the-art, hybridization, combinatorial and indicative
   applications", Artif. Intell. Rev. 42:965-997 (2014). Their rule, at
   iteration t of T_max, as the later AFSA literature restates it (the 2005
   full text was not at hand when this module was written):

       Visual = alpha * Visual + Visual_min,   Step = alpha * Step + Step_min,
       alpha = exp(-30 * (t / T_max) ** s),    s an integer > 1.

   Here it is applied in closed form, anchored at the initial values so that
   the run starts exactly at visual_0 and step_0 and ends at the minima:

       visual(t) = visual_min + alpha(t) * (visual_0 - visual_min),
       step(t)   = step_min   + alpha(t) * (step_0   - step_min),
       alpha(t)  = exp(-30 * progress(t) ** s),

   with ``visual_min = min_fraction * visual_0`` and ``step_min =
   min_fraction * step_0``. ``progress`` is the share of the budget spent
   when generation t starts (evaluations / budget): generations differ in
   cost, and the budget is what every tuner is given. Without a budget it is
   ``t / max_generations``, and without either ``t / DEFAULT_HORIZON``
   generations (then the minima hold).

Defaults (chosen for this implementation, not taken from Wang et al., whose
settings are for network training): 5 fish, ``try_number=1``,
``crowding=0.618``, ``step_ratio=0.5``, ``s=6``, ``min_fraction=1e-2``. They
were picked from a small grid (n_fish 3-20, try_number 1-5, s 3-9, step_ratio
0.25-2, min_fraction 1e-3-3e-2) on shifted 3-D sphere and Rastrigin and on
seeds 0-6 of ``scripts/afsa_adaptive_suite.py`` at 500 and 2000 evaluations
(its committed table uses seeds 100-114):
a small school and one prey probe buy many generations from a small budget
(Li's 100 probes spend whole budgets on one generation), and with s = 6 the
visual stays near visual_0 for about the first half of the budget
(alpha(0.5) = 0.63) and reaches the minima by 80% of it (alpha(0.8) = 4e-4).

Stopping: the run ends (``stop()`` says ``'no_new_points'``) after
``max_idle_generations`` generations in a row that propose no point not
evaluated before: in practice when the box is so narrow that the fish
positions round to a handful of floating-point points, so nothing new can be
asked.
"""

from __future__ import annotations

import math

import numpy as np

from . import afsa_behaviours as fish
from .afsa import ArtificialFishSwarm
from .registry import register
from .budget import budget_size
from .checks import as_bounds, float_in, positive_float, positive_int

#: smallest initial visual (unit-cube lengths)
VISUAL_FLOOR = 1e-6
#: generations over which visual and step shrink when neither budget nor max_generations is given
DEFAULT_HORIZON = 100
#: Wang et al.'s decay constant in alpha = exp(-30 (t / T_max)^s)
DECAY_CONSTANT = 30.0
#: evaluations one fish spends per generation with the defaults (a prey probe, the swarm and
#: follow moves and their fallbacks; 4 to 5 measured on the bench's toy): sizes the school
EVALUATIONS_PER_FISH = 5


def unit_ball_volume(dim: int) -> float:
    """Volume of the unit ball in ``dim`` dimensions: pi^(d/2) / Gamma(d/2 + 1)."""
    return math.pi ** (dim / 2.0) / math.gamma(dim / 2.0 + 1.0)


def expected_neighbours(n_fish: int, dim: int, visual: float) -> float:
    """Expected number of the other fish within ``visual`` of a fish, N fish uniform in [0, 1]^d.

    ``(N - 1) * V_d * visual^d``: the share of the cube a ball of radius ``visual`` covers, times
    the others; walls ignored (exact for a fish far from the walls and visual below the margin).
    """
    return (n_fish - 1) * unit_ball_volume(dim) * visual**dim


def school_visual(n_fish: int, dim: int, neighbours: float = 1.0) -> float:
    """Initial visual (unit-cube length) at which a fish expects ``neighbours`` others in sight.

    Solves ``expected_neighbours(n_fish, dim, visual) == neighbours`` and clips the result to
    [VISUAL_FLOOR, sqrt(dim) / 2].
    """
    visual = (neighbours / ((n_fish - 1) * unit_ball_volume(dim))) ** (1.0 / dim)
    return float(np.clip(visual, VISUAL_FLOOR, math.sqrt(dim) / 2.0))


def shrink_factor(progress: float, exponent: float) -> float:
    """Wang et al.'s alpha = exp(-30 * progress^s), progress in [0, 1] (clipped)."""
    progress = min(max(float(progress), 0.0), 1.0)
    return math.exp(-DECAY_CONSTANT * progress**exponent)


@register("afsa-adaptive")
class AdaptiveFishSwarm(ArtificialFishSwarm):
    """AFSA in the unit cube with school-sized, shrinking visual and step; see the module docstring.

    Parameters
    ----------
    bounds, seed, budget
        See ``AskTellTuner``. The budget sets the shrink schedule's horizon.
    n_fish : int >= 2 or None
        None: 5, fewer at a small budget, at most budget / (5 · EVALUATIONS_PER_FISH), at least 2
        (``optimizers.budget``), so the school completes 5 generations from a budget of 50.
        School size.
    expected_neighbours : float > 0
        Partners a fish expects within the initial visual (sets visual_0).
    step_ratio : float > 0
        step_0 / visual_0.
    min_fraction : float in (0, 1]
        visual_min / visual_0 and step_min / step_0.
    shrink_exponent : float > 0
        s in alpha = exp(-30 progress^s) (Wang et al.: an integer > 1).
    try_number, crowding, schedule, food, max_generations, pad_multiple
        As for ``afsa``.
    max_idle_generations : int >= 1
        Stop after this many generations in a row without a new point to ask.
    """

    @classmethod
    def anytime_from(cls, dim: int) -> None:
        """None: the budget is the horizon of the visual and step shrink, and sizes the school."""
        return None

    def __init__(
        self,
        bounds,
        seed,
        budget=None,
        *,
        n_fish: int | None = None,
        expected_neighbours: float = 1.0,
        step_ratio: float = 0.5,
        min_fraction: float = 1e-2,
        shrink_exponent: float = 6.0,
        try_number: int = 1,
        crowding: float = 0.618,
        schedule: str = "batched",
        food: str = "rank",
        max_generations: int | None = None,
        pad_multiple: int = 2,
        max_idle_generations: int = 10,
    ):
        # The parent starts the run (asks the first school) inside its __init__, and the run reads
        # the schedule, so the schedule is set up first from the raw arguments.
        dim = as_bounds(bounds).shape[0]
        # None: 5 fish, fewer at small budgets so the school completes MIN_GENERATIONS generations
        # (a generation costs about EVALUATIONS_PER_FISH evaluations per fish; optimizers.budget)
        n_fish = budget_size(5, budget, 2, EVALUATIONS_PER_FISH) if n_fish is None \
            else positive_int("n_fish", n_fish, minimum=2)
        self.expected_neighbours = positive_float("expected_neighbours", expected_neighbours)
        self.step_ratio = positive_float("step_ratio", step_ratio)
        self.min_fraction = float_in("min_fraction", min_fraction, 0.0, 1.0)
        if self.min_fraction == 0.0:
            raise ValueError("min_fraction must be > 0 (a zero visual sees nothing)")
        self.shrink_exponent = positive_float("shrink_exponent", shrink_exponent)
        self.max_idle_generations = positive_int("max_idle_generations", max_idle_generations)
        self.initial_visual = school_visual(n_fish, dim, self.expected_neighbours)
        self.initial_step = self.step_ratio * self.initial_visual
        #: one row per generation: (generation, progress, visual, step), unit-cube lengths
        self.schedule_history: list[tuple[int, float, float, float]] = []
        self._idle_generations = 0
        self._out_of_new_points = False
        super().__init__(
            bounds,
            seed,
            budget,
            n_fish=n_fish,
            visual=self.initial_visual,
            step=self.initial_step,
            try_number=try_number,
            crowding=crowding,
            scale="box",
            schedule=schedule,
            food=food,
            max_generations=max_generations,
            pad_multiple=pad_multiple,
        )

    # -------------------------------------------------------------- schedule
    def progress(self) -> float:
        """Share of the run done when the next generation starts, in [0, 1]."""
        if self.budget is not None:
            return min(1.0, len(self._known) / self.budget)
        horizon = self.max_generations if self.max_generations is not None else DEFAULT_HORIZON
        return min(1.0, self.generation / horizon)

    def visual_and_step(self, progress: float) -> tuple[float, float]:
        """Visual and step (unit-cube lengths) at ``progress`` (see the module docstring)."""
        alpha = shrink_factor(progress, self.shrink_exponent)
        visual_min = self.min_fraction * self.initial_visual
        step_min = self.min_fraction * self.initial_step
        return (
            visual_min + alpha * (self.initial_visual - visual_min),
            step_min + alpha * (self.initial_step - step_min),
        )

    def _unit_cube_settings(self, visual: float, step: float) -> fish.FishSettings:
        return fish.FishSettings(
            visual=visual,
            step=step,
            try_number=self.settings.try_number,
            crowding=self.settings.crowding,
            food=self.settings.food,
            lower=np.zeros(self.dim),
            upper=np.ones(self.dim),
            unit=np.ones(self.dim),
        )

    # ------------------------------------------------------------ ask/tell
    def _stop(self) -> dict:
        if self._out_of_new_points:
            return {"no_new_points": self._idle_generations}
        return super()._stop()

    def _problem_point(self, point: np.ndarray) -> np.ndarray:
        return self.clip_to_box(self.lower + point * self.width)

    def _run(self):
        """The run in unit-cube coordinates; the schedule is set at the start of every generation."""
        initial = self.rng.random((self.n_fish, self.dim))
        initial_costs = yield from self._evaluate(list(initial))
        self.positions, self.costs = initial, np.array(initial_costs)
        while self.max_generations is None or self.generation < self.max_generations:
            progress = self.progress()
            visual, step = self.visual_and_step(progress)
            self.settings = self._unit_cube_settings(visual, step)
            self.generation += 1
            self.schedule_history.append((self.generation, progress, visual, step))
            known_before = len(self._known)
            if self.schedule == "batched":
                yield from self._batched_generation()
            else:
                yield from self._sequential_generation()
            self._idle_generations = 0 if len(self._known) > known_before else self._idle_generations + 1
            if self._idle_generations >= self.max_idle_generations:
                self._out_of_new_points = True
                return
