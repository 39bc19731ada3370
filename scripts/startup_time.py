"""What a fresh process pays before its first episode: import, `gym.make`, first `reset`, first `step`.

Each sample is a new Python process (numba's on-disk cache warm, as after the first run), so it
measures what every CLI run, bench worker and test process pays once. Median and range over
`--runs` processes; run it on a quiet machine.

    python scripts/startup_time.py --write results/startup.md
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

COMMAND = "python scripts/startup_time.py --write results/startup.md"

#: one sample, run in a child process; prints its phases [s] as JSON
CHILD = """
import json, time
started = time.perf_counter()
import numpy as np, gymnasium as gym, fj_gym
env = gym.make(fj_gym.ENV_ID, scenario={scenario!r})
made = time.perf_counter()
env.reset(seed=0)
reset = time.perf_counter()
env.step(np.array([5.0, 10.0, 10.0]))
stepped = time.perf_counter()
print(json.dumps({{"import_and_make_s": made - started, "first_reset_s": reset - made,
                  "first_step_s": stepped - reset}}))
"""

PHASES = ("import_and_make_s", "first_reset_s", "first_step_s")


def sample(scenario: str) -> dict:
    """The phases of one fresh process [s]."""
    done = subprocess.run([sys.executable, "-c", CHILD.format(scenario=scenario)], capture_output=True,
                          text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--scenario", default="short")
    parser.add_argument("--write", type=Path, default=None, help="Markdown file to write")
    args = parser.parse_args(argv)
    if args.runs < 1:
        parser.error("--runs must be at least 1")
    sample(args.scenario)  # fills numba's cache if it is cold; not counted
    samples = [sample(args.scenario) for _ in range(args.runs)]
    lines = ["# Start-up time of a fresh process", "", f"Written by `{COMMAND}`.", "",
             f"`gym.make` on `{args.scenario}`, `reset(seed=0)`, one `step`, each in a new process with "
             f"numba's cache warm; median [min, max] over {args.runs} processes.", "",
             "| phase | median [s] | min [s] | max [s] |", "|---|---|---|---|"]
    for phase in PHASES:
        values = np.array([s[phase] for s in samples])
        lines.append(f"| {phase[:-2].replace('_', ' ')} | {np.median(values):.2f} | {values.min():.2f} | "
                     f"{values.max():.2f} |")
    text = "\n".join(lines) + "\n"
    print(text)
    if args.write:
        args.write.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
