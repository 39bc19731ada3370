"""Named, fixed sets of scenario draws: what a gain vector is tuned on and scored on (SPEC §4).

A single episode's J is chaotic at the few-% level: which clearance impact sets
the extreme of the ripple shifts with any perturbation. So a tuner scores a gain
vector as the mean J over a fixed **training set** of K draws, and the reported
score is the mean J over a disjoint **held-out validation set**, with its
standard error. Both sets are the same for every tuner and every process
(common random numbers), so two tuners' scores are paired draw by draw.

The distribution (`ScenarioDistribution`), around a base scenario:

| what | draw |
|---|---|
| impact time | t_imp + U(−0.08, 0.08)·T (paper: 2.6–3.4 s of 5 s) |
| impact direction | uniform on the spherical cap within 30° of the base direction |
| clearance, per joint | c_j·U(0.8, 1.2) (an ideal joint stays ideal) |
| episode seed | a fresh integer (sensor noise and other per-episode draws) |

With `ranges` (the env's `randomize` beside `scenario_set`), each draw also takes the named
fields uniformly from their ranges: a fixed, finite sample of a wider distribution (the
amortized RL policy's training scenarios, `scripts/rl_study.py`).

Draw k of set S is made by ``numpy.random.default_rng([SET_SEEDS[S], k])``, so
it does not depend on the set's size (a larger set extends a smaller one) nor
on anything a tuner does. The sets are disjoint: their seeds differ (the
tests check that no validation draw equals a training draw).
Defaults: K = 8 training draws, 128 validation draws (sizes chosen by
`scripts/problem_study.py`: the validation mean's relative SE ≤ 1% at the best
point, the training mean's sd under small gain perturbations ≤ 2%).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .cache import LRUCache
from .scenario import N_JOINTS, Scenario, randomized

#: Root seed of each named set.
SET_SEEDS = {"train": 20261216, "validation": 20261217}
#: Default number of draws of each named set.
SET_SIZES = {"train": 8, "validation": 128}
SET_NAMES = tuple(SET_SEEDS)
#: Scenario sets kept built, one per (base, set, size, distribution, ranges). Every env of a process
#: draws from them, because a vector env's sub-envs reset on the same sets: each building its own
#: copy cost a 128-sub-env validation batch 128 builds of the 128-draw set (0.3 ms of CPU a draw,
#: 4.9 s in all) where one does. Bounded, since an env's reset options may vary without end; the
#: draws depend on the key alone, so sharing them changes no bit.
SET_CACHE_SIZE = 64
_SETS = LRUCache(SET_CACHE_SIZE)


@dataclass(frozen=True)
class ScenarioDistribution:
    """Where the draws of a scenario set come from (see the module table).

    impact_time_fraction: half-width of the impact-time offset as a fraction of the episode
    length [-]; direction_cone_deg: the cap's half-angle around the base impact direction [deg];
    clearance_jitter: half-width of the per-joint clearance factor around 1 [-].
    """

    impact_time_fraction: float = 0.08
    direction_cone_deg: float = 30.0
    clearance_jitter: float = 0.2

    def __post_init__(self):
        for name, upper in (("impact_time_fraction", 0.5), ("direction_cone_deg", 180.0), ("clearance_jitter", 1.0)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 <= value <= upper:
                raise ValueError(f"ScenarioDistribution.{name}: expected a number in [0, {upper}], got {value!r}")

    def draw(self, base: Scenario, rng: np.random.Generator, label: str) -> Scenario:
        """One draw around `base`, named `label`; ValueError naming the field if it is infeasible."""
        offset = (2.0 * rng.random() - 1.0) * self.impact_time_fraction * base.duration_s
        direction = _cap_direction(base.impact_direction, np.radians(self.direction_cone_deg), rng)
        factors = 1.0 + (2.0 * rng.random(N_JOINTS) - 1.0) * self.clearance_jitter
        seed = int(rng.integers(0, 2 ** 31 - 1))
        return base.replace(name=label, impact_time_s=base.impact_time_s + offset, impact_direction=direction,
                            clearance_mm=base.clearance_mm * factors, seed=seed)


DEFAULT_DISTRIBUTION = ScenarioDistribution()


def _cap_direction(axis, half_angle: float, rng: np.random.Generator) -> np.ndarray:
    """A unit vector uniform on the spherical cap of `half_angle` [rad] around `axis`."""
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    cos_theta = 1.0 - rng.random() * (1.0 - np.cos(half_angle))
    phi = 2.0 * np.pi * rng.random()
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(axis, helper)
    u /= np.linalg.norm(u)
    w = np.cross(axis, u)
    sin_theta = np.sqrt(max(0.0, 1.0 - cos_theta * cos_theta))
    return cos_theta * axis + sin_theta * (np.cos(phi) * u + np.sin(phi) * w)


def set_size(name: str, size: int | None = None) -> int:
    """The number of draws of set `name`: `size`, or its default."""
    check_set_name(name)
    if size is None:
        return SET_SIZES[name]
    if isinstance(size, bool) or not isinstance(size, (int, np.integer)) or size < 1:
        raise ValueError(f"set size: expected a positive integer, got {size!r}")
    return int(size)


def check_set_name(name) -> str:
    if name not in SET_SEEDS:
        raise ValueError(f"scenario_set: expected one of {SET_NAMES}, got {name!r}")
    return name


def scenario_set(base: Scenario, name: str, size: int | None = None,
                 distribution: ScenarioDistribution = DEFAULT_DISTRIBUTION,
                 ranges: dict | None = None) -> tuple[Scenario, ...]:
    """The draws of the named set around `base`: a tuple of `size` Scenarios (default size per set).

    ranges: optional {field: (lo, hi)} of `randomized` (fields of RANDOMIZABLE): each draw then
    takes those fields uniformly from their ranges, after the distribution's jitter and from the
    same generator, so the named fields span the ranges while the set stays a fixed, finite list
    (the draws' no-PID baselines are computed once and cached, where a fresh draw at every reset
    would cost one more batch of simulations each time).
    """
    size = set_size(name, size)
    if not isinstance(distribution, ScenarioDistribution):
        raise ValueError(f"distribution: expected a ScenarioDistribution, got {type(distribution).__name__}")
    if ranges is not None and not isinstance(ranges, dict):
        raise ValueError(f"ranges: expected None or a dict {{field: (lo, hi)}}, got {type(ranges).__name__}")
    key = _set_key(base, name, size, distribution, ranges)
    if key is None:  # malformed ranges: the build raises the error that names the field
        return _build_set(base, name, size, distribution, ranges)
    return _SETS.get_or_build(key, lambda: _build_set(base, name, size, distribution, ranges))


def _build_set(base: Scenario, name: str, size: int, distribution: ScenarioDistribution,
               ranges: dict | None) -> tuple[Scenario, ...]:
    """The draws of `scenario_set`, built (arguments checked there)."""
    draws = []
    for k in range(size):
        rng = np.random.default_rng([SET_SEEDS[name], k])
        label = f"{base.name}/{name}#{k}"
        try:
            draw = distribution.draw(base, rng, label)
            draws.append(randomized(draw, rng, ranges).replace(name=label) if ranges else draw)
        except ValueError as error:
            raise ValueError(f"scenario_set {name!r} draw {k} around {base.name!r} is infeasible: {error}") from None
    return tuple(draws)


def _set_key(base, name, size, distribution, ranges) -> tuple | None:
    """The cache key of a set: ranges as nested tuples of floats; None if they are malformed
    (the build then raises the error that names the field)."""
    try:
        ranges_key = (tuple((field, _bound_key(lo), _bound_key(hi)) for field, (lo, hi) in sorted(ranges.items()))
                      if ranges else None)
    except (TypeError, ValueError):
        return None
    return (base, name, size, distribution, ranges_key)


def _bound_key(bound) -> tuple:
    """A hashable form of one range bound that keeps its shape (a scalar and a 1-vector differ)."""
    values = np.asarray(bound, dtype=float)
    return values.shape, tuple(values.ravel().tolist())
