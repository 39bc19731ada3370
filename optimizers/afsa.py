"""Artificial fish swarm algorithm (AFSA, Li Xiaolei 2002) as an ask/tell tuner.

One generation: every fish runs its swarm and its follow behaviour (each
falls back to prey, and prey to a random move, as in Li), then swims to the
better of the two results, even if that is worse than where it was. The best
point ever evaluated is the bulletin board (``result``). The behaviours
themselves live in ``optimizers.afsa_behaviours``.

Defaults (and where they come from)
-----------------------------------
* ``n_fish=50``, ``visual=1``, ``step=0.1``: the fj-gym source paper (sec. 4),
  in absolute units of the gains (``scale='absolute'``): the paper's box is
  Kp in [-20, 20], Ki in [-30, 30], Kd in [-30, 30], so visual is 1/40-1/60 of
  the box width there.
* ``crowding=0.618`` (delta) and ``try_number=100``: the MATLAB reference
  implementation of Li's algorithm (Shi Feng et al., *MATLAB intelligent
  algorithms: 30 case studies*, 2011, fish-swarm chapter), whose other
  settings (50 fish, visual 1, step 0.1) are exactly the paper's, so these are
  the most likely values behind the paper's results. delta = 0.618 (the
  golden ratio) is also the value most AFSA papers quote.
* ``food='rank'``: see ``afsa_behaviours``; ``'negated_cost'`` is Li's raw test.

Units: ``scale='absolute'`` means visual and step are in the units of the
search box (the paper's choice); ``scale='box'`` means they are fractions of
the box width, per coordinate (distances are then measured in the unit cube).

Bounds: the initial school is uniform in the box; every probe and move is
clipped to the box (the reference code clips moves).

Batched (Jacobi) versus sequential (Gauss-Seidel) schedule
----------------------------------------------------------
Li updates fish one after another: fish i decides with fish 0..i-1 already
moved (``schedule='sequential'``; each ask() then holds one point). The default
``schedule='batched'`` lets all fish decide from the school as it was at the
start of the generation and runs their programs in lock-step:

1. *probe rounds*: each ask() holds the next probe (swarm centre, prey try)
   of every fish still deciding; a fish whose probe succeeds stops probing,
   exactly as the sequential prey would;
2. *one move batch*: each ask() holds every fish's candidate moves (swarm or
   its fallback, follow or its fallback), all fish together, less those
   already evaluated as padding (below);
3. every fish takes the better of its two moves, all at once.

Why not a single batch per generation: whether a prey's next try is needed
depends on the cost of the previous one, so one batch would have to evaluate
every try and every possible move speculatively (about 2*try_number + 4 points
per fish, most of them never used). The lock-step schedule instead spends
exactly the evaluations the sequential algorithm would spend from the same
school, while a vector env still gets one batch across all fish per round
(per generation: at most 1 + try_number probe rounds, which shrink fast as
fish find better points, then the move batch).

Padding (``pad_multiple``, default 2): a probe round late in a generation
often holds one or three points, and a vector env with two threads then
leaves a core idle for a whole episode. Fish that have finished probing
already know their moves, which the move batch would evaluate anyway; such a
round is topped up with some of them (first decided, first taken) until its
new points are a multiple of ``pad_multiple``. This regroups evaluations and
changes nothing else: the same points are evaluated, each once, and every
fish decides exactly as before (tested), except that when the budget runs out
mid-generation a different subset of that generation's points has been
evaluated. ``pad_multiple=1`` turns it off.

What is identical between the schedules: every behaviour of fish i in
generation g draws from its own random stream (``SeedSequence(seed,
spawn_key=(g, i, behaviour))``), so given the same school a fish makes the
same probes and moves under both schedules. When no fish has a partner within
visual (swarm and follow both reduce to prey), the two schedules therefore
produce the same school, the same evaluated points and the same best point
(tested). With partners in sight they differ only in which school a fish
sees: the generation's start (batched) or the live one (sequential).

Honest counting: every point already evaluated in this run is remembered
(current fish positions included) and never asked again; duplicate requests
inside a batch are asked once.

Running dry: when the school can no longer reach a point it has not evaluated
(a box narrower than ``step``'s float resolution at its coordinates, a box with
only a few representable points, or a school that has evaluated everything in
reach), a generation asks for nothing. After ``idle_generations`` (default 10)
such generations in a row the tuner stops with ``stop() == {'no_new_points': n}``
instead of running generations forever.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from . import afsa_behaviours as fish
from .interfaces import AskTellTuner
from .points import point_key
from .registry import register
from .checks import one_of, positive_float, positive_int

SCALES = ("absolute", "box")
SCHEDULES = ("batched", "sequential")
_BEHAVIOUR_ORDER = ("swarm", "follow")  # Li: swarm first, then follow


@register("afsa")
class ArtificialFishSwarm(AskTellTuner):
    """AFSA tuner (Li Xiaolei 2002); see the module docstring for sources and schedules.

    Parameters
    ----------
    bounds, seed, budget
        See ``AskTellTuner``.
    n_fish : int >= 2
        School size (paper: 50).
    visual : float > 0
        Perception distance (paper: 1), in units set by ``scale``.
    step : float > 0
        Maximum move length (paper: 0.1), in units set by ``scale``.
    try_number : int >= 1
        Prey probes before a random move (reference code: 100).
    crowding : float > 0
        Crowding factor delta (reference code: 0.618).
    scale : {'absolute', 'box'}
        Units of visual and step: box units, or fractions of the box width.
    schedule : {'batched', 'sequential'}
        Jacobi lock-step across fish, or Li's one-fish-at-a-time order.
    food : {'rank', 'negated_cost'}
        Cost -> food-concentration rule of the crowding test.
    max_generations : int >= 1 or None
        Stop after this many generations (None: run until the budget is spent).
    pad_multiple : int >= 1
        Batched schedule: top probe rounds up with already-known moves to a multiple of this many
        new points (the vector env's thread count; 1: off). Regroups evaluations only.
    idle_generations : int >= 1
        Stop after this many generations in a row that ask for no new point (see "Running dry").
    """

    @classmethod
    def anytime_from(cls, dim: int) -> int:
        """Any budget: the paper's school and behaviours are fixed; the budget only cuts the last generation."""
        return 1

    def __init__(
        self,
        bounds,
        seed,
        budget=None,
        *,
        n_fish: int = 50,
        visual: float = 1.0,
        step: float = 0.1,
        try_number: int = 100,
        crowding: float = 0.618,
        scale: str = "absolute",
        schedule: str = "batched",
        food: str = "rank",
        max_generations: int | None = None,
        pad_multiple: int = 2,
        idle_generations: int = 10,
    ):
        super().__init__(bounds, seed, budget)
        self.n_fish = positive_int("n_fish", n_fish, minimum=2)
        self.schedule = one_of("schedule", schedule, SCHEDULES)
        self.scale = one_of("scale", scale, SCALES)
        self.max_generations = None if max_generations is None else positive_int(
            "max_generations", max_generations
        )
        self.pad_multiple = positive_int("pad_multiple", pad_multiple)
        self.idle_generations = positive_int("idle_generations", idle_generations)
        self.settings = fish.FishSettings(
            visual=positive_float("visual", visual),
            step=positive_float("step", step),
            try_number=positive_int("try_number", try_number),
            crowding=positive_float("crowding", crowding),
            food=one_of("food", food, fish.FOOD_RULES),
            lower=self.lower,
            upper=self.upper,
            unit=self.width.copy() if self.scale == "box" else np.ones(self.dim),
        )
        self.generation = 0
        self.positions: np.ndarray | None = None  # current school (n_fish, d)
        self.costs: np.ndarray | None = None
        self.behaviour_counts: dict[str, int] = {}
        self._known: dict[bytes, float] = {}  # every point evaluated in this run
        self._batches_asked = 0  # batches the driver has yielded, to detect idle generations
        self._stop_reasons: dict = {}
        self._driver = self._run()
        self._next_batch = self._advance(None)

    # ------------------------------------------------------------- ask/tell
    def _ask(self) -> np.ndarray:
        return self._next_batch

    def _tell(self, X: np.ndarray, costs: np.ndarray) -> None:
        self._next_batch = self._advance(costs)

    def _stop(self) -> dict:
        return dict(self._stop_reasons)

    # --------------------------------------------------------------- driver
    def _advance(self, costs) -> np.ndarray:
        """Run the algorithm until it needs new evaluations; return that batch."""
        try:
            return self._driver.send(costs)
        except StopIteration:
            if not self._stop_reasons:
                self._stop_reasons = {"max_generations": self.generation}
            return np.empty((0, self.dim))

    def _run(self):
        """The whole run as a generator: yields batches of unknown points, receives their costs."""
        initial = self.clip_to_box(self.lower + self.rng.random((self.n_fish, self.dim)) * self.width)
        initial_costs = yield from self._evaluate(list(initial))
        self.positions, self.costs = initial, np.array(initial_costs)
        idle = 0
        while self.max_generations is None or self.generation < self.max_generations:
            self.generation += 1
            asked_before = self._batches_asked
            if self.schedule == "batched":
                yield from self._batched_generation()
            else:
                yield from self._sequential_generation()
            idle = idle + 1 if self._batches_asked == asked_before else 0
            if idle >= self.idle_generations:
                self._stop_reasons = {"no_new_points": idle}
                return

    def _evaluate(self, points: list, padding=None):
        """Costs of ``points``; only points never evaluated before are yielded (once each).

        ``padding``: a deque of further points (decided moves) from which unknown ones are added,
        leftmost first, until the new points are a multiple of ``pad_multiple``; their costs are
        remembered, not returned. Each point leaves the deque once, so padding costs O(points).
        Points are in the fish's coordinates; ``_problem_point`` maps each to the point asked.
        """
        asked = [self._problem_point(p) for p in points]
        keys = [point_key(p) for p in asked]
        unknown: dict[bytes, np.ndarray] = {}
        for key, point in zip(keys, asked):
            if key not in self._known and key not in unknown:
                unknown[key] = point
        while padding and unknown and len(unknown) % self.pad_multiple:
            point = self._problem_point(padding.popleft())
            key = point_key(point)
            if key not in self._known and key not in unknown:
                unknown[key] = point
        if unknown:
            batch = np.array(list(unknown.values()))
            self._batches_asked += 1
            costs = yield batch
            for key, cost in zip(unknown, costs):
                self._known[key] = float(cost)
        return [self._known[key] for key in keys]

    def _problem_point(self, point: np.ndarray) -> np.ndarray:
        """The point to ask for a fish at ``point``: the fish swim in the problem's box itself."""
        return point

    def _programs(self, school: fish.School, i: int) -> dict:
        programs = {}
        for number, behaviour in enumerate(_BEHAVIOUR_ORDER):
            stream = np.random.SeedSequence(self.seed, spawn_key=(self.generation, i, number))
            programs[behaviour] = fish.BEHAVIOURS[behaviour](
                school, i, self.settings, np.random.default_rng(stream)
            )
        return programs

    def _batched_generation(self):
        school = fish.School(self.positions.copy(), self.costs.copy())
        programs = {}
        requests = {}
        decided = deque()  # moves known before the move batch: padding for probe rounds
        for i in range(self.n_fish):
            for behaviour, program in self._programs(school, i).items():
                programs[(i, behaviour)] = program
                requests[(i, behaviour)] = next(program)
                if requests[(i, behaviour)][0] == fish.MOVE:
                    decided.append(requests[(i, behaviour)][1])
        # Probe rounds: the next probe of every program still deciding (see "Padding").
        while True:
            probing = [key for key, (kind, _) in requests.items() if kind == fish.PROBE]
            if not probing:
                break
            costs = yield from self._evaluate([requests[key][1] for key in probing], decided)
            for key, cost in zip(probing, costs):
                requests[key] = programs[key].send(cost)
                if requests[key][0] == fish.MOVE:
                    decided.append(requests[key][1])
        # One batch with every candidate move of every fish.
        moving = list(requests)
        costs = yield from self._evaluate([requests[key][1] for key in moving])
        outcomes = {key: _finish(programs[key], cost) for key, cost in zip(moving, costs)}
        for i in range(self.n_fish):
            self._settle(i, outcomes[(i, "swarm")], outcomes[(i, "follow")])

    def _sequential_generation(self):
        for i in range(self.n_fish):
            school = fish.School(self.positions.copy(), self.costs.copy())
            outcomes = {}
            for behaviour, program in self._programs(school, i).items():
                kind, point = next(program)
                while True:
                    (cost,) = yield from self._evaluate([point])
                    if kind == fish.MOVE:
                        outcomes[behaviour] = _finish(program, cost)
                        break
                    kind, point = program.send(cost)
            self._settle(i, outcomes["swarm"], outcomes["follow"])

    def _settle(self, i: int, swarm_outcome: fish.Outcome, follow_outcome: fish.Outcome) -> None:
        chosen = fish.better_of(swarm_outcome, follow_outcome)
        self.positions[i] = chosen.position
        self.costs[i] = chosen.cost
        self.behaviour_counts[chosen.behaviour] = self.behaviour_counts.get(chosen.behaviour, 0) + 1


def _finish(program, cost: float) -> fish.Outcome:
    """Send the cost of a program's move; the program must then return its outcome."""
    try:
        program.send(cost)
    except StopIteration as done:
        return done.value
    raise RuntimeError("a fish program asked for more after its move")
