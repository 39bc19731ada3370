"""fj-bench harness tests on the analytic `toy` scenario (no simulator; well under 90 s)."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fj_gym.bench import plans, runner
from fj_gym.bench.storage import RUNS_FILE, RunStore, cell_key, measures_the_machine, read_runs

ROOT = Path(__file__).resolve().parents[1]
PLUGIN = "fj_gym.bench.testing"
TOY = plans.PLANS["toy"]


def _env():
    env = dict(os.environ, PYTHONPATH=str(ROOT), **{plans.PLUGINS_ENV: PLUGIN})
    return env


def _cli(*args, **kwargs):
    return subprocess.Popen([sys.executable, "-m", "fj_gym.bench", *args], cwd=ROOT, env=_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kwargs)


def _comparable(rows):
    """Rows keyed by cell, without the fields that measure the machine."""
    return {cell_key(r): {k: v for k, v in r.items() if not measures_the_machine(k)} for r in rows}


@pytest.fixture(scope="module")
def pool_runs(tmp_path_factory):
    """The toy plan with 1 and with 2 process workers."""
    out = {}
    for workers in (1, 2):
        folder = tmp_path_factory.mktemp(f"workers{workers}")
        runner.run_plan(runner.plan_cells(TOY), folder, workers=workers, progress=False)
        out[workers] = folder
    return out


def test_tiny_plan_rows_and_report(pool_runs):
    from fj_gym.bench.report import build_report

    folder = pool_runs[2]
    rows = read_runs(folder / RUNS_FILE)
    cells = runner.plan_cells(TOY)
    assert sorted(cell_key(r) for r in rows) == sorted(c.key for c in cells)
    for row in rows:
        assert row["error"] is None
        for name in ("val_cost", "val_se", "train_best_cost", "best_gains", "ripple_Nm", "settling_s",
                     "tracking_rms_rad", "validation_evaluations", "git_commit", "version_numpy", "tuner_settings",
                     "host_cpu"):
            assert row[name] is not None, name
    tuner_rows = [r for r in rows if r["kind"] == "tuner"]
    assert {r["budget"] for r in tuner_rows} == set(TOY.budgets)  # equal budget for every row
    assert all(r["evaluations"] <= r["budget"] for r in tuner_rows)
    assert all(r["evaluations"] == r["budget"] for r in tuner_rows if r["tuner"] == "afsa")
    assert all(r["checkpoint_evals"] == plans.checkpoints(r["budget"]) for r in tuner_rows)
    assert all(r["checkpoint_val_cost"][-1] == r["val_cost"] for r in tuner_rows)
    summaries = build_report(folder)
    for name in ("summary.md", "summary.csv", "convergence.png", "ecdf.png", "gains.png", "cd_toy_60.png"):
        assert (folder / name).stat().st_size > 0, name
    text = (folder / "summary.md").read_text()
    assert "no-pid" in text and "paper-gains" in text and "cmaes" in text
    assert {s.tuner for s in summaries} == {"no-pid", "paper-gains", "afsa", "cmaes"}


def test_one_and_two_workers_give_identical_rows(pool_runs):
    one, two = (_comparable(read_runs(pool_runs[w] / RUNS_FILE)) for w in (1, 2))
    assert one == two


def test_dask_local_cluster_matches_process_pool(pool_runs, tmp_path):
    pytest.importorskip("dask.distributed")
    client = runner.connect_dask(None, 2)
    try:
        runner.run_plan(runner.plan_cells(TOY), tmp_path, executor="dask", dask_client=client, progress=False)
    finally:
        runner._close_dask(client)
    assert _comparable(read_runs(tmp_path / RUNS_FILE)) == _comparable(read_runs(pool_runs[1] / RUNS_FILE))


def test_a_worker_that_dies_costs_a_fresh_pool_not_the_plan(tmp_path, monkeypatch):
    from fj_gym.bench.testing import DIE_ONCE_ENV

    monkeypatch.setenv(plans.PLUGINS_ENV, PLUGIN)
    monkeypatch.setenv(DIE_ONCE_ENV, str(tmp_path / "died"))
    plans.load_plugins()
    plan = plans.Plan("die", "", scenarios=("toy",), seeds=(0, 1), budgets=(10,), tuners=("dying-once", "random"))
    out = tmp_path / "out"
    summary = runner.run_plan(runner.plan_cells(plan, plugins=(PLUGIN,)), out, workers=2, progress=False)
    assert (tmp_path / "died").exists()  # a worker did die
    assert not summary.lost and summary.errors == 0
    rows = read_runs(out / RUNS_FILE)
    assert sorted((r["tuner"], r["seed"]) for r in rows if r["kind"] == "tuner") == [
        ("dying-once", 0), ("dying-once", 1), ("random", 0), ("random", 1)]


def test_raising_tuner_gives_error_row_and_plan_completes(tmp_path, monkeypatch):
    monkeypatch.setenv(plans.PLUGINS_ENV, PLUGIN)
    plans.load_plugins()
    plan = plans.Plan("raise", "", scenarios=("toy",), seeds=(0,), budgets=(20,), tuners=("raising", "random"))
    summary = runner.run_plan(runner.plan_cells(plan, plugins=(PLUGIN,)), tmp_path, workers=1, progress=False)
    rows = {r["tuner"]: r for r in read_runs(tmp_path / RUNS_FILE)}
    assert summary.errors == 1 and not summary.lost
    assert "deliberate failure" in rows["raising"]["error"]
    assert rows["raising"]["evaluations"] == 5  # what it spent before raising is reported
    assert rows["random"]["error"] is None and rows["random"]["evaluations"] == 20


def test_torn_last_line_is_tolerated_and_redone(pool_runs, tmp_path):
    lines = (pool_runs[1] / RUNS_FILE).read_bytes().splitlines(keepends=True)
    torn = lines[-1][: len(lines[-1]) // 2]
    (tmp_path / RUNS_FILE).write_bytes(b"".join(lines[:-1]) + torn)
    assert len(read_runs(tmp_path / RUNS_FILE)) == len(lines) - 1
    summary = runner.run_plan(runner.plan_cells(TOY), tmp_path, workers=1, progress=False)
    assert summary.finished == 1 and summary.already_done == len(lines) - 1
    rows = read_runs(tmp_path / RUNS_FILE)
    assert len(rows) == len(lines) == len((tmp_path / RUNS_FILE).read_text().splitlines())
    assert _comparable(rows) == _comparable(read_runs(pool_runs[1] / RUNS_FILE))


def test_resume_after_sigkill_gives_one_row_per_cell(tmp_path):
    args = ("run", "toy", "--scenarios", "toy-slow", "--seeds", "5", "--budget", "30", "--workers", "2",
            "--out", str(tmp_path), "--no-progress", "--no-report")
    process = _cli(*args, start_new_session=True)
    runs = tmp_path / RUNS_FILE
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and (not runs.exists() or len(runs.read_bytes().splitlines()) < 4):
        time.sleep(0.05)
    os.killpg(process.pid, signal.SIGKILL)  # the parent and its workers, mid-run
    process.wait()
    first = read_runs(runs)
    total = 2 + 2 * 5  # references + tuners x seeds
    assert 4 <= len(first) < total
    rerun = _cli(*args)
    _, stderr = rerun.communicate(timeout=120)
    assert rerun.returncode == 0, stderr
    rows = read_runs(runs)
    keys = [cell_key(json.loads(line)) for line in runs.read_text().splitlines()]
    assert len(keys) == len(set(keys)) == total == len(rows)


BAD_INPUTS = {
    "unknown tuner": ("run", "toy", "--tuners", "afsa,nope"),
    "unknown scenario": ("run", "toy", "--scenarios", "nowhere"),
    "unknown plan": ("run", "no-such-plan"),
    "budget zero": ("run", "toy", "--budget", "0"),
    "budget negative": ("run", "toy", "--budget", "-3"),
    "seeds zero": ("run", "toy", "--seeds", "0"),
    "unwritable out": ("run", "toy", "--out", "/proc/fj-bench-cannot-write-here"),
    "dead dask address": ("run", "toy", "--executor", "dask", "--dask-scheduler", "tcp://127.0.0.1:9"),
    "not an int": ("run", "toy", "--seeds", "three"),
    "report without runs": ("report", "/nonexistent-fj-bench-folder"),
}


def test_bad_cli_input_gets_one_line_and_exit_2(tmp_path):
    inputs = dict(BAD_INPUTS)
    if not _has_dask():
        inputs.pop("dead dask address")
    processes = {name: _cli(*args, "--out", str(tmp_path / "never")) if args[0] == "run" and "--out" not in args
                 else _cli(*args) for name, args in inputs.items()}
    for name, process in processes.items():
        stdout, stderr = process.communicate(timeout=60)
        lines = stderr.strip().splitlines()
        assert process.returncode == 2, (name, stderr)
        assert len(lines) == 1 and lines[0].startswith("fj-bench: error:"), (name, stderr)
        assert "Traceback" not in stderr and stdout == "", name
    assert not (tmp_path / "never" / RUNS_FILE).exists()


def test_list_shows_tuners_scenarios_and_plans():
    process = _cli("list")
    stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == 0, stderr
    for name in ("afsa", "raising", "clearance-0.25", "paper-per-joint", "quick (default)", "budgets"):
        assert name in stdout, name
    assert "measured on znver3" in stdout and "--calibrate times this machine" in stdout


def test_plan_times_follow_the_rates_and_a_calibration_measures_them():
    paper = plans.PLANS["paper"]
    reference = plans.estimated_wall_s(paper)
    doubled = plans.CostRates(2 * plans.EVALUATION_WALL_S, 2 * plans.VALIDATION_DRAW_WALL_S, "twice as slow")
    assert plans.estimated_wall_s(paper, rates=doubled) == pytest.approx(2 * reference)
    rates = plans.measure_rates(evaluations=1, draws=1, scenario="short", where="in a test")
    assert 0 < rates.evaluation_s < 60 and 0 < rates.validation_draw_s < 60
    assert rates.source == "measured in a test (`short`, 1 evaluations and 1 draws)"
    with pytest.raises(ValueError, match="evaluations, draws"):
        plans.measure_rates(evaluations=0)


def _has_dask() -> bool:
    try:
        import dask.distributed  # noqa: F401
    except ImportError:
        return False
    return True


def test_unit_box_adapter_maps_and_tracks_incumbents():
    import numpy as np

    from fj_gym.bench.problem_adapter import UnitBoxProblem
    from fj_gym.bench.toy import ToyProblem

    problem = UnitBoxProblem(ToyProblem(budget=10, seed=0))
    assert np.array_equal(problem.bounds, [[0, 1]] * 3)
    costs, _ = problem.evaluate(np.array([[0.5, 0.5, 0.5], [0.3, 0.3, 0.3], [0.5, 0.5, 0.5]]))
    assert problem.evaluations == 2 and problem.charged == 2
    gains, cost = problem.incumbent_at(2)
    assert np.allclose(gains, [-8.0, -12.0, -12.0]) and cost == min(costs)
    assert problem.incumbent_at(99)[1] == cost


def test_reference_gains_are_no_pid_and_the_paper_gains():
    from fj_gym.constants import PAPER_GAINS

    assert list(plans.REFERENCES) == ["no-pid", "paper-gains"]
    assert list(plans.REFERENCES["no-pid"].gains(3)) == [0.0, 0.0, 0.0]
    assert list(plans.REFERENCES["paper-gains"].gains(3)) == [10.0, 23.0, 25.0]
    assert list(plans.REFERENCES["paper-gains"].gains(18)) == list(PAPER_GAINS) * 6


def test_statistics_definitions():
    import math

    from fj_gym.bench import stats

    assert stats.holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert stats.a12([1, 2], [3, 4]) == 1.0 and stats.a12([1], [1]) == 0.5
    rows = [{"checkpoint_evals": [25, 50], "checkpoint_val_cost": [2.0, 1.0], "evaluations": 50},
            {"checkpoint_evals": [25, 50], "checkpoint_val_cost": [3.0, 3.0], "evaluations": 50}]
    assert stats.ert(rows, 1.0) == (50 + 50) / 1  # one success at 50, one failure after 50
    assert math.isinf(stats.ert(rows, 0.5))
    assert not hasattr(stats, "tie")  # no SE tie rule: a tie is a test that does not reject


def test_store_keeps_first_row_of_a_key(tmp_path):
    store = RunStore(tmp_path)
    row = {"tuner": "a", "scenario": "toy", "seed": 0, "budget": 5, "val_cost": 1.0}
    store.append(row)
    store.append(dict(row, val_cost=2.0))
    assert [r["val_cost"] for r in read_runs(store.path)] == [1.0]


def test_report_tolerates_a_diverged_median_run(pool_runs, tmp_path):
    """A tuner whose incumbent diverges on validation has null per-joint figures (the rows of a real
    plan: JSON has no NaN); the report shows them as '-' instead of failing."""
    from fj_gym.bench.report import build_report
    from fj_gym.task.metrics import diverged_cost

    rows = read_runs(pool_runs[1] / RUNS_FILE)
    for row in rows:
        if row["tuner"] == "cmaes":
            row.update(val_cost=diverged_cost(), val_se=0.0, diverged_fraction=1.0,
                       ripple_Nm=[None] * len(row["ripple_Nm"]), settling_s=[None] * len(row["settling_s"]))
    (tmp_path / RUNS_FILE).write_text("".join(json.dumps(r) + "\n" for r in rows))
    summaries = build_report(tmp_path)
    cmaes = next(s for s in summaries if s.tuner == "cmaes")
    assert cmaes.median == diverged_cost() and cmaes.errors == 0
    assert all(v != v for v in cmaes.ripple_Nmm + cmaes.settling_s)  # NaN
    assert "| cmaes | - / " in (tmp_path / "summary.md").read_text()


def test_built_in_plans_fit_their_time_limits():
    """The README's main job near its stated time (its estimate takes the long plans' rates, while its
    budget-10 incumbents often diverge early and cost less: it runs in about 6 min of cells); the
    paper plan as issue 29 asks (15 seeds, at least 4 budgets up to at least 200: a plan of many
    sessions, resumed, so its estimate is only finite)."""
    assert plans.estimated_wall_s(plans.PLANS["quick"]) <= 12 * 60
    paper = plans.PLANS["paper"]
    assert 0 < plans.estimated_wall_s(paper) < float("inf")
    assert len(paper.seeds) >= 15 and len(paper.budgets) >= 4 and max(paper.budgets) >= 200
    per_joint = plans.PLANS["per-joint"]
    assert len(per_joint.seeds) >= 10 and max(per_joint.budgets) >= 200
    assert plans.estimated_wall_s(plans.PLANS["toy"]) is None
    quick = runner.plan_cells(plans.PLANS["quick"], tuners=["random"])
    assert {c.validation_size for c in quick} == {32}


def test_every_task_scenario_is_a_bench_problem_shared_and_per_joint():
    from fj_gym.task.scenario import SCENARIOS

    for name in SCENARIOS:
        assert plans.PROBLEM_FACTORIES[name].make_problem == plans._EnvProblemFactory(name)
        assert plans.PROBLEM_FACTORIES[f"{name}-per-joint"].make_problem == plans._EnvProblemFactory(name, True)
    assert set(plans.PROBLEM_FACTORIES) - {*SCENARIOS, *(f"{n}-per-joint" for n in SCENARIOS)} == \
        {"toy", "toy-per-joint", "toy-slow"}
    assert plans.PLANS["clearance-sweep"].scenarios == ("clearance-0", "clearance-0.1", "clearance-0.25",
                                                        "clearance-0.5")


def test_a_run_folder_names_the_commands_that_wrote_it(tmp_path):
    from fj_gym.bench.cli import main
    from fj_gym.bench.storage import recorded_commands

    out = tmp_path / "long"
    argv = ["run", "toy", "--tuners", "cmaes", "--seeds", "1", "--budget", "12", "--no-progress", "--out", str(out)]
    assert main(argv) == 0 and main(argv) == 0  # the second resumes: the line is kept once
    command = f"fj-bench run toy --tuners cmaes --seeds 1 --budget 12 --out {out.as_posix()}"
    assert recorded_commands(out) == [command]
    assert f"Rebuilt by `{command}`" in (out / "summary.md").read_text()


def test_the_recorded_command_lines_name_every_option_given():
    from fj_gym.bench.cli import command_line

    assert command_line(["fj-bench paper"], [("--out", None), ("--afsa-budget", 5000), ("--quick", False)]) == \
        "fj-bench paper --afsa-budget 5000"
    assert command_line(["fj-bench run", "paper"], [("--seeds", 3), ("--quick", True), ("--out", "r/p")]) == \
        "fj-bench run paper --seeds 3 --quick --out r/p"
