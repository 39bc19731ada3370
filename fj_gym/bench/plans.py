"""Registries of the bench: scenarios (problem factories), reference points and plans.

A *scenario* is a factory ``make_problem(budget, seed, validation_size=None) -> problem`` with the
scoring API of `fj_gym.TuningProblem` (``bounds``, ``dim``, ``budget``,
``evaluations``, ``evaluate``, ``validate``, ``validation_evaluations``,
``close``). A *plan* names tuners, scenarios, seeds and budgets; its cells are
their product. Tuners come from ``optimizers.registry``.

Plan times: `estimated_wall_s` from the measured cost of one charged
evaluation (the mean J over K = 8 training draws) and of one held-out draw in a
bench worker, with two workers on this 2-core machine (`fj-bench list` prints
them).
"""
from __future__ import annotations

import importlib
import os
import warnings
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..constants import PAPER_GAINS


#: evaluations at which the incumbent is validated for anytime curves (as far as the budget goes)
CHECKPOINTS = (25, 50, 100, 300, 1000)
#: environment variable: comma-separated modules imported by every process before a plan
#: runs (they register extra tuners or scenarios, on Dask workers too)
PLUGINS_ENV = "FJ_BENCH_PLUGINS"
#: tuners offered the gains box itself rather than [0, 1]^d: the paper-settings AFSA's visual (1) and
#: step (0.1) are in gains units (paper sec. 4), so the unit box would turn them into other settings
NATIVE_COORDINATE_TUNERS = frozenset({"afsa"})
#: tuners that other modules register when present; a plan lists them only if registered
OPTIONAL_TUNER_MODULES = ("optimizers.afsa_adaptive",)


#: wall of one charged evaluation of an env scenario (8 training episodes) and of one held-out draw,
#: in one of two bench workers on this 2-core machine [s]: medians of evaluate_wall_s / evaluations
#: and validate_wall_s / validation_evaluations over the rows of results/bench/quick
EVALUATION_WALL_S = 2.24
VALIDATION_DRAW_WALL_S = 0.31
#: held-out draws of an env scenario when a plan does not say (fj_gym.task.scenario_sets)
DEFAULT_VALIDATION_SIZE = 128
#: tuners an estimate counts when a plan runs "every registered tuner" (9 with ppo-tuner)
ESTIMATE_TUNERS = 9


# ---------------------------------------------------------------- scenarios
@dataclass(frozen=True)
class Scenario:
    """A named problem factory: ``make_problem(budget, seed, validation_size=None)`` returns a fresh
    problem scored on that many held-out draws (None: the scenario's default)."""

    name: str
    make_problem: Callable
    description: str


SCENARIOS: dict[str, Scenario] = {}


def register_scenario(name: str, make_problem: Callable, description: str) -> None:
    """Register ``make_problem(budget, seed, validation_size=None)`` under ``name`` (a later registration
    replaces it)."""
    SCENARIOS[name] = Scenario(name, make_problem, description)


@dataclass(frozen=True)
class _EnvProblemFactory:
    """Picklable factory of `fj_gym.TuningProblem` for one env scenario."""

    scenario: str
    per_joint: bool = False

    def __call__(self, budget: int, seed: int, validation_size: int | None = None):
        from fj_gym import TuningProblem

        return TuningProblem({"scenario": self.scenario, "per_joint": self.per_joint}, budget=budget, seed=seed,
                             validation_size=validation_size)


@dataclass(frozen=True)
class _ToyProblemFactory:
    """Picklable factory of the analytic `ToyProblem`."""

    per_joint: bool = False
    seconds_per_evaluation: float = 0.0

    def __call__(self, budget: int, seed: int, validation_size: int | None = None):
        from .toy import ToyProblem

        sizes = {} if validation_size is None else {"n_validation": validation_size}
        return ToyProblem(budget, seed, per_joint=self.per_joint, seconds_per_evaluation=self.seconds_per_evaluation,
                          **sizes)


register_scenario("paper", _EnvProblemFactory("paper"), "the paper's task, 3-D gains shared by the joints")
register_scenario("paper-per-joint", _EnvProblemFactory("paper", per_joint=True), "the paper's task, 18-D per-joint gains")
register_scenario("short", _EnvProblemFactory("short"), "a short episode of the paper's task (smoke runs)")
for _clearance in ("0", "0.1", "0.25", "0.5"):
    register_scenario(f"clearance-{_clearance}", _EnvProblemFactory(f"clearance-{_clearance}"),
                      f"the paper's task with {_clearance} mm radial clearance in every joint")
register_scenario("toy", _ToyProblemFactory(), "analytic noisy sphere on the PID box, 3-D (tests; no simulator)")
register_scenario("toy-per-joint", _ToyProblemFactory(per_joint=True), "analytic noisy sphere, 18-D (tests)")
register_scenario("toy-slow", _ToyProblemFactory(seconds_per_evaluation=0.02),
                  "the toy with 0.02 s of sleep per evaluation (overhead measurement)")


# ---------------------------------------------------------- reference points
@dataclass(frozen=True)
class ReferenceGains:
    """A fixed gain setting scored like a tuner's result: ``gains(dim)`` gives the (dim,) vector."""

    name: str
    per_axis: tuple | None  # (Kp, Ki, Kd) tiled over the joints; None = PID loop off
    description: str

    def gains(self, dim: int) -> np.ndarray:
        # Zero gains with the loop on give the no-PID trajectory (fj_gym.task.reference_points).
        if self.per_axis is None:
            return np.zeros(dim)
        return np.tile(np.asarray(self.per_axis, dtype=float), dim // len(self.per_axis))


REFERENCES: dict[str, ReferenceGains] = {
    "no-pid": ReferenceGains("no-pid", None, "adaptive backstepping alone (zero PID gains)"),
    "paper-gains": ReferenceGains("paper-gains", PAPER_GAINS, "the paper's (Kp, Ki, Kd) = (10, 23, 25) on every joint"),
}


# -------------------------------------------------------------------- plans
@dataclass(frozen=True)
class Plan:
    """Tuners x scenarios x seeds x budgets, all at equal budget per cell.

    ``tuners`` None means every registered tuner at run time (``afsa-adaptive``
    included once its module registers it). ``tuner_settings`` maps a tuner
    name to constructor settings. ``validation_size`` is the number of held-out
    draws that score every cell (None: the scenario's default, 128 for the env
    scenarios); a smaller set is a prefix of the full one, so its scores are the
    same estimator with a larger SE.
    """

    name: str
    description: str
    scenarios: tuple
    seeds: tuple
    budgets: tuple
    tuners: tuple | None = None
    tuner_settings: dict = field(default_factory=dict)
    references: tuple = tuple(REFERENCES)
    validation_size: int | None = None

    def tuner_names(self) -> list:
        return list(self.tuners) if self.tuners is not None else available_tuners()


PLANS: dict[str, Plan] = {}
DEFAULT_PLAN = "quick"


def register_plan(plan: Plan) -> Plan:
    """Add ``plan`` to the registry under its name."""
    PLANS[plan.name] = plan
    return plan


register_plan(Plan(
    "quick",
    "Every tuner on `paper`, 3 seeds, budget 10, scored on the first 32 held-out draws (relative SE ~1.7%, "
    "twice the full set's): a smoke plan that shows the harness end to end; at this budget the population "
    "tuners are still in their first sample.",
    scenarios=("paper",), seeds=tuple(range(3)), budgets=(10,), validation_size=32))
register_plan(Plan(
    "paper",
    "Every tuner on `paper`, 15 seeds, budget 25, one validated point per cell (scored on the full "
    "held-out set; within the 3-hour limit here).",
    scenarios=("paper",), seeds=tuple(range(15)), budgets=(25,)))
register_plan(Plan(
    "clearance-sweep",
    "Every tuner at 0, 0.1, 0.25 and 0.5 mm clearance, 5 seeds, budget 25.",
    scenarios=("clearance-0", "clearance-0.1", "clearance-0.25", "clearance-0.5"), seeds=tuple(range(5)),
    budgets=(25,)))
register_plan(Plan(
    "per-joint",
    "Every tuner on 18-D per-joint gains (`paper-per-joint`), 5 seeds, budget 100 (checkpoints 25, 50, 100).",
    scenarios=("paper-per-joint",), seeds=tuple(range(5)), budgets=(100,)))
register_plan(Plan(
    "budgets",
    "Every tuner on `paper` at budgets 50, 100, 300 and 1000, 5 seeds: a cluster plan (docs/bench.md).",
    scenarios=("paper",), seeds=tuple(range(5)), budgets=(50, 100, 300, 1000)))
register_plan(Plan(
    "toy",
    "AFSA and CMA-ES on the analytic `toy` scenario, 2 seeds, budget 60 (seconds; for tests).",
    scenarios=("toy",), seeds=(0, 1), budgets=(60,), tuners=("afsa", "cmaes")))


# ------------------------------------------------------------------ plugins
def load_plugins(modules=()) -> None:
    """Import the optional tuner modules, the modules named in $FJ_BENCH_PLUGINS, and ``modules``."""
    for module in OPTIONAL_TUNER_MODULES:
        try:
            importlib.import_module(module)
        except ModuleNotFoundError as exc:
            if exc.name != module:
                warnings.warn(f"{module}: {exc}", stacklevel=2)
            # not written yet: plans simply run without it
        except Exception as exc:  # noqa: BLE001 - a broken optional tuner must not stop the bench
            warnings.warn(f"{module} failed to import, its tuner is left out: {exc}", stacklevel=2)
    for module in (*plugin_modules(), *modules):
        importlib.import_module(module)


def plugin_modules() -> tuple:
    """The modules named in $FJ_BENCH_PLUGINS (comma-separated)."""
    return tuple(filter(None, (m.strip() for m in os.environ.get(PLUGINS_ENV, "").split(","))))


def available_tuners() -> list:
    """Registered tuner names, plugins included."""
    import optimizers

    load_plugins()
    return optimizers.available()


def estimated_wall_s(plan: Plan, workers: int = 2) -> float | None:
    """Wall time of ``plan`` from `EVALUATION_WALL_S` and `VALIDATION_DRAW_WALL_S` [s]; None for the
    analytic toy scenarios. Counts every checkpoint as validated (an unchanged incumbent is validated
    once, so this is an upper bound) and `ESTIMATE_TUNERS` when the plan runs every tuner."""
    if any(scenario.startswith("toy") for scenario in plan.scenarios):
        return None
    n_tuners = len(plan.tuners) if plan.tuners is not None else ESTIMATE_TUNERS
    draws = plan.validation_size or DEFAULT_VALIDATION_SIZE
    point_s = draws * VALIDATION_DRAW_WALL_S
    per_seed = sum(EVALUATION_WALL_S * budget + point_s * len(checkpoints(budget)) for budget in plan.budgets)
    total = len(plan.scenarios) * (n_tuners * len(plan.seeds) * per_seed + len(plan.references) * point_s)
    return total / workers


def checkpoints(budget: int) -> list:
    """Evaluation counts at which the incumbent is validated: the fixed checkpoints below the budget, then the budget."""
    return [c for c in CHECKPOINTS if c < budget] + [int(budget)]
