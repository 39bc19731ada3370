"""Cells of a plan, the function that runs one cell, and the executors that run many.

A cell is one (tuner, scenario, seed, budget): one tuner run, which gives a row
at each budget it reports (several for an anytime run: `plans.tuner_runs`);
`run_cell_rows` is a pure function of it (same cell, same row, apart from the wall and CPU seconds:
`storage.measures_the_machine`), which is what makes 1 vs N workers and
process pool vs Dask give the same rows. Executors are
`concurrent.futures.ProcessPoolExecutor` (default) and `dask.distributed`;
the parent process alone writes results. Workers end with the parent, on
``kill -9`` too: pool workers by `_end_with_parent`, the worker processes of
an own LocalCluster by dask's own parent pipe.
"""
from __future__ import annotations

import ctypes
import inspect
import json
import multiprocessing
import os
import platform
import signal
import subprocess
import sys
import threading
import time
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from optimizers.points import point_key

from . import plans
from .problem_adapter import UnitBoxProblem
from .storage import RunStore, cell_key, read_runs

#: how long a Dask scheduler address has to answer [s]
DASK_CONNECT_TIMEOUT_S = 3
#: times a run starts a fresh process pool for the cells a dead worker took down with it: one worker
#: that dies (killed, out of memory) breaks the whole pool, and every cell queued in it is lost
POOL_RESTARTS = 2
#: how often a pool worker checks that the process that started it is still its parent [s]
PARENT_POLL_S = 1.0
#: Linux prctl option: the signal a process gets when the thread that started it dies
_PR_SET_PDEATHSIG = 1
VERSIONED_PACKAGES = ("fj-gym", "numpy", "scipy", "numba", "gymnasium", "cma", "optuna")


@dataclass(frozen=True)
class Cell:
    """One unit of work. ``kind`` is "tuner" or "reference" (a fixed gain setting, no search, budget 0)."""

    plan: str
    kind: str
    tuner: str
    scenario: str
    seed: int
    budget: int
    settings: dict = field(default_factory=dict)
    plugins: tuple = ()  # modules to import first (extra tuners/scenarios), also on remote workers
    validation_size: int | None = None  # held-out draws that score the cell (None: the scenario's default)
    reported_budgets: tuple = ()  # budgets it gives a row at (ascending, the last = budget); () = (budget,)
    checkpoints: tuple = ()  # evaluations at which its incumbent is validated; () = plans.checkpoints(budget)

    @property
    def key(self) -> tuple:
        return cell_key(asdict(self))

    @property
    def reports(self) -> tuple:
        return tuple(self.reported_budgets) or (self.budget,)

    @property
    def marks(self) -> tuple:
        """Evaluations at which a tuner cell validates its incumbent: its checkpoints and reported budgets."""
        if self.kind != "tuner":
            return ()
        marks = tuple(self.checkpoints) or tuple(plans.checkpoints(self.budget))
        return tuple(sorted(set(marks) | set(self.reports)))

    @property
    def row_keys(self) -> list:
        """The keys of the rows this cell gives (one per reported budget)."""
        return [cell_key({**asdict(self), "budget": budget}) for budget in self.reports]


#: the row fields that say what produced a row (`provenance`, `host_cpu`), the same in every row of a cell
PROVENANCE_PREFIXES = ("version_", "git_", "host_")


@dataclass(frozen=True)
class Provenance:
    """What produced the rows: package versions and the git commit (computed once, in the parent)."""

    versions: dict
    git_commit: str | None
    git_dirty: bool | None


def host_cpu() -> str:
    """The CPU that numba compiles for here (LLVM's name, e.g. "znver4"): part of what the bits depend on.

    On another CPU another SIMD width rounds a reduction differently, and the stiff contact grows
    those last-bit differences into per-draw J differences of up to a few percent (rows of znver3
    rescored on znver5: up to 5% on single `paper` draws, 0.2% on a mean of 32, correlation 0.988).
    Recorded where a row is computed (a pool or Dask worker), not in the parent."""
    import llvmlite.binding

    return str(llvmlite.binding.get_host_cpu_name())


def provenance_fields(source: Provenance) -> dict:
    """A row's provenance fields: ``version_*``, ``git_commit``, ``git_dirty`` and ``host_cpu`` (taken here,
    in the process that computes the row)."""
    fields = {f"version_{name}": value for name, value in source.versions.items()}
    fields.update(git_commit=source.git_commit, git_dirty=source.git_dirty, host_cpu=host_cpu())
    return fields


def provenance() -> Provenance:
    from importlib import metadata

    versions = {"python": platform.python_version()}
    for package in VERSIONED_PACKAGES:
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            versions[package] = None
    root = Path(__file__).resolve().parents[2]
    commit = dirty = None
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True,
                                timeout=10, check=True).stdout.strip()
        status = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                                capture_output=True, text=True, timeout=10, check=True).stdout
        dirty = bool(status.strip())
    except (OSError, subprocess.SubprocessError):
        pass
    return Provenance(versions, commit, dirty)


# -------------------------------------------------------------------- cells
def plan_cells(plan: plans.Plan, *, tuners=None, scenarios=None, seeds=None, budgets=None,
               plugins: tuple = ()) -> list[Cell]:
    """Every cell of ``plan`` (overrides replace the plan's lists), references first, then seed by seed
    (a plan stopped part way has whole seeds).

    Reference cells are one per scenario (at the first seed): the held-out set
    does not depend on the seed, so the same score goes into every table. A plan of every
    registered tuner leaves out a tuner at a budget below its `plans.min_budget` (`plans.unlisted`).
    A tuner's budgets become runs by `plans.tuner_runs`: one anytime run for the budgets from its
    `anytime_from` on, a run of its own for each budget below.
    """
    scenarios = list(scenarios) if scenarios is not None else list(plan.scenarios)
    seeds = list(seeds) if seeds is not None else list(plan.seeds)
    named = tuners is not None
    tuners = list(tuners) if named else plan.tuner_names()
    cells = [Cell(plan.name, "reference", name, scenario, seeds[0], 0, {}, plugins, plan.validation_size)
             for scenario in scenarios for name in plan.references]
    for seed in seeds:
        for scenario in scenarios:
            for tuner in tuners:
                listed = (sorted({int(b) for b in (budgets if budgets is not None else plan.budgets_of(tuner))})
                          if named else plans.listed_budgets(plan, tuner, scenario, budgets))
                cells += [Cell(plan.name, "tuner", tuner, scenario, int(seed), run.budget,
                               dict(plan.tuner_settings.get(tuner, {})), plugins, plan.validation_size,
                               run.reported, run.checkpoints)
                          for run in plans.tuner_runs(listed, tuner, plans.scenario_dim(scenario))]
    return cells


def tuner_settings(name: str, overrides: dict) -> dict:
    """The tuner's keyword settings: its constructor defaults updated by ``overrides`` (JSON-safe)."""
    from optimizers.registry import factory as registered_factory

    settings = {}
    factory = registered_factory(name)
    if factory is not None:
        for parameter in inspect.signature(factory).parameters.values():
            if parameter.kind is parameter.KEYWORD_ONLY and parameter.default is not parameter.empty:
                settings[parameter.name] = parameter.default
    settings.update(overrides)
    return json.loads(json.dumps(settings, default=repr))


def run_cell(cell: Cell, source: Provenance) -> dict:
    """Run one cell and return its row at its own budget (`run_cell_rows` gives them all)."""
    return run_cell_rows(cell, source)[-1]


def run_cell_rows(cell: Cell, source: Provenance) -> list[dict]:
    """Run one cell and return its flat rows, one per reported budget (ascending); any exception
    becomes the ``error`` of every one of them.

    ``cpu_s`` is measured here, in the process that runs the cell (a pool or Dask worker):
    see `cpu_seconds` for what it counts. Each row of an anytime run (``anytime_run`` names the
    run's budget) costs what a run of its own would: the run's seconds until that budget's
    evaluations were spent, and its own points' share of the validation (the incumbents of the
    other reported budgets are not its work); the last row keeps the whole cell's in ``run_cpu_s``,
    ``run_wall_s`` and ``run_episodes``.
    """
    started = time.perf_counter()
    cpu_started = cpu_seconds()
    row = {"plan": cell.plan, "kind": cell.kind, "tuner": cell.tuner, "scenario": cell.scenario,
           "seed": cell.seed, "budget": cell.budget, "error": None,
           "anytime_run": cell.budget if len(cell.reports) > 1 else None}
    problem = None
    earlier, own_cost = [], None
    try:
        plans.load_plugins(cell.plugins)
        sizes = {} if cell.validation_size is None else {"validation_size": cell.validation_size}
        problem = plans.PROBLEM_FACTORIES[cell.scenario].make_problem(max(cell.budget, 1), cell.seed, **sizes)
        if not hasattr(problem, "validate"):
            raise TypeError(f"the problem of scenario {cell.scenario!r} has no validate(): no held-out score")
        if cell.kind == "reference":
            _score_reference(cell, problem, row)
        else:
            earlier, own_cost = _run_tuner(cell, problem, row, started, cpu_started)
    except Exception as exc:  # noqa: BLE001 - a failing cell is a row, the plan goes on
        row["error"] = f"{type(exc).__name__}: {exc}"
        row["traceback_tail"] = traceback.format_exc(limit=-3)[-2000:]
    finally:
        if problem is not None:
            row["episodes"] = simulated_episodes(problem)
            try:
                problem.close()
            except Exception:  # noqa: BLE001 - closing cannot undo a finished row
                pass
    row["wall_s"] = time.perf_counter() - started
    row["cpu_s"] = cpu_seconds() - cpu_started
    row.update(provenance_fields(source))
    if row["error"] is not None:  # every reported budget gets the error row: none is lost
        return [{**row, "budget": budget} for budget in cell.reports]
    per_evaluation = getattr(problem, "train_size", None)
    if earlier and own_cost is not None:
        _charge_own_share(row, own_cost, per_evaluation)
    for early in earlier:
        early["episodes"] = (None if per_evaluation is None
                             else early["evaluations"] * int(per_evaluation) + early["validation_evaluations"])
        early.update({key: row[key] for key in row if key.startswith(PROVENANCE_PREFIXES)})
    return earlier + [row]


def _charge_own_share(row: dict, own_cost: dict, per_evaluation) -> None:
    """The last row of an anytime run: the cell's totals kept as run_*, its own costs as a run of its own's."""
    row.update(run_cpu_s=row["cpu_s"], run_wall_s=row["wall_s"], run_episodes=row.get("episodes"))
    share = own_cost["share"]
    row["cpu_s"] = own_cost["search_cpu_s"] + own_cost["validate_cpu_s"] * share
    row["wall_s"] = own_cost["search_wall_s"] + row["validate_wall_s"] * share
    row["validate_wall_s"] *= share
    row["validation_evaluations"] = own_cost["points"] * row["val_n_draws"]
    row["episodes"] = (None if per_evaluation is None
                       else row["evaluations"] * int(per_evaluation) + row["validation_evaluations"])


def cpu_seconds() -> float:
    """CPU seconds, user and system, of this process and of its ended children [s].

    `time.process_time` counts every thread of the process (numba's included), so in a
    worker it holds the cell's own work and whatever else that worker runs at the same time
    (a Dask worker's own threads; other cells on a Dask worker with several threads);
    ``RUSAGE_CHILDREN`` adds the subprocesses that ended and were waited for.
    """
    seconds = time.process_time()
    try:
        import resource
    except ImportError:  # POSIX only: on Windows the children are not counted
        return seconds
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return seconds + children.ru_utime + children.ru_stime


def simulated_episodes(problem) -> int | None:
    """Episodes the problem ran: ``train_size`` per charged evaluation plus the held-out ones.

    The charged evaluations are the problem's own count (a reference row's one training-set
    score included). Not counted: cache hits (nothing runs), the no-PID run each draw's J is
    normalised by (cached per draw), and the one-by-one reruns of a batch whose call raised.
    None for a problem without ``train_size`` (episodes per evaluation unknown).
    """
    per_evaluation = getattr(problem, "train_size", None)
    if per_evaluation is None:
        return None
    charged = int(getattr(problem, "evaluations", 0))
    return charged * int(per_evaluation) + int(getattr(problem, "validation_evaluations", 0))


def _validated_fields(validation, index: int) -> dict:
    info = validation.infos[index]
    costs = np.asarray(validation.costs)[index]
    return {
        "val_cost": float(validation.mean[index]), "val_se": float(validation.se[index]),
        "val_n_draws": int(costs.size), "val_costs": costs.tolist(),
        "ripple_Nm": np.asarray(info.get("ripple_Nm")).tolist(),
        "settling_s": np.asarray(info.get("settling_s")).tolist(),
        "tracking_rms_rad": np.asarray(info.get("tracking_rms_rad")).tolist(),
        "diverged_fraction": info.get("diverged_fraction"),
        "val_integrator_failures": info.get("integrator_failures"),
    }


def _score_reference(cell: Cell, problem, row: dict) -> None:
    reference = plans.REFERENCES[cell.tuner]
    gains = reference.gains(problem.dim)
    unit = (gains - problem.bounds[:, 0]) / (problem.bounds[:, 1] - problem.bounds[:, 0])
    costs, _ = problem.evaluate(gains[None, :])  # its training-set score, for the overfitting gap
    started = time.perf_counter()
    validation = problem.validate(gains[None, :])
    row.update(tuner_settings=json.dumps({"gains": gains.tolist()}), dim=int(problem.dim), coordinates="gains",
               evaluations=0,
               failed_evaluations=0, stop="{}", train_best_cost=float(costs[0]), best_gains=gains.tolist(),
               best_gains_unit=unit.tolist(), **_validated_fields(validation, 0),
               checkpoint_evals=[], checkpoint_val_cost=[], checkpoint_val_se=[], checkpoint_train_cost=[],
               improvements=[],
               validate_wall_s=time.perf_counter() - started, evaluate_wall_s=0.0, tuner_wall_s=0.0,
               validation_evaluations=int(getattr(problem, "validation_evaluations", 0)))
    row["overfit_gap"] = row["val_cost"] - row["train_best_cost"]


def _run_tuner(cell: Cell, problem, row: dict, started: float, cpu_started: float) -> tuple[list[dict], dict]:
    """Run the tuner and fill ``row`` (its budget); return the rows of the smaller reported budgets, and
    what ``row``'s own work cost (its points, their share of the validation, the search's seconds)."""
    import optimizers

    native = cell.tuner in plans.NATIVE_COORDINATE_TUNERS
    unit_problem = UnitBoxProblem(problem, native=native, clock=cpu_seconds)
    row.update(dim=int(problem.dim), coordinates="gains" if native else "unit-box")
    tuner = optimizers.make(cell.tuner, bounds=unit_problem.bounds, seed=cell.seed, budget=cell.budget,
                            **cell.settings)
    row["tuner_settings"] = json.dumps(tuner_settings(cell.tuner, cell.settings), sort_keys=True)
    try:
        result = optimizers.minimize_problem(tuner, unit_problem)
    finally:
        # What was charged before a raise is still reported, its trace too.
        row.update(evaluations=int(problem.evaluations), evaluate_wall_s=unit_problem.evaluate_wall_s,
                   improvements=unit_problem.improvements())
    row.update(failed_evaluations=int(result.failed_evaluations), stop=json.dumps(result.stop, default=repr),
               tuner_wall_s=float(result.wall_s))
    if unit_problem.incumbent_at(unit_problem.charged) is None:
        raise RuntimeError("the tuner evaluated nothing")
    marks = list(cell.marks)
    incumbents = [unit_problem.incumbent_at(mark) for mark in marks]
    # Points the tuner reports beside its incumbent (an RL tuner's final policy) are scored alike.
    reported = {name: unit_problem.to_gains(point)[0] for name, point in sorted(tuner.reported_points().items())}
    # One validation call for the distinct points: it is not charged, but it is the slow part.
    distinct: dict[bytes, int] = {}
    points = []
    for gains in [gains for gains, _ in incumbents] + list(reported.values()):
        if distinct.setdefault(point_key(gains), len(points)) == len(points):
            points.append(gains)
    points = np.array(points)
    validate_started, validate_cpu_started = time.perf_counter(), cpu_seconds()
    validation = problem.validate(points)
    row["validate_wall_s"] = time.perf_counter() - validate_started
    validate_cpu_s = cpu_seconds() - validate_cpu_started
    final_gains, final_train_cost = incumbents[-1]
    final = distinct[point_key(final_gains)]
    row.update(**_validated_fields(validation, final), train_best_cost=float(final_train_cost),
               best_gains=final_gains.tolist(),
               best_gains_unit=((final_gains - problem.bounds[:, 0]) / (problem.bounds[:, 1] - problem.bounds[:, 0])).tolist(),
               checkpoint_evals=marks,
               checkpoint_val_cost=[float(validation.mean[distinct[point_key(g)]]) for g, _ in incumbents],
               checkpoint_val_se=[float(validation.se[distinct[point_key(g)]]) for g, _ in incumbents],
               checkpoint_train_cost=[float(c) for _, c in incumbents],
               validation_evaluations=int(getattr(problem, "validation_evaluations", 0)),
               reported_points=list(reported))
    for name, gains in reported.items():
        index = distinct[point_key(gains)]
        fields = {f"{name}_gains": gains.tolist(), f"{name}_val_cost": float(validation.mean[index]),
                  f"{name}_val_se": float(validation.se[index])}
        if not name.isidentifier() or any(key in row for key in fields):
            raise ValueError(f"{cell.tuner}.reported_points(): the name {name!r} is not an identifier or "
                             "collides with a row field")
        row.update(fields)
    row["overfit_gap"] = row["val_cost"] - row["train_best_cost"]
    share = len(points)
    own_points = {final} | {distinct[point_key(gains)] for gains in reported.values()}
    own_cost = {"points": len(own_points), "share": len(own_points) / share, "validate_cpu_s": validate_cpu_s,
                "search_cpu_s": validate_cpu_started - cpu_started, "search_wall_s": validate_started - started}
    earlier = [_earlier_row(row, budget, unit_problem, validation, distinct, marks, problem,
                            wall_s=unit_problem.wall_after(budget) - started + row["validate_wall_s"] / share,
                            cpu_s=unit_problem.cpu_after(budget) - cpu_started + validate_cpu_s / share)
               for budget in cell.reports[:-1]]
    return earlier, own_cost


def _earlier_row(row: dict, budget: int, unit_problem, validation, distinct, marks, problem, *, wall_s, cpu_s) -> dict:
    """The row of an anytime run at a reported ``budget`` below its own: the incumbent after that many
    charged evaluations, its validation, its trace and checkpoints so far. ``stop`` and
    ``failed_evaluations`` stay the whole run's."""
    gains, train_cost = unit_problem.incumbent_at(budget)
    index = distinct[point_key(gains)]
    kept = [i for i, mark in enumerate(marks) if mark <= budget]
    early = {key: value for key, value in row.items() if not key.startswith(PROVENANCE_PREFIXES)}
    for name in row.get("reported_points") or []:  # points reported at the end of the run belong to its row
        for suffix in ("_gains", "_val_cost", "_val_se"):
            early.pop(f"{name}{suffix}", None)
    early.update(budget=int(budget), evaluations=min(int(budget), unit_problem.charged),
                 **_validated_fields(validation, index), train_best_cost=float(train_cost), best_gains=gains.tolist(),
                 best_gains_unit=((gains - problem.bounds[:, 0]) / (problem.bounds[:, 1] - problem.bounds[:, 0])).tolist(),
                 checkpoint_evals=[marks[i] for i in kept],
                 checkpoint_val_cost=[row["checkpoint_val_cost"][i] for i in kept],
                 checkpoint_val_se=[row["checkpoint_val_se"][i] for i in kept],
                 checkpoint_train_cost=[row["checkpoint_train_cost"][i] for i in kept],
                 improvements=[pair for pair in row["improvements"] if pair[0] <= budget],
                 evaluate_wall_s=unit_problem.evaluate_wall_after(budget), tuner_wall_s=None,
                 validate_wall_s=row["validate_wall_s"] / len(distinct), reported_points=[],
                 wall_s=wall_s, cpu_s=cpu_s)
    early["validation_evaluations"] = early["val_n_draws"]
    early["overfit_gap"] = early["val_cost"] - early["train_best_cost"]
    return early


# ---------------------------------------------------------------- executors
@dataclass
class RunSummary:
    """What a `run_plan` call did: cell counts and wall seconds."""

    cells: int
    already_done: int
    finished: int
    errors: int
    lost: list  # (cell key, reason) of cells whose worker itself failed; a rerun redoes them
    wall_s: float


def _init_process_worker(threads: int, parent_pid: int | None = None, death_signal: bool = False) -> None:
    # Ctrl-C is the parent's to handle: it stops the workers itself (see _process_results).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if parent_pid is not None:
        _end_with_parent(parent_pid, death_signal)
    # Workers share the cores: each uses its share of numba's threads. set_num_threads masks the
    # launched pool; changing NUMBA_NUM_THREADS itself after launch makes numba refuse to reload
    # its configuration ("Cannot set NUMBA_NUM_THREADS ...") at the first compiled call.
    try:
        import numba

        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    except Exception:  # noqa: BLE001 - threads are a speed matter only
        pass


def _end_with_parent(parent_pid: int, death_signal: bool) -> None:
    """Make this pool worker end when ``parent_pid`` (the run) ends, on ``kill -9`` too.

    A worker whose parent dies would otherwise finish its cell for nobody and then wait
    on the call queue for ever (it holds that queue's write end itself, so it never sees
    end-of-file). Two guards: on Linux, when ``death_signal`` (the parent started the
    workers from its main thread), the kernel sends SIGKILL at once (prctl
    PR_SET_PDEATHSIG; it fires when the *thread* that started the process ends, so it
    is not used for workers started from another thread); everywhere, a daemon thread
    calls ``os._exit`` within PARENT_POLL_S once the parent is no longer this process's
    parent (an orphan is re-parented to init or a subreaper). The thread needs the GIL,
    so it can be late behind compiled code that holds it; the signal cannot.
    """
    if death_signal:
        _set_parent_death_signal(signal.SIGKILL)
    if os.getppid() != parent_pid:  # the parent died before the guards were in place
        os._exit(1)
    threading.Thread(target=_exit_when_orphaned, args=(parent_pid,), name="fj-bench-parent-watch",
                     daemon=True).start()


def _set_parent_death_signal(signum: int) -> bool:
    """Linux: ask for ``signum`` when the parent thread ends; False where that is not available."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(_PR_SET_PDEATHSIG, int(signum), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _exit_when_orphaned(parent_pid: int) -> None:
    while os.getppid() == parent_pid:
        time.sleep(PARENT_POLL_S)
    os._exit(1)


def _process_results(cells, source, workers):
    threads = max(1, (os.cpu_count() or 1) // workers)
    context = multiprocessing.get_context("spawn")  # no forked numba/OpenMP state
    # Workers end with this process (_end_with_parent). CPython 3.11 starts them in submit(), in this
    # thread, not in the pool's management thread (that one respawns only with max_tasks_per_child):
    # the parent-death signal, which fires when the starting thread ends, is safe from the main thread only.
    death_signal = threading.current_thread() is threading.main_thread()
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=_init_process_worker,
                               initargs=(threads, os.getpid(), death_signal))
    finished = False
    try:
        futures = {pool.submit(run_cell_rows, cell, source): cell for cell in cells}
        for future in as_completed(futures):
            yield futures[future], future
        finished = True
    finally:
        if not finished:
            # Interrupted: the running and queued cells are dropped (a rerun redoes them), not waited for.
            for process in list(getattr(pool, "_processes", {}).values()):
                process.terminate()
        pool.shutdown(wait=finished, cancel_futures=True)


def connect_dask(address: str | None, workers: int):
    """A dask.distributed Client: to ``address`` (short timeout) or to a new LocalCluster of ``workers`` processes."""
    from dask.distributed import Client, LocalCluster

    if address:
        return Client(address, timeout=f"{DASK_CONNECT_TIMEOUT_S}s")
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
    client = Client(cluster)
    client.fj_bench_own_cluster = cluster  # closed with the client
    return client


def _dask_results(cells, source, client):
    from dask.distributed import as_completed as dask_as_completed

    futures = {client.submit(run_cell_rows, cell, source, pure=False, key=f"fj-bench-{i}-{cell.tuner}-{cell.seed}"): cell
               for i, cell in enumerate(cells)}
    try:
        for future in dask_as_completed(list(futures)):
            yield futures[future], future
    finally:
        client.cancel([f for f in futures if not f.done()])


def run_plan(cells: list[Cell], out_dir, *, workers: int = 1, executor: str = "process", dask_client=None,
             progress: bool = True) -> RunSummary:
    """Run the unfinished ``cells``, appending each finished row to ``out_dir/runs.jsonl``.

    Cells whose key is already in the file are skipped (resume). A process worker that dies
    breaks its pool, and the cells that were running or queued in it are run again in a fresh
    pool (at most POOL_RESTARTS times); what is still lost then is listed in ``lost`` (a rerun
    redoes it).
    """
    from tqdm import tqdm

    from ..task.warmup import warm_up

    started = time.perf_counter()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    store = RunStore(out_dir)
    store.repair()
    done = store.finished_keys()
    todo = [cell for cell in cells if not all(key in done for key in cell.row_keys)]
    best = _best_validated(read_runs(store.path))
    source = provenance()
    summary = RunSummary(cells=len(cells), already_done=len(cells) - len(todo), finished=0, errors=0, lost=[],
                         wall_s=0.0)
    bar = tqdm(total=len(cells), initial=summary.already_done, disable=not progress, unit="cell",
               desc="fj-bench", dynamic_ncols=True)
    _show_best(bar, best)
    if todo:
        if any(plans.simulates(cell.scenario) for cell in todo):
            # Compile once here, not once per worker at the same time (workers load numba's cache).
            warm_up(announce=(lambda line: tqdm.write(line, file=sys.stderr)) if progress else None)
        client = None
        if executor == "dask":
            client = dask_client if dask_client is not None else connect_dask(None, workers)
        try:
            pending, lost = todo, []
            for restart in range(1 + (POOL_RESTARTS if executor == "process" else 0)):
                results = (_dask_results(pending, source, client) if executor == "dask"
                           else _process_results(pending, source, workers))
                lost, best = _collect(results, store, done, summary, bar, best)
                pending = [cell for cell, reason in lost if reason.startswith("BrokenProcessPool")]
                if not pending or restart == POOL_RESTARTS:
                    break
                tqdm.write(f"fj-bench: a worker died; running its {len(pending)} unfinished cells in a new pool",
                           file=sys.stderr)
            summary.lost = [(cell.key, reason) for cell, reason in lost]
            bar.update(len(lost))
        finally:
            if client is not None and dask_client is None:
                _close_dask(client)
    bar.close()
    summary.wall_s = time.perf_counter() - started
    return summary


def _collect(results, store: RunStore, done: set, summary: RunSummary, bar, best):
    """Append the rows of each finished cell of ``results`` to ``store``; return the (cell, reason)
    of the cells whose worker failed, and the best validated J so far."""
    lost = []
    try:
        for cell, future in results:
            try:
                rows = future.result()
            except Exception as exc:  # noqa: BLE001 - the worker, not the cell, failed
                lost.append((cell, f"{type(exc).__name__}: {exc}"))
                continue
            for row in rows:
                if cell_key(row) not in done:
                    store.append(row)
                if row["kind"] == "tuner" and row.get("val_cost") is not None:
                    best = row["val_cost"] if best is None else min(best, row["val_cost"])
            summary.finished += 1
            summary.errors += rows[-1]["error"] is not None
            bar.update(1)
            _show_best(bar, best)
    finally:
        results.close()
    return lost, best


def _close_dask(client) -> None:
    cluster = getattr(client, "fj_bench_own_cluster", None)
    client.close()
    if cluster is not None:
        cluster.close()


def _best_validated(rows) -> float | None:
    costs = [r["val_cost"] for r in rows if r.get("kind") == "tuner" and r.get("val_cost") is not None]
    return min(costs) if costs else None


def _show_best(bar, best) -> None:
    if best is not None:
        bar.set_postfix_str(f"best validated J {best:.4g}")
