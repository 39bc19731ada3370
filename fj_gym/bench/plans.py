"""Registries of the bench: problem factories, reference gains and plans.

A *problem factory* is ``make_problem(budget, seed, validation_size=None) -> problem``, a
problem with the scoring API of `fj_gym.TuningProblem` (``bounds``, ``dim``, ``budget``,
``evaluations``, ``evaluate``, ``validate``, ``validation_evaluations``, ``close``),
registered under the name a plan's ``scenarios`` use. Every scenario of the task's
registry (`fj_gym.task.scenario.SCENARIOS`) is a factory under its own name (3-D gains
shared by the joints) and under ``<name>-per-joint`` (18-D), so a new task scenario
reaches ``fj-bench`` without an entry here; the analytic ``toy`` factories are the
bench's own. A *plan* names tuners, scenarios, seeds and budgets; its cells are their
product. Tuners come from ``optimizers.registry`` (entry points).

Budgets at which tuners work (docs/tuners.md, "Budgets"): a population tuner's default size
follows the budget (`optimizers.budget`: at most budget / 5, so its default settings complete
`MIN_GENERATIONS` = 5 generations; ``ppo-tuner`` makes its first update by budget / 4), and a
plan's cells leave out a tuner at a budget below its `min_budget`, the smallest at which its
smallest workable population does so: ``afsa`` (the paper's 50 fish, kept) from 5 × 50 = 250,
where its school has been evaluated and swims (a generation of the paper's settings costs about
5 evaluations per fish, so it completes one by about 400 and four by 1000); ``afsa-adaptive``
(2 fish, about 5 evaluations each per generation) from 50; DE (scipy's at least max(5, d)
members) from 5 max(5, d); PSO and CMA-ES (2 members) from 10; Nelder-Mead (a simplex of d + 1
points) from 5 (d + 1); ``ppo-tuner`` (a rollout of 2) from 8. `unlisted` names what a plan
leaves out, and `fj-bench list` and the report say so.

Plan times: `estimated_wall_s` from the cost of one charged evaluation (the mean J over K = 8
training draws) and of one held-out draw in a bench worker (`CostRates`), with two workers on a
2-core machine. `fj-bench list` prints them at the rates measured once (`MEASURED_RATES`, on the
CPU it names); `fj-bench list --calibrate` times this machine first (`measure_rates`), since one
CPU runs the simulator about twice as fast as another.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from optimizers.budget import MIN_GENERATIONS

from ..constants import PAPER_GAINS, SWEEP_CLEARANCES_MM
from ..task.scenario import DESCRIPTIONS, sweep_scenario_name


#: evaluations at which a single-budget plan validates the incumbent for its anytime curves (as far as
#: the budget goes); a plan of several budgets validates each run at the budgets it reports (`tuner_runs`)
CHECKPOINTS = (25, 50, 100, 200, 400, 1000)
#: environment variable: comma-separated modules imported by every process before a plan
#: runs, on Dask workers too: extra tuners (``@optimizers.register``, loaded through
#: ``optimizers.registry.load_modules``, as the entry points are) or problem factories
#: (`register_problem_factory`)
PLUGINS_ENV = "FJ_BENCH_PLUGINS"
#: tuners offered the gains box itself rather than [0, 1]^d: the paper-settings AFSA's visual (1) and
#: step (0.1) are in gains units (paper sec. 4), so the unit box would turn them into other settings
NATIVE_COORDINATE_TUNERS = frozenset({"afsa"})
#: the paper-settings AFSA's school, which the bench keeps at every budget it lists it
PAPER_AFSA_FISH = 50
#: evaluations per member and generation of the tuners whose generation is more than one point each
EVALUATIONS_PER_MEMBER = {"afsa-adaptive": 5}
#: each tuner's smallest workable population at dimension d (the budget rule's minimum)
SMALLEST_POPULATION = {
    "afsa": lambda d: PAPER_AFSA_FISH,
    "afsa-adaptive": lambda d: 2,
    "de": lambda d: max(5, d),
    "pso": lambda d: 2,
    "cmaes": lambda d: 2,
    "nelder-mead": lambda d: d + 1,
}
#: ppo-tuner: first update by budget / 4 with a rollout of at least 2 (baselines.rl.tuner.ppo_rollout)
PPO_MIN_BUDGET = 8


def min_budget(tuner: str, dim: int) -> int:
    """The smallest budget at which the bench lists ``tuner`` on a ``dim``-D problem: its smallest
    population completes MIN_GENERATIONS generations (the paper AFSA: its 50 fish can swarm;
    ppo-tuner: its first update comes by budget / 4). 1 for tuners without a population."""
    if tuner == "ppo-tuner":
        return PPO_MIN_BUDGET
    smallest = SMALLEST_POPULATION.get(tuner)
    if smallest is None:
        return 1
    return int(MIN_GENERATIONS * smallest(dim) * EVALUATIONS_PER_MEMBER.get(tuner, 1))


def anytime_from(tuner: str, dim: int) -> int | None:
    """The budget from which ``tuner``'s moves no longer depend on its budget on a ``dim``-D problem
    (`optimizers.interfaces.AskTellTuner.anytime_from`); None for a horizon tuner or one that does not say."""
    from optimizers.registry import factory

    declared = getattr(factory(tuner), "anytime_from", None)
    return declared(dim) if callable(declared) else None


@dataclass(frozen=True)
class TunerRun:
    """One tuner run of a plan: it spends ``budget`` and gives a row at each of ``reported`` (its
    incumbent after that many evaluations, validated), validating at ``checkpoints``."""

    budget: int
    reported: tuple
    checkpoints: tuple


def tuner_runs(budgets, tuner: str, dim: int) -> list:
    """The runs that answer ``budgets`` (those a plan lists ``tuner`` at) for ``tuner`` on a ``dim``-D problem.

    One budget: one run, validated at `checkpoints` (its anytime curve). Several: a budget below
    the tuner's `anytime_from` gets a run of its own (the budget sets the tuner's horizon there);
    the budgets from it on share one anytime run to the largest of them, whose incumbent at each
    is that budget's row, the same bits a run of its own would give (tests/test_bench_anytime.py).
    Each run of a several-budget plan is validated at the budgets it reports only."""
    budgets = sorted({int(b) for b in budgets})
    if len(budgets) == 1:
        return [TunerRun(budgets[0], (budgets[0],), tuple(checkpoints(budgets[0])))]
    free = anytime_from(tuner, dim)
    horizon = [b for b in budgets if free is None or b < free]
    anytime = tuple(b for b in budgets if free is not None and b >= free)
    runs = [TunerRun(b, (b,), (b,)) for b in horizon]
    return runs + ([TunerRun(anytime[-1], anytime, anytime)] if anytime else [])


def scenario_dim(scenario: str) -> int:
    """The gains' dimension of a registered problem factory (3 shared, 18 per joint)."""
    factory = PROBLEM_FACTORIES[scenario].make_problem
    return 18 if getattr(factory, "per_joint", False) else 3


def unlisted(plan: "Plan", scenarios=None, budgets=None) -> list:
    """(tuner, scenario, budget) triples a plan of every registered tuner leaves out: the budget is
    below the tuner's `min_budget`. A plan that names its tuners (or a ``--tuners`` list) gets them
    at every budget, as asked: [] for it."""
    if plan.tuners is not None:
        return []
    scenarios = plan.scenarios if scenarios is None else scenarios
    return [(tuner, scenario, int(budget)) for scenario in scenarios for tuner in plan.tuner_names()
            for budget in (plan.budgets_of(tuner) if budgets is None else budgets)
            if budget < min_budget(tuner, scenario_dim(scenario))]


def listed_budgets(plan: "Plan", tuner: str, scenario: str, budgets=None) -> list:
    """The budgets at which ``plan`` runs ``tuner`` on ``scenario`` (``budgets`` replaces the plan's):
    the plan's, or the tuner's own (`Plan.tuner_budgets`), less those `unlisted`."""
    budgets = plan.budgets_of(tuner) if budgets is None else budgets
    left_out = {b for t, s, b in unlisted(plan, [scenario], budgets) if t == tuner and s == scenario}
    return sorted({int(b) for b in budgets} - left_out)


#: wall of one charged evaluation of an env scenario (8 training episodes) and of one held-out draw,
#: in one of two bench workers on this 2-core machine [s]: the CPU seconds of the 1,000-evaluation
#: rows of results/bench/best-known (cmaes 2.52 and ngopt 2.41 per evaluation, 0.44 and 0.48 per
#: draw: evaluate_wall_s and validate_wall_s scaled by the row's cpu_s / wall_s; a worker runs on
#: one thread, so on an otherwise idle machine its wall is its CPU). The quick plan's rows give
#: 2.24 and 0.31 (32 draws a point there, where the long plans validate 128).
EVALUATION_WALL_S = 2.45
VALIDATION_DRAW_WALL_S = 0.46


@dataclass(frozen=True)
class CostRates:
    """What one bench worker spends on one charged evaluation (`evaluation_s` [s]) and on one held-out
    draw (`validation_draw_s` [s]), and where the figures come from (`source`)."""

    evaluation_s: float
    validation_draw_s: float
    source: str


MEASURED_RATES = CostRates(EVALUATION_WALL_S, VALIDATION_DRAW_WALL_S,
                           "measured on znver3 (results/bench/best-known, 1,000-evaluation rows)")
#: the scenario and the gains `measure_rates` times: the long plans' scenario, near no PID (an episode
#: that neither diverges early nor saturates; a tuner's first points cost about as much)
CALIBRATION_SCENARIO = "paper"
#: held-out draws of an env scenario when a plan does not say (fj_gym.task.scenario_sets)
DEFAULT_VALIDATION_SIZE = 128


# ------------------------------------------------------------ problem factories
@dataclass(frozen=True)
class ProblemFactory:
    """A named problem factory: ``make_problem(budget, seed, validation_size=None)`` returns a fresh
    problem scored on that many held-out draws (None: the problem's default)."""

    name: str
    make_problem: Callable
    description: str


class _ProblemRegistry(dict):
    """The factories by name; a `task:<path>` name not registered yet (in a fresh bench worker
    process) is registered on first use, from the task file it names."""

    def __missing__(self, name):
        if isinstance(name, str) and name.startswith(TASK_PREFIX):
            register_task_file(name[len(TASK_PREFIX):])
            return dict.__getitem__(self, name)
        raise KeyError(name)


PROBLEM_FACTORIES: dict[str, ProblemFactory] = _ProblemRegistry()
#: problem names of task files: `task:` and the file's path (`register_task_file`)
TASK_PREFIX = "task:"


def register_problem_factory(name: str, make_problem: Callable, description: str) -> None:
    """Register ``make_problem(budget, seed, validation_size=None)`` under ``name`` (a later registration
    replaces it)."""
    PROBLEM_FACTORIES[name] = ProblemFactory(name, make_problem, description)


@dataclass(frozen=True)
class _EnvProblemFactory:
    """Picklable factory of `fj_gym.TuningProblem` for one env scenario, or for a task file (its gains,
    box, sets and arm are the file's)."""

    scenario: str | None
    per_joint: bool = False
    task_file: str | None = None

    def __call__(self, budget: int, seed: int, validation_size: int | None = None):
        from fj_gym import TuningProblem

        env = {"task_file": self.task_file} if self.task_file else {"scenario": self.scenario,
                                                                    "per_joint": self.per_joint}
        return TuningProblem(env, budget=budget, seed=seed, validation_size=validation_size)


def register_task_file(path) -> str:
    """Register the task file's problem as `task:<path>` and return that name; ValueError (one line
    naming the file and the key) for a bad file. The path is relative to the working directory
    when the file lies under it (`fj_gym/tasks/ur5.toml`), so rows keyed by it stay the same in
    another checkout; absolute otherwise. Pool workers share the parent's working directory."""
    from ..task.task_file import load_task

    task = load_task(path)
    absolute = Path(task.path).resolve()
    try:
        shown = absolute.relative_to(Path.cwd().resolve()).as_posix()
    except ValueError:
        shown = str(absolute)
    name = TASK_PREFIX + shown
    gains = f"{18 if task.per_joint else 3}-D gains"
    register_problem_factory(name, _EnvProblemFactory(None, task.per_joint, task.path),
                             f"the task file {task.path} ({task.scenario.arm_source.label()}); {gains}")
    return name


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


for _name, _description in DESCRIPTIONS.items():
    register_problem_factory(_name, _EnvProblemFactory(_name), f"{_description}; 3-D gains shared by the joints")
    register_problem_factory(f"{_name}-per-joint", _EnvProblemFactory(_name, per_joint=True),
                             f"{_description}; 18-D per-joint gains")
def simulates(scenario: str) -> bool:
    """Whether the problems of this factory run the simulator (all but the analytic toys)."""
    factory = PROBLEM_FACTORIES.get(scenario)
    return factory is None or not isinstance(factory.make_problem, _ToyProblemFactory)


register_problem_factory("toy", _ToyProblemFactory(),
                         "analytic noisy sphere on the PID box, 3-D (tests; no simulator)")
register_problem_factory("toy-per-joint", _ToyProblemFactory(per_joint=True), "analytic noisy sphere, 18-D (tests)")
register_problem_factory("toy-slow", _ToyProblemFactory(seconds_per_evaluation=0.02),
                         "the toy with 0.02 s of sleep per evaluation (overhead measurement)")


# ---------------------------------------------------------- reference gains
@dataclass(frozen=True)
class ReferenceGains:
    """A fixed gain setting scored like a tuner's result: ``gains(dim)`` gives the (dim,) vector.

    Not a tuner: it costs no search, and every table lists it beside the tuners so each number
    has the two obvious anchors. ``no-pid`` is the run the cost J is normalised by (SPEC §4),
    so its J is the untuned baseline."""

    name: str
    per_axis: tuple | None  # (Kp, Ki, Kd) tiled over the joints; None = PID loop off
    description: str

    def gains(self, dim: int) -> np.ndarray:
        # Zero gains with the loop on give the no-PID trajectory (u_PID = 0).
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

    ``tuners`` None means every registered tuner at run time (the entry points and the
    plugins). ``tuner_settings`` maps a tuner
    name to constructor settings; ``tuner_budgets`` a tuner name to the budgets it runs at instead
    of ``budgets`` (the paper-settings AFSA, which swims from 250 only). ``validation_size`` is the number of held-out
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
    tuner_budgets: dict = field(default_factory=dict)

    def tuner_names(self) -> list:
        return list(self.tuners) if self.tuners is not None else available_tuners()

    def budgets_of(self, tuner: str) -> tuple:
        """The budgets the plan runs ``tuner`` at, before `unlisted` leaves any out."""
        return tuple(self.tuner_budgets.get(tuner, self.budgets))


PLANS: dict[str, Plan] = {}
DEFAULT_PLAN = "quick"


def register_plan(plan: Plan) -> Plan:
    """Add ``plan`` to the registry under its name."""
    PLANS[plan.name] = plan
    return plan


register_plan(Plan(
    "quick",
    "Every tuner on `paper`, 3 seeds, budget 10, scored on the first 32 held-out draws (relative SE ~1.7%, "
    "twice the full set's): a smoke plan that shows the harness end to end; the tuners that cannot complete "
    "5 generations at budget 10 (min_budget: afsa, afsa-adaptive, de, nelder-mead) are left out.",
    scenarios=("paper",), seeds=tuple(range(3)), budgets=(10,), validation_size=32))
register_plan(Plan(
    "paper",
    "Every tuner on `paper`, 15 seeds, budgets 25, 50, 100 and 200 (the paper-settings `afsa`, which swims "
    "from 250, at 400), scored on the full held-out set: one anytime run per tuner and seed for the budgets "
    "from its `anytime_from` on, a run of its own below.",
    scenarios=("paper",), seeds=tuple(range(15)), budgets=(25, 50, 100, 200),
    tuner_budgets={"afsa": (2 * 200,)}))
register_plan(Plan(
    "clearance-sweep",
    f"Every tuner at {', '.join(f'{c:g}' for c in SWEEP_CLEARANCES_MM[:-1])} and {SWEEP_CLEARANCES_MM[-1]:g} mm "
    "clearance, 5 seeds, budget 25.",
    scenarios=tuple(sweep_scenario_name(c) for c in SWEEP_CLEARANCES_MM), seeds=tuple(range(5)), budgets=(25,)))
register_plan(Plan(
    "per-joint",
    "Every tuner on 18-D per-joint gains (`paper-per-joint`), 10 seeds, budgets 25, 50, 100 and 200 "
    "(as in `paper`: anytime runs where the tuner allows).",
    scenarios=("paper-per-joint",), seeds=tuple(range(10)), budgets=(25, 50, 100, 200)))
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
    """Import the modules named in $FJ_BENCH_PLUGINS, and ``modules``, through the tuner registry."""
    from optimizers import registry

    registry.load_modules((*plugin_modules(), *modules))


def plugin_modules() -> tuple:
    """The modules named in $FJ_BENCH_PLUGINS (comma-separated)."""
    return tuple(filter(None, (m.strip() for m in os.environ.get(PLUGINS_ENV, "").split(","))))


def available_tuners() -> list:
    """Registered tuner names, plugins included, less those whose optional packages are missing
    (`skipped_tuners`): a plan of "every tuner" runs what this install can run."""
    import optimizers

    skipped = skipped_tuners()
    return [name for name in optimizers.available() if name not in skipped]


def skipped_tuners() -> dict:
    """Registered tuners a plan of "every tuner" leaves out here → the modules they miss."""
    import optimizers

    load_plugins()
    missing = {name: optimizers.registry.missing_packages(name) for name in optimizers.available()}
    return {name: modules for name, modules in missing.items() if modules}


def measure_rates(evaluations: int = 2, draws: int = 8, scenario: str = CALIBRATION_SCENARIO,
                  where: str = "here") -> CostRates:
    """This machine's `CostRates`: ``evaluations`` charged evaluations and one validation of ``draws``
    held-out draws of ``scenario``, timed in this process's CPU seconds at points near no PID (a bench
    worker runs on one thread, so on an otherwise idle machine its wall is its CPU, and a busy machine
    does not inflate the figures), after one untimed evaluation and validation have loaded the compiled
    code and simulated the draws' no-PID baselines (a bench cell pays those once too). About 20 CPU
    seconds once compiled. ``where`` names the machine in the rates' `source`."""
    if evaluations < 1 or draws < 1:
        raise ValueError(f"evaluations, draws: expected >= 1, got {evaluations}, {draws}")
    problem = PROBLEM_FACTORIES[scenario].make_problem(evaluations + 1, 0, validation_size=draws)
    try:
        low, high = problem.bounds[:, 0], problem.bounds[:, 1]
        # distinct points (the problem answers a repeated one from its cache), each within 1e-3 of no PID
        offsets = 1e-4 * np.arange(evaluations + 3)[:, None] * np.ones(problem.dim)
        points = np.clip(offsets, low, high)
        problem.evaluate(points[:1])
        problem.validate(points[1])
        started = time.process_time()
        problem.evaluate(points[2:2 + evaluations])
        evaluation_s = (time.process_time() - started) / evaluations
        started = time.process_time()
        problem.validate(points[2 + evaluations])
        validation_draw_s = (time.process_time() - started) / draws
    finally:
        problem.close()
    return CostRates(evaluation_s, validation_draw_s,
                     f"measured {where} (`{scenario}`, {evaluations} evaluations and {draws} draws)")


def estimated_wall_s(plan: Plan, workers: int = 2, rates: CostRates = MEASURED_RATES) -> float | None:
    """Wall time of ``plan`` at ``rates`` [s] with ``workers`` cells at a time; None for the
    analytic toy scenarios. Counts every checkpoint as validated (an unchanged incumbent is validated
    once, so this is an upper bound on that part), one more point per run of a tuner that reports
    points beside its incumbent (`reports_points`), and every registered tuner when the plan names
    none. Not counted: a tuner's own arithmetic between evaluations (BO's model fits)."""
    if any(scenario.startswith("toy") for scenario in plan.scenarios):
        return None
    draws = plan.validation_size or DEFAULT_VALIDATION_SIZE
    point_s = draws * rates.validation_draw_s
    total = 0.0
    for scenario in plan.scenarios:
        for tuner in plan.tuner_names():
            for run in tuner_runs(listed_budgets(plan, tuner, scenario), tuner, scenario_dim(scenario)):
                points = len(run.checkpoints) + reports_points(tuner)
                total += len(plan.seeds) * (rates.evaluation_s * run.budget + point_s * points)
        total += len(plan.references) * point_s
    return total / workers


def reports_points(tuner: str) -> bool:
    """Whether ``tuner`` reports points beside its incumbent (`AskTellTuner.reported_points`), each
    validated with it."""
    from optimizers.interfaces import AskTellTuner
    from optimizers.registry import factory

    registered = factory(tuner)
    own = getattr(registered, "reported_points", AskTellTuner.reported_points)
    return isinstance(registered, type) and own is not AskTellTuner.reported_points


def checkpoints(budget: int) -> list:
    """Evaluation counts at which the incumbent is validated: the fixed checkpoints below the budget, then the budget."""
    return [c for c in CHECKPOINTS if c < budget] + [int(budget)]
