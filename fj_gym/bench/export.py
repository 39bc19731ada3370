"""`fj-bench export`: a results folder's rows as IOHprofiler data or a Nevergrad-style CSV.

Both formats are built from ``DIR/runs.jsonl`` alone (nothing is simulated again), from the
tuner rows; the reference rows (budget 0, no search) are not runs of a tuner and are left out.

``ioh``: the data that the `ioh` package's `ioh.logger.Analyzer` writes and IOHanalyzer and
iohinspector read, made by replaying each row's ``improvements`` through that logger: one
folder per algorithm (a tuner; ``TUNER-budgetB`` when the folder holds the tuner at several
budgets), in it one IOH function per (scenario, dimension) (the function name is the
scenario; its id is ioh's own number for a wrapped problem) and one run per seed (instance
1, the seed a run attribute). The objective is the training cost, minimised; the x axis is
charged evaluations. Rows without ``improvements`` (written before rows kept them) and rows
with an ``error`` are skipped, each kind with one warning line.

``csv``: one line per tuner row in the columns of Nevergrad's benchmark CSVs
(`CSV_COLUMNS`); `CSV_FIELDS` says which row field fills which column. Nevergrad's plotting
treats every column it does not know as a descriptor to group by, so the row's other fields
(``val_se``, ``cpu_s``, ``episodes`` ...) stay in runs.jsonl.
"""
from __future__ import annotations

import csv
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

from .storage import RUNS_FILE, read_runs

EXPORT_FORMATS = ("ioh", "csv")
#: where each format goes when no --out is given, inside the results folder
DEFAULT_OUT = {"ioh": "ioh", "csv": "nevergrad.csv"}
#: Nevergrad benchmark column <- its meaning here (a row field, or a constant in quotes)
CSV_FIELDS = {
    "optimizer_name": "tuner",
    "budget": "budget (charged evaluations allowed)",
    "loss": "val_cost (validated cost of the final incumbent: mean J over the held-out draws)",
    "elapsed_budget": "evaluations (charged evaluations used)",
    "elapsed_time": "tuner_wall_s (wall of the tuner loop, validation excluded) [s]",
    "error": "the exception class of the row's error, '' for none",
    "seed": "seed",
    "name": "scenario",
    "dimension": "dim",
    "function_class": "'fj-bench'",
}
CSV_COLUMNS = tuple(CSV_FIELDS)
FUNCTION_CLASS = "fj-bench"


class ExportError(ValueError):
    """Bad input to an export (no rows, a folder in the way): the CLI prints it as one line."""


@dataclass(frozen=True)
class Export:
    """What an export wrote: ``runs`` exported, the ``out`` path and ``warnings`` (one line each)."""

    runs: int
    out: Path
    warnings: tuple


def tuner_rows(directory) -> list[dict]:
    """The tuner rows of ``directory/runs.jsonl``, sorted by (scenario, tuner, budget, seed)."""
    path = Path(directory) / RUNS_FILE
    if not path.is_file():
        raise ExportError(f"{directory}: no {RUNS_FILE} here")
    rows = [row for row in read_runs(path) if row.get("kind") == "tuner"]
    if not rows:
        raise ExportError(f"{path}: no tuner rows to export")
    return sorted(rows, key=lambda r: (r["scenario"], r["tuner"], r["budget"], r["seed"]))


def export(directory, fmt: str, out=None) -> Export:
    """Write ``directory``'s rows in format ``fmt`` ("ioh" or "csv") to ``out`` (default in ``directory``)."""
    if fmt not in EXPORT_FORMATS:
        raise ExportError(f"--format {fmt!r}: expected one of {', '.join(EXPORT_FORMATS)}")
    rows = tuner_rows(directory)
    out = Path(out) if out is not None else Path(directory) / DEFAULT_OUT[fmt]
    if fmt == "csv":
        return write_csv(rows, out)
    return write_ioh(rows, out)


# ------------------------------------------------------------------ csv
def csv_line(row: dict) -> dict:
    """One Nevergrad-style CSV line of a tuner row (see `CSV_FIELDS`)."""
    error = row.get("error")
    return {"optimizer_name": row["tuner"], "budget": row["budget"], "loss": row.get("val_cost"),
            "elapsed_budget": row.get("evaluations"), "elapsed_time": row.get("tuner_wall_s"),
            "error": "" if error is None else str(error).split(":", 1)[0], "seed": row["seed"],
            "name": row["scenario"], "dimension": row.get("dim"), "function_class": FUNCTION_CLASS}


def write_csv(rows: list[dict], out: Path) -> Export:
    """One line per row; a missing value (an error row's loss) is an empty cell."""
    if out.is_dir():
        raise ExportError(f"--out {out}: a folder; --format csv writes a file")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        with open(out, "w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=CSV_COLUMNS)
            writer.writeheader()
            writer.writerows(csv_line(row) for row in rows)
    except OSError as exc:
        raise ExportError(f"--out {out}: cannot write ({exc.strerror or exc})") from None
    return Export(runs=len(rows), out=out, warnings=())


# ------------------------------------------------------------------ ioh
def traced_rows(rows: list[dict]) -> tuple[list[dict], tuple]:
    """The rows with a trace to replay, and one warning line per kind of row left out."""
    kept, untraced, failed = [], [], []
    for row in rows:
        if row.get("error") is not None:
            failed.append(row)
        elif not row.get("improvements"):
            untraced.append(row)
        else:
            check_improvements(row)
            kept.append(row)
    warnings = []
    if untraced:
        warnings.append(f"skipped {_rows(len(untraced))} without `improvements` (written before rows kept "
                        f"their trace; rerun the plan into a fresh folder), e.g. {_cell(untraced[0])}")
    if failed:
        warnings.append(f"skipped {_rows(len(failed))} with an error, e.g. {_cell(failed[0])}")
    return kept, tuple(warnings)


def check_improvements(row: dict) -> None:
    """A trace starts at evaluation 1, rises strictly and ends within the row's evaluations."""
    marks = [pair[0] for pair in row["improvements"]]
    if marks[0] != 1 or any(b <= a for a, b in zip(marks, marks[1:])) or marks[-1] > row["evaluations"]:
        raise ExportError(f"{_cell(row)}: `improvements` is not a trace of {row['evaluations']} evaluations "
                          f"(evaluations {marks[:5]}...)")


def _rows(count: int) -> str:
    return f"{count} row" + ("" if count == 1 else "s")


def _cell(row: dict) -> str:
    return f"{row['tuner']}/{row['scenario']}/seed {row['seed']}/budget {row['budget']}"


class _Replay:
    """The objective ioh's logger watches: at the k-th call, the row's best-so-far cost after k evaluations."""

    def __init__(self):
        self.seed = 0
        self.cost = float("inf")

    def __call__(self, x) -> float:
        return self.cost

    def play(self, row: dict, problem) -> None:
        steps = {int(k): (float("inf") if cost is None else float(cost)) for k, cost in row["improvements"]}
        self.seed, self.cost = int(row["seed"]), float("inf")
        x = [0.0] * problem.meta_data.n_variables  # positions are not stored: the trace has none
        for evaluation in range(1, int(row["evaluations"]) + 1):
            self.cost = steps.get(evaluation, self.cost)
            problem(x)
        problem.reset()  # ends the run: the logger writes its last line (the run's evaluations)


def ioh_text(text: str) -> str:
    """``text`` safe inside ioh's JSON: ioh writes names and infos between quotes without escaping them."""
    return " ".join(str(text).replace('"', "'").replace("\\", "/").split())


def _import_ioh():
    try:
        import ioh
    except ImportError:
        raise ExportError("--format ioh needs the ioh package: pip install 'fj-gym[export]'") from None
    return ioh


def algorithm_names(rows: list[dict]) -> dict:
    """(tuner, budget) -> IOH algorithm name: the tuner, with ``-budgetB`` where it ran at several budgets."""
    budgets = defaultdict(set)
    for row in rows:
        budgets[row["tuner"]].add(row["budget"])
    return {(tuner, budget): tuner if len(found) == 1 else f"{tuner}-budget{budget}"
            for tuner, found in budgets.items() for budget in found}


def write_ioh(rows: list[dict], out: Path) -> Export:
    """Replay every traced row through one `ioh.logger.Analyzer` per algorithm into ``out``."""
    ioh = _import_ioh()
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise ExportError(f"--out {out}: exists and is not an empty folder (ioh would write beside it)")
    rows, warnings = traced_rows(rows)
    if not rows:
        raise ExportError("no row has a trace to export (`improvements`): " + "; ".join(warnings))
    names = algorithm_names(rows)
    groups = defaultdict(list)
    for row in rows:
        groups[(row["tuner"], row["budget"])].append(row)
    replay = _Replay()
    # ioh's bindings keep references, not copies: the triggers must outlive the loggers.
    triggers = [ioh.logger.trigger.OnImprovement(), ioh.logger.trigger.At({1})]
    for (tuner, budget), group in sorted(groups.items()):
        logger = ioh.logger.Analyzer(triggers=triggers, root=str(out), folder_name=names[(tuner, budget)],
                                     algorithm_name=names[(tuner, budget)],
                                     algorithm_info=ioh_text(group[0].get("tuner_settings") or ""),
                                     store_positions=False)
        logger.full_precision = True  # %.17g: the costs read back bit for bit
        logger.add_experiment_attribute("budget", str(budget))
        logger.add_run_attributes(replay, ["seed"])
        by_function = defaultdict(list)
        for row in group:
            by_function[(row["scenario"], int(row["dim"]))].append(row)
        for (scenario, dim), runs in sorted(by_function.items()):
            try:
                problem = ioh.wrap_problem(replay, name=scenario, dimension=dim, instance=1,
                                           optimization_type=ioh.OptimizationType.MIN, lb=0.0, ub=1.0)
            except ValueError as exc:
                raise ExportError(f"scenario {scenario!r}: ioh refuses it as a function name ({exc})") from None
            problem.attach_logger(logger)
            for row in runs:
                replay.play(row, problem)
            problem.detach_logger()
        logger.close()
    return Export(runs=len(rows), out=out, warnings=warnings)
