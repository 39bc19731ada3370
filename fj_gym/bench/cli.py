"""`fj-bench`: list, run and report benchmark plans (SPEC §7).

    fj-bench                     # = fj-bench run quick, then its summary table
    fj-bench list
    fj-bench run [PLAN] [--seeds N] [--budget N] [--tuners a,b] [--scenarios a,b] [--workers N]
                 [--out DIR] [--executor {process,dask}] [--dask-scheduler ADDRESS]
    fj-bench report DIR
    fj-bench export DIR --format {ioh,csv} [--out OUT]
    fj-bench paper [--out results/paper] [--gains Kp,Ki,Kd] [--afsa-budget N] [--afsa-tries N] [--quick]
                   [--pid-form {scaled,raw}] [--pid-reference {demand,pre}]
                   [--afsa-objective {single,train}] [--heldout-draws N]

Bad input gets one line on stderr and exit status 2, never a traceback.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

from . import plans

# What a plan of "every tuner" says about the tuners this install lacks.
STRONG_HINT = "pip install 'fj-gym[strong]'"

EXIT_USAGE = 2


class UsageError(Exception):
    """Bad command-line input: printed as one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line instead of argparse's usage block
        raise UsageError(message)


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="fj-bench", description="Equal-budget tuner benchmark on held-out scenarios.")
    commands = parser.add_subparsers(dest="command", parser_class=_Parser)
    listing = commands.add_parser("list", help="registered tuners, scenarios and plans")
    listing.add_argument("--calibrate", action="store_true",
                         help="time this machine first (about 20 CPU s once compiled) and estimate plan times from it")
    run = commands.add_parser("run", help="run a plan (resumes a partial runs.jsonl in --out)")
    run.add_argument("plan", nargs="?", default=plans.DEFAULT_PLAN, help=f"plan name (default {plans.DEFAULT_PLAN})")
    run.add_argument("--seeds", type=int, help="number of seeds 0..N-1 (replaces the plan's)")
    run.add_argument("--budget", type=int, help="charged evaluations per cell (replaces the plan's budgets)")
    run.add_argument("--tuners", help="comma-separated tuner names (replaces the plan's)")
    run.add_argument("--scenarios", help="comma-separated scenario names (replaces the plan's)")
    run.add_argument("--task-file", metavar="TASK.toml", help="a task file (docs/task-file.md): its problem replaces "
                     "the plan's scenarios (or joins --scenarios), named task:<its path> (relative to the "
                     "working directory when under it)")
    run.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1), help="parallel cells")
    run.add_argument("--out", help="result folder (default ./fj-bench-results/PLAN; a rerun resumes it)")
    run.add_argument("--executor", choices=("process", "dask"), default="process")
    run.add_argument("--dask-scheduler", metavar="ADDRESS", help="e.g. tcp://host:8786; default a LocalCluster")
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    run.add_argument("--no-report", action="store_true", help="do not write the report at the end")
    report = commands.add_parser("report", help="rebuild summary.md/.csv and plots from DIR/runs.jsonl")
    report.add_argument("directory", metavar="DIR")
    report.add_argument("--best-known", metavar="LONG_DIR", default=None,
                        help="folder of a documented long run: its lowest validated J per scenario is the best known "
                             "J of the targets (25/50/75/90%% of the gap from untuned)")
    _add_export_parser(commands)
    paper = commands.add_parser("paper", help="this model beside the paper's figures and tables (results/paper/)")
    paper.add_argument("--out", default=str(Path("results") / "paper"), help="output folder (default results/paper)")
    paper.add_argument("--gains", help="tuned Kp,Ki,Kd (default: the 'best (refined)' row of "
                                       "results/problem_study.md, else 10,23,25)")
    paper.add_argument("--afsa-budget", type=int, help="evaluations of each long run: AFSA (paper settings) and CMA-ES "
                                                      "in both forms (default 1200; 12 with --quick; the paper's 5000 "
                                                      "resumes from results/paper/long/ when killed)")
    paper.add_argument("--afsa-objective", help="the long runs' objective: single (default, the paper's procedure: one "
                                                "episode per candidate) or train (mean over the 8 training draws)")
    paper.add_argument("--heldout-draws", type=int, help="held-out draws per panel cell (default 32; 2 with --quick)")
    paper.add_argument("--afsa-tries", type=int, help="prey tries of the Fig 7 AFSA (default 3; the paper gives none)")
    paper.add_argument("--quick", action="store_true", help="the 1-s `short` task and a tiny AFSA budget (tests)")
    paper.add_argument("--pid-form", help="the controller's PID form: scaled (default) or raw (the paper's "
                                          "κ(Kp e + Ki Σe + Kd Δe))")
    paper.add_argument("--pid-reference", help="the PID's torque error: demand (default, τ_d − τ_s) or pre "
                                               "(the paper's τ_pre − τ_s)")
    return parser


def _add_export_parser(commands) -> None:
    from .export import DEFAULT_OUT, EXPORT_FORMATS

    export = commands.add_parser("export", help="DIR/runs.jsonl as IOHprofiler data or a Nevergrad-style CSV")
    export.add_argument("directory", metavar="DIR")
    export.add_argument("--format", required=True, choices=EXPORT_FORMATS, dest="export_format",
                        help="ioh: IOHprofiler data (IOHanalyzer, iohinspector); csv: one line per run")
    export.add_argument("--out", help="output folder (ioh) or file (csv); default DIR/"
                                      + " or DIR/".join(DEFAULT_OUT[f] for f in EXPORT_FORMATS))


def _names(text: str, known, what: str) -> list:
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise UsageError(f"--{what}: no names given")
    unknown = [n for n in names if n not in known]
    if unknown:
        raise UsageError(f"unknown {what[:-1]} {unknown[0]!r}; known: {', '.join(sorted(known))}")
    return names


def _positive(value, option: str):
    if value is not None and value <= 0:
        raise UsageError(f"{option} must be a positive integer, got {value}")
    return value


def _writable_folder(path: Path) -> Path:
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".fj-bench-probe-"):
            pass
    except OSError as exc:
        raise UsageError(f"--out {path}: not a writable folder ({exc.strerror or exc})") from None
    return path


def _dask_client(args):
    try:
        import dask.distributed  # noqa: F401
    except ImportError:
        raise UsageError("--executor dask needs dask.distributed: pip install 'fj-gym[dask]'") from None
    from .runner import DASK_CONNECT_TIMEOUT_S, connect_dask

    try:
        return connect_dask(args.dask_scheduler, args.workers)
    except Exception as exc:  # noqa: BLE001 - any failure to reach the scheduler is bad input
        if args.dask_scheduler:
            raise UsageError(f"--dask-scheduler {args.dask_scheduler}: no answer within "
                             f"{DASK_CONNECT_TIMEOUT_S} s ({type(exc).__name__})") from None
        raise


def command_list(calibrate: bool = False) -> int:
    from .runner import host_cpu

    rates = plans.MEASURED_RATES
    if calibrate:
        print("timing this machine on `paper` (a first run compiles the simulator: minutes)...", flush=True)
        rates = plans.measure_rates(where=f"on this {host_cpu()}")
    tuners = plans.available_tuners()
    print("tuners:    " + ", ".join(tuners))
    for name, modules in plans.skipped_tuners().items():
        print(f"  (not installed: {name} needs {', '.join(modules)}; {STRONG_HINT})")
    print("references: " + ", ".join(f"{r.name} ({r.description})" for r in plans.REFERENCES.values()))
    print("scenarios:")
    for factory in plans.PROBLEM_FACTORIES.values():
        print(f"  {factory.name:24s} {factory.description}")
    print(f"plans (times at {rates.evaluation_s:.2f} s an evaluation and {rates.validation_draw_s:.2f} s a held-out "
          f"draw, {rates.source}{'' if calibrate else '; --calibrate times this machine'}):")
    for plan in plans.PLANS.values():
        default = " (default)" if plan.name == plans.DEFAULT_PLAN else ""
        estimate = plans.estimated_wall_s(plan, rates=rates)
        took = ("" if estimate is None else f" [about {estimate / 60:.0f} min" if estimate < 3600
                else f" [about {estimate / 3600:.1f} h")
        took += " with 2 workers on 2 cores]" if took else ""
        print(f"  {plan.name}{default}: {plan.description}{took}")
        left_out = plans.unlisted(plan)
        if left_out:
            print("    not listed (budget below its plans.min_budget): "
                  + ", ".join(f"{tuner} at {budget} on {scenario}" for tuner, scenario, budget in left_out))
    return 0


def command_line(words, options) -> str:
    """``words``, then "FLAG VALUE" for each (flag, value) pair that has a value (True: the flag alone)."""
    parts = list(words)
    for flag, value in options:
        if value is True:
            parts.append(flag)
        elif value:
            parts.append(f"{flag} {value}")
    return " ".join(parts)


def run_command(plan_name: str, args, out: Path) -> str:
    """The `fj-bench run` line that gives these rows: the plan and every option that changes the cells."""
    return command_line(["fj-bench run", plan_name], [
        ("--tuners", args.tuners), ("--scenarios", args.scenarios), ("--task-file", args.task_file),
        ("--seeds", args.seeds), ("--budget", args.budget), ("--out", out.as_posix())])


def command_run(args) -> int:
    from . import runner

    if args.plan not in plans.PLANS:
        raise UsageError(f"unknown plan {args.plan!r}; known: {', '.join(plans.PLANS)}")
    plan = plans.PLANS[args.plan]
    _positive(args.seeds, "--seeds")
    _positive(args.budget, "--budget")
    _positive(args.workers, "--workers")
    if args.dask_scheduler and args.executor != "dask":
        raise UsageError("--dask-scheduler needs --executor dask")
    scenarios = _names(args.scenarios, plans.PROBLEM_FACTORIES, "scenarios") if args.scenarios else None
    if args.task_file is not None:
        try:
            scenarios = (scenarios or []) + [plans.register_task_file(args.task_file)]
        except ValueError as error:
            raise UsageError(f"--task-file: {error}") from None
    out = _writable_folder(Path(args.out) if args.out else Path("fj-bench-results") / plan.name)
    known_tuners = plans.available_tuners()  # imports every tuner library: after the cheap checks
    skipped = plans.skipped_tuners()
    tuners = _names(args.tuners, [*known_tuners, *skipped], "tuners") if args.tuners else None
    for name in tuners or ():
        if name in skipped:
            raise UsageError(f"--tuners: {name} needs {', '.join(skipped[name])}; {STRONG_HINT}")
    if tuners is None and plan.tuners is None and skipped:
        print(f"fj-bench: not running {', '.join(skipped)} (not installed; {STRONG_HINT})", file=sys.stderr)
    if tuners is None:
        missing = [n for n in plan.tuner_names() if n not in known_tuners]
        if missing:
            raise UsageError(f"plan {plan.name!r} names unregistered tuner {missing[0]!r}")
    cells = runner.plan_cells(plan, tuners=tuners, scenarios=scenarios,
                              seeds=range(args.seeds) if args.seeds else None,
                              budgets=[args.budget] if args.budget else None,
                              plugins=plans.plugin_modules())
    from .storage import record_command

    record_command(out, run_command(plan.name, args, out))
    client = _dask_client(args) if args.executor == "dask" else None
    try:
        summary = runner.run_plan(cells, out, workers=args.workers, executor=args.executor, dask_client=client,
                                  progress=not args.no_progress)
    finally:
        if client is not None:
            runner._close_dask(client)
    print(f"fj-bench: {summary.finished} cells run, {summary.already_done} already in {out / 'runs.jsonl'}, "
          f"{summary.errors} with errors, {len(summary.lost)} lost, {summary.wall_s:.1f} s", file=sys.stderr)
    for key, reason in summary.lost:
        print(f"fj-bench: cell {key} lost ({reason}); rerun the same command to redo it", file=sys.stderr)
    if not args.no_report:
        from .report import build_report

        build_report(out)
        print((out / "summary.md").read_text())
    return 1 if summary.lost else 0


def command_report(args) -> int:
    from .report import build_report
    from .storage import RUNS_FILE

    directory = Path(args.directory)
    if not (directory / RUNS_FILE).is_file():
        raise UsageError(f"{directory}: no {RUNS_FILE} here")
    if args.best_known is not None and not (Path(args.best_known) / RUNS_FILE).is_file():
        raise UsageError(f"--best-known: {args.best_known}: no {RUNS_FILE} here")
    try:
        build_report(directory, best_known=args.best_known)
    except FileNotFoundError as exc:
        raise UsageError(str(exc)) from None
    diagrams = sorted(path.name for path in directory.glob("cd_*.png"))
    print(f"fj-bench: wrote summary.md, summary.csv, convergence.png, ecdf.png, gains.png"
          f"{', ' + ', '.join(diagrams) if diagrams else ''} in {directory}")
    return 0


def command_export(args) -> int:
    from .export import ExportError, export

    directory = Path(args.directory)
    if not directory.is_dir():
        raise UsageError(f"DIR {directory}: not a folder")
    try:
        result = export(directory, args.export_format, args.out)
    except ExportError as exc:
        raise UsageError(str(exc)) from None
    for line in result.warnings:
        print(f"fj-bench export: warning: {line}", file=sys.stderr)
    print(f"fj-bench: wrote {result.runs} runs as {args.export_format} to {result.out}")
    return 0


def _choice(value, option: str, allowed):
    if value is not None and value not in allowed:
        raise UsageError(f"{option} {value!r}: expected one of {', '.join(allowed)}")
    return value


def command_paper(args) -> int:
    from ..control.backstepping import PID_FORMS, PID_REFERENCES
    from . import paper
    from .paper_long import OBJECTIVES

    _positive(args.afsa_budget, "--afsa-budget")
    _positive(args.afsa_tries, "--afsa-tries")
    _positive(args.heldout_draws, "--heldout-draws")
    _choice(args.afsa_objective, "--afsa-objective", OBJECTIVES)
    _choice(args.pid_form, "--pid-form", PID_FORMS)
    _choice(args.pid_reference, "--pid-reference", PID_REFERENCES)
    controller = paper.controller_form(args.pid_form, args.pid_reference)
    if args.gains is not None:
        try:
            gains, source = paper.parse_gains(args.gains), "--gains"
        except ValueError as exc:
            raise UsageError(str(exc)) from None
    else:
        gains, source = paper.default_gains(controller=controller)
    out = _writable_folder(Path(args.out))
    command = command_line(["fj-bench paper"], [
        ("--out", args.out if args.out != str(Path("results") / "paper") else None), ("--gains", args.gains),
        ("--afsa-budget", args.afsa_budget), ("--afsa-tries", args.afsa_tries), ("--quick", args.quick),
        ("--pid-form", args.pid_form), ("--pid-reference", args.pid_reference),
        ("--afsa-objective", args.afsa_objective), ("--heldout-draws", args.heldout_draws)])
    log = lambda text: print(text, file=sys.stderr)  # noqa: E731 - progress on stderr, the file list on stdout
    log(f"fj-bench paper: tuned gains {gains} from {source}; PID form {controller.pid_form!r}, "
        f"reference {controller.pid_reference!r}")
    files = paper.build_paper_report(out, gains, source, quick=args.quick, afsa_budget=args.afsa_budget,
                                     afsa_tries=args.afsa_tries or paper.DEFAULT_AFSA_TRIES, command=command, log=log,
                                     pid_form=controller.pid_form, pid_reference=controller.pid_reference,
                                     afsa_objective=args.afsa_objective or OBJECTIVES[0], heldout_draws=args.heldout_draws)
    for path in files:
        print(path)
    return 0


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0].startswith("-") and argv[0] not in ("-h", "--help"):
        argv = ["run", *argv]  # bare `fj-bench` runs the default plan
    try:
        args = _parser().parse_args(argv)
        if args.command == "list":
            return command_list(args.calibrate)
        if args.command == "report":
            return command_report(args)
        if args.command == "paper":
            return command_paper(args)
        if args.command == "export":
            return command_export(args)
        return command_run(args)
    except UsageError as exc:
        print(f"fj-bench: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("fj-bench: interrupted; finished cells are kept, rerun to resume", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
