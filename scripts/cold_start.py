"""What a fresh install waits for: the first `env.step` and the first finished `fj-bench` cell, cold.

    python scripts/cold_start.py [--out results/cold_start.md]

Each measurement runs in new processes with an empty numba cache folder of its own
(NUMBA_CACHE_DIR), which is what a fresh install has: nothing compiled yet. The Python packages
are already installed (the `pip install` itself is not timed). (1) One process imports fj_gym,
makes the env on `paper`, resets and steps once (the time to the first step's reward). (2)
`python -m fj_gym.bench run quick` with 2 workers until its first row lands in runs.jsonl (the
parent compiles the closed loop before the workers start); then the run is killed with SIGKILL
and the script checks that none of its workers is alive 20 s later. Run it on a quiet machine.
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import psutil

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fj_gym.bench.runner import provenance  # noqa: E402

FIRST_STEP = """
import json, time
started = time.perf_counter()
import numpy as np, gymnasium as gym, fj_gym
env = gym.make(fj_gym.ENV_ID)
env.reset(seed=0)
made = time.perf_counter()
env.step(np.array([0.0, 0.0, 15.0]))
print(json.dumps({"import_make_reset_s": made - started, "first_step_s": time.perf_counter() - made}))
"""
FIRST_CELL_LIMIT_S = 1800


def cold_env(cache: str) -> dict:
    env = {**os.environ, "NUMBA_CACHE_DIR": cache, "PYTHONPATH": str(ROOT)}
    started = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", FIRST_STEP], capture_output=True, text=True, check=True, env=env,
                          cwd=ROOT)
    phases = json.loads(done.stdout.strip().splitlines()[-1])
    return {**phases, "total_s": time.perf_counter() - started}


def cold_bench(cache: str, out: Path) -> dict:
    env = {**os.environ, "NUMBA_CACHE_DIR": cache, "PYTHONPATH": str(ROOT)}
    runs = out / "runs.jsonl"
    started = time.perf_counter()
    run = subprocess.Popen([sys.executable, "-m", "fj_gym.bench", "run", "quick", "--out", str(out), "--workers", "2",
                            "--no-report"], cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                           text=True, start_new_session=True)
    workers = []
    try:
        while not (runs.is_file() and runs.read_text().strip()):
            if run.poll() is not None or time.perf_counter() - started > FIRST_CELL_LIMIT_S:
                raise RuntimeError(f"fj-bench ended or stalled before its first row: {run.stderr.read()[-500:]}")
            time.sleep(0.5)
        first_cell = time.perf_counter() - started
        workers = psutil.Process(run.pid).children(recursive=True)
        run.send_signal(signal.SIGKILL)
        run.wait()
        killed = time.perf_counter()
        alive = [w for w in workers if w.is_running() and w.status() != psutil.STATUS_ZOMBIE]
        while alive and time.perf_counter() - killed < 20.0:
            time.sleep(0.1)
            alive = [w for w in alive if w.is_running() and w.status() != psutil.STATUS_ZOMBIE]
        gone = time.perf_counter() - killed
        stderr = run.stderr.read()
        return {"first_cell_s": first_cell, "workers": len(workers), "alive_20s_after_kill": len(alive),
                "gone_after_s": gone, "compile_message": "compiling the simulator" in stderr}
    finally:
        for process in workers:
            try:
                process.kill()
            except psutil.Error:
                pass
        try:
            os.killpg(run.pid, signal.SIGKILL)
        except OSError:
            pass


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(ROOT / "results" / "cold_start.md"))
    args = parser.parse_args(argv)
    source = provenance()
    with tempfile.TemporaryDirectory() as first, tempfile.TemporaryDirectory() as second, \
            tempfile.TemporaryDirectory() as bench_out:
        env = cold_env(first)
        bench = cold_bench(second, Path(bench_out))
    lines = ["# Cold start: a fresh install's first step and first bench cell", "",
             f"Rebuilt by `python scripts/cold_start.py`. Commit {source.git_commit} (dirty tree: "
             f"{source.git_dirty}); {os.cpu_count()} cores. Each figure starts from an empty numba cache folder "
             "(what a fresh install has); the packages are already installed.", "",
             "| what | seconds |", "|---|---|",
             f"| import, `gym.make`, `reset` (cold: the reset's no-PID baselines compile the closed loop) | "
             f"{env['import_make_reset_s']:.0f} |",
             f"| the first `env.step` on `paper` after that | {env['first_step_s']:.0f} |",
             f"| from process start to the first step's reward | {env['total_s']:.0f} |",
             f"| `python -m fj_gym.bench run quick --workers 2`: start to its first row in runs.jsonl | "
             f"{bench['first_cell_s']:.0f} |", "",
             f"The run printed the compile message: {bench['compile_message']}. Killed with SIGKILL after its "
             f"first row: {bench['workers']} child processes, {bench['alive_20s_after_kill']} of them alive 20 s "
             f"later (all gone after {bench['gone_after_s']:.1f} s)."]
    Path(args.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
