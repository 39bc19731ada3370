"""Traces, cost fields and `fj-bench export` on rows of the analytic toy (no simulator; seconds)."""
from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from fj_gym.bench import plans, runner
from fj_gym.bench.cli import EXIT_USAGE, main
from fj_gym.bench.export import CSV_COLUMNS
from fj_gym.bench.problem_adapter import UnitBoxProblem
from fj_gym.bench.storage import RUNS_FILE, RunStore, read_runs
from optimizers.problem import FunctionProblem

PLUGIN = "fj_gym.bench.testing"  # the `raising` tuner: an error row
TOY_TRAIN_DRAWS = 4  # ToyProblem's default n_train
SEEDS = (0, 1, 2)


def _cells() -> list:
    """References, cmaes at one budget, random at two (two IOH algorithms), one raising cell."""
    cells = [runner.Cell("export", "reference", name, scenario, 0, 0)
             for scenario in ("toy", "toy-per-joint") for name in plans.REFERENCES]
    cells += [runner.Cell("export", "tuner", tuner, scenario, seed, budget)
              for scenario in ("toy", "toy-per-joint") for tuner, budget in (("cmaes", 30), ("random", 20),
                                                                            ("random", 30))
              for seed in SEEDS]
    cells.append(runner.Cell("export", "tuner", "raising", "toy", 0, 20, plugins=(PLUGIN,)))
    return cells


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """A results folder of toy rows, run in this process (cheap), plus one row of an older run."""
    folder = tmp_path_factory.mktemp("results")
    store, source = RunStore(folder), runner.provenance()
    for cell in _cells():
        store.append(runner.run_cell(cell, source))
    old = runner.run_cell(runner.Cell("export", "tuner", "pso", "toy", 0, 20), source)
    for name in ("improvements", "episodes", "cpu_s"):  # as a row written before these fields
        del old[name]
    store.append(old)
    return folder


def _rows(folder, kind="tuner"):
    return [r for r in read_runs(folder / RUNS_FILE) if r["kind"] == kind]


def _best_after(improvements, evaluations: int) -> float:
    """The step function's value after ``evaluations`` evaluations."""
    return [cost for mark, cost in improvements if mark <= evaluations][-1]


def test_improvements_are_the_best_so_far_at_charged_evaluations():
    costs = iter([5.0, 7.0, 3.0, 4.0, 1.0])
    problem = FunctionProblem(lambda X: np.array([next(costs) for _ in X]), [[0.0, 10.0]], budget=10)
    adapter = UnitBoxProblem(problem, native=True)
    assert adapter.improvements() == []
    for point in ([1.0], [2.0], [3.0], [3.0], [4.0], [5.0]):  # the repeat of 3.0 is a free cache hit
        adapter.evaluate(np.array([point]))
    assert adapter.improvements() == [[1, 5.0], [3, 3.0], [5, 1.0]]


def test_a_failed_first_evaluation_starts_the_trace_at_inf_and_exports(tmp_path):
    def objective(X):
        if X[0, 0] == 1.0:
            raise RuntimeError("diverged")
        return X[:, 0].copy()

    adapter = UnitBoxProblem(FunctionProblem(objective, [[0.0, 10.0]], budget=5), native=True)
    for point in ([1.0], [5.0], [2.0]):
        adapter.evaluate(np.array([point]))
    assert adapter.improvements() == [[1, math.inf], [2, 5.0], [3, 2.0]]
    pytest.importorskip("ioh")
    iohinspector = pytest.importorskip("iohinspector")
    row = {"plan": "t", "kind": "tuner", "tuner": "random", "scenario": "toy", "seed": 4, "budget": 5, "dim": 1,
           "evaluations": 4, "error": None, "improvements": adapter.improvements()}
    RunStore(tmp_path).append(row)  # +inf is stored as null
    assert read_runs(tmp_path / RUNS_FILE)[0]["improvements"][0] == [1, None]
    assert main(["export", str(tmp_path), "--format", "ioh"]) == 0
    manager = iohinspector.DataManager()
    manager.add_folder(str(tmp_path / "ioh"))
    assert manager.overview["evals"].to_list() == [4] and manager.overview["best_y"].to_list() == [2.0]
    trace = manager.load(monotonic=True)
    assert [[int(e), y] for e, y in zip(trace["evaluations"], trace["raw_y"])] == [[2, 5.0], [3, 2.0]]


def test_rows_keep_trace_episodes_and_cpu_seconds(results):
    rows = [r for r in _rows(results) if "improvements" in r and r["error"] is None]
    assert len(rows) == 2 * 3 * len(SEEDS)
    for row in rows:
        trace = row["improvements"]
        marks, costs = [m for m, _ in trace], [c for _, c in trace]
        assert marks[0] == 1 and marks == sorted(set(marks)) and marks[-1] <= row["evaluations"]
        assert all(b < a for a, b in zip(costs, costs[1:]))
        assert costs[-1] == row["train_best_cost"]
        for mark, train_cost in zip(row["checkpoint_evals"], row["checkpoint_train_cost"]):
            assert _best_after(trace, mark) == train_cost
        assert row["episodes"] == row["evaluations"] * TOY_TRAIN_DRAWS + row["validation_evaluations"]
        assert isinstance(row["cpu_s"], float) and row["cpu_s"] > 0.0
    for row in _rows(results, "reference"):
        assert row["improvements"] == []
        assert row["episodes"] == TOY_TRAIN_DRAWS + row["validation_evaluations"]  # its one training score
    failed = [r for r in _rows(results) if r["error"] is not None]
    assert [r["tuner"] for r in failed] == ["raising"]
    assert failed[0]["improvements"][-1][0] <= failed[0]["evaluations"] == 5  # charged before the raise


def test_ioh_export_reads_back_in_iohinspector(results, tmp_path, capsys):
    pytest.importorskip("ioh")
    iohinspector = pytest.importorskip("iohinspector")
    out = tmp_path / "ioh"
    assert main(["export", str(results), "--format", "ioh", "--out", str(out)]) == 0
    warnings = capsys.readouterr().err.splitlines()
    assert len(warnings) == 2 and "1 row without `improvements`" in warnings[0] and "error" in warnings[1]
    manager = iohinspector.DataManager()
    manager.add_folder(str(out))
    overview = manager.overview.sort("data_id")
    expected = {}
    for row in _rows(results):
        if row["error"] is None and "improvements" in row:
            name = row["tuner"] if row["tuner"] == "cmaes" else f"{row['tuner']}-budget{row['budget']}"
            expected.setdefault((name, row["scenario"], row["dim"]), []).append(row)
    traces = manager.load(monotonic=True)
    found = {}
    for record in overview.iter_rows(named=True):
        key = (record["algorithm_name"], record["function_name"], record["dimension"])
        run = traces.filter(traces["data_id"] == record["data_id"]).sort("evaluations")
        found.setdefault(key, []).append((record["evals"], record["best_y"],
                                          [[int(e), y] for e, y in zip(run["evaluations"], run["raw_y"])]))
    assert sorted(found) == sorted(expected)
    for key, rows in expected.items():
        rows = sorted(rows, key=lambda r: r["seed"])  # a function's runs are written in seed order
        assert found[key] == [(r["evaluations"], r["train_best_cost"], r["improvements"]) for r in rows], key
    assert {record["budget"] for record in overview.iter_rows(named=True)} == {20, 30}
    seeds = [run["seed"] for path in out.glob("*/*.json") for run in
             json.loads(path.read_text())["scenarios"][0]["runs"]]
    assert sorted(seeds) == sorted(SEEDS * 6)


def test_csv_export_has_nevergrad_columns_and_one_line_per_run(results, tmp_path):
    out = tmp_path / "runs.csv"
    assert main(["export", str(results), "--format", "csv", "--out", str(out)]) == 0
    with open(out, newline="") as handle:
        reader = csv.DictReader(handle)
        lines = list(reader)
    assert tuple(reader.fieldnames) == CSV_COLUMNS
    rows = {(r["tuner"], r["scenario"], r["seed"], r["budget"]): r for r in _rows(results)}
    assert len(lines) == len(rows)
    for line in lines:
        row = rows[(line["optimizer_name"], line["name"], int(line["seed"]), int(line["budget"]))]
        assert int(line["elapsed_budget"]) == row["evaluations"] and int(line["dimension"]) == row["dim"]
        if row["error"] is None:
            assert float(line["loss"]) == row["val_cost"] and line["error"] == ""
        else:
            assert line["loss"] == "" and line["error"] == "RuntimeError"
    pandas = pytest.importorskip("pandas")
    frame = pandas.read_csv(out)
    assert math.isnan(frame.loc[frame["optimizer_name"] == "raising", "loss"].iloc[0])


def test_export_bad_arguments_get_one_line_and_exit_2(results, tmp_path, capsys):
    pytest.importorskip("ioh")  # two cases get as far as the ioh writer
    empty = tmp_path / "empty"
    empty.mkdir()
    untraced = tmp_path / "untraced"
    untraced.mkdir()
    store = RunStore(untraced)
    for row in _rows(results):
        if "improvements" not in row:
            store.append(row)
    taken = tmp_path / "taken"
    taken.mkdir()
    (taken / "file").write_text("x")
    cases = {
        ("export", "--format", "csv"): "DIR",
        ("export", str(tmp_path / "nowhere"), "--format", "csv"): "DIR",
        ("export", str(empty), "--format", "csv"): RUNS_FILE,
        ("export", str(results), "--format", "xls"): "--format",
        ("export", str(results)): "--format",
        ("export", str(results), "--format", "ioh", "--out", str(taken)): "--out",
        ("export", str(results), "--format", "csv", "--out", str(taken)): "--out",
        ("export", str(untraced), "--format", "ioh", "--out", str(tmp_path / "new")): "improvements",
    }
    for args, named in cases.items():
        assert main(list(args)) == EXIT_USAGE, args
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and named in err, (args, err)
