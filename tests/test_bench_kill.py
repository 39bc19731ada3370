"""A killed `fj-bench run` leaves nothing running: its workers end with it, on `kill -9` too.

Process pool: `runner._end_with_parent` (parent-death signal and a watchdog thread).
Dask LocalCluster: its worker processes exit by themselves when the pipe from their
parent closes (`distributed.process.AsyncProcess`); the second case keeps that so.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

from fj_gym.bench import plans
from fj_gym.bench.storage import RUNS_FILE

ROOT = Path(__file__).resolve().parents[1]
#: the acceptance limit: no worker alive this long after the kill [s]
GONE_WITHIN_S = 20
#: each tuner cell sleeps 0.02 s per evaluation (toy-slow): 2000 evaluations keep a worker busy ~40 s,
#: well past GONE_WITHIN_S, so a worker that outlives its parent is still found in its cell
BUDGET = 2000


def _alive(process: psutil.Process) -> bool:
    """Running (a zombie runs nothing and holds no memory: its reaper is init, not us)."""
    try:
        return process.is_running() and process.status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


def _pool_workers(parent: psutil.Process) -> list[psutil.Process]:
    """The parent's spawned multiprocessing children (pool or Dask workers; not the resource tracker)."""
    found = []
    for child in parent.children(recursive=True):
        try:
            if "spawn_main" in " ".join(child.cmdline()):
                found.append(child)
        except psutil.NoSuchProcess:
            pass
    return found


def _start_run(out: Path, executor: str) -> subprocess.Popen:
    """A 2-worker run of two ~40-s tuner cells (and two reference cells first), in its own session."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    env.pop(plans.PLUGINS_ENV, None)
    command = [sys.executable, "-m", "fj_gym.bench", "run", "toy", "--scenarios", "toy-slow", "--tuners", "random",
               "--seeds", "2", "--budget", str(BUDGET), "--workers", "2", "--out", str(out), "--no-progress",
               "--no-report", "--executor", executor]
    with open(out / "stderr.txt", "wb") as stderr:  # a file, not a pipe nobody reads while it runs
        return subprocess.Popen(command, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=stderr,
                                start_new_session=True)


def _wait_until_workers_busy(run: subprocess.Popen, out: Path) -> psutil.Process:
    """The run's psutil handle, once both pool workers exist and hold a tuner cell."""
    parent = psutil.Process(run.pid)
    runs = out / RUNS_FILE
    deadline = time.monotonic() + 240  # a cold numba cache compiles first
    # The two reference cells come first and take milliseconds: once their rows are written, each
    # worker has started (its initializer ran) and one of the two tuner cells is on each.
    while len(_pool_workers(parent)) < 2 or not runs.exists() or len(runs.read_bytes().splitlines()) < 2:
        assert run.poll() is None, f"the run ended early: {(out / 'stderr.txt').read_text()[-2000:]}"
        assert time.monotonic() < deadline, "no two busy workers within 240 s"
        time.sleep(0.1)
    return parent


def _describe(process: psutil.Process) -> str:
    try:
        return f"{process.pid} (parent {process.ppid()}): {' '.join(process.cmdline())[:200]}"
    except psutil.NoSuchProcess:
        return f"{process.pid} (gone)"


@pytest.mark.parametrize("executor", ["process", "dask"])
def test_sigkill_of_a_run_leaves_no_worker_alive(tmp_path, executor):
    if executor == "dask":
        pytest.importorskip("dask.distributed")
    run = _start_run(tmp_path, executor)
    descendants: list[psutil.Process] = []
    try:
        parent = _wait_until_workers_busy(run, tmp_path)
        assert len(_pool_workers(parent)) == 2
        descendants = parent.children(recursive=True)  # the workers and multiprocessing's resource tracker
        killed = time.monotonic()
        os.kill(run.pid, signal.SIGKILL)  # the parent only, not its process group
        run.wait(timeout=10)
        while any(_alive(p) for p in descendants) and time.monotonic() - killed < GONE_WITHIN_S:
            time.sleep(0.05)
        left = [_describe(p) for p in descendants if _alive(p)]
        assert not left, f"alive {GONE_WITHIN_S} s after kill -9 of the run: {left}"
        print(f"every process of the run gone {time.monotonic() - killed:.2f} s after kill -9")
    finally:
        for process in descendants:
            try:
                process.kill()
            except psutil.NoSuchProcess:
                pass
        try:
            os.killpg(run.pid, signal.SIGKILL)  # whatever else the run started
        except (ProcessLookupError, PermissionError):
            pass
        run.wait(timeout=10)


#: a stand-in worker: puts the guard in place without the parent-death signal, says so, then idles
_ORPHAN = """
import sys, time
from pathlib import Path
from fj_gym.bench.runner import _end_with_parent
_end_with_parent(int(sys.argv[1]), death_signal=False)
Path(sys.argv[2]).touch()
time.sleep(120)
"""
#: its parent: starts it and waits to be killed
_PARENT = """
import os, subprocess, sys, time
subprocess.Popen([sys.executable, "-c", sys.argv[1], str(os.getpid()), sys.argv[2]])
time.sleep(120)
"""


def test_watchdog_alone_ends_a_worker_whose_parent_died(tmp_path):
    """The portable guard (no prctl, as off Linux or for workers started off the main thread)."""
    from fj_gym.bench.runner import PARENT_POLL_S

    ready = tmp_path / "guarded"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    parent = subprocess.Popen([sys.executable, "-c", _PARENT, _ORPHAN, str(ready)], cwd=ROOT, env=env,
                              start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while not ready.exists():
            assert parent.poll() is None and time.monotonic() < deadline, "the stand-in worker did not start"
            time.sleep(0.05)
        (worker,) = psutil.Process(parent.pid).children()
        killed = time.monotonic()
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait(timeout=10)
        while _alive(worker) and time.monotonic() - killed < GONE_WITHIN_S:
            time.sleep(0.05)
        assert not _alive(worker), f"the orphan lived {GONE_WITHIN_S} s"
        took = time.monotonic() - killed
        print(f"the orphan ended {took:.2f} s after kill -9 of its parent")
        assert took < PARENT_POLL_S + 5
    finally:
        try:
            os.killpg(parent.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        parent.wait(timeout=10)
