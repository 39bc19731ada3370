"""Save the reference trajectories that `tests/test_reference_trajectories.py` compares against.

Two short runs that exercise every model piece: an open-loop run of the paper
arm with 0.25 mm clearance and an impact (contact, stick-slip, generalized-α),
and a closed-loop run of the `short` scenario with the paper's PID gains
(backstepping, RBF adaptation, barrier, PID torque loop). A refactor that
changes no arithmetic leaves them bit-identical; one that does must say so
and regenerate them.

Rebuild: `python scripts/reference_trajectories.py` (writes tests/data/reference_trajectories.npz).
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

OUT = Path(__file__).resolve().parents[1] / "tests" / "data" / "reference_trajectories.npz"
POSE = np.array([0.3, -0.5, 0.8, 0.2, 0.5, 0.1])
OPEN_LOOP_FIELDS = ("t", "q", "q_dot", "eccentricity", "theta", "current", "spring_torque", "normal_force",
                    "friction_force", "tool_position")
CLOSED_LOOP_FIELDS = ("t", "q", "q_dot", "spring_torque", "voltage", "current", "normal_force", "diagnostics")


def trajectories() -> dict:
    """The arrays of both runs, keyed "open_loop/<field>" and "closed_loop/<field>"."""
    from fj_gym.constants import PAPER_GAINS
    from fj_gym.presets import paper_arm
    from fj_gym.sim import seated_state, simulate_open_loop
    from fj_gym.task.episode import run_scenario
    from fj_gym.task.scenario import make_scenario

    arm = paper_arm(clearance_mm=0.25)
    _, _, hold_voltage, _ = seated_state(arm, POSE)
    open_loop = simulate_open_loop(arm, 0.2, voltage=hold_voltage + 2.0, q0=POSE,
                                   impact=(0.05, 0.01, 200.0, (1.0, 0.0, 0.0)))
    closed_loop = run_scenario(make_scenario("short", duration_s=0.7), pid_gains=PAPER_GAINS)
    arrays = {f"open_loop/{name}": np.asarray(getattr(open_loop, name)) for name in OPEN_LOOP_FIELDS}
    arrays.update({f"closed_loop/{name}": np.asarray(getattr(closed_loop, name)) for name in CLOSED_LOOP_FIELDS})
    return arrays


def platform() -> dict:
    """What the bits depend on beyond the source: the CPU numba compiles for and the library versions."""
    import numba

    from fj_gym.bench.runner import host_cpu

    return {"cpu": host_cpu(), "numba": numba.__version__, "numpy": np.__version__}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args(argv)
    arrays = trajectories()
    meta = {f"platform/{key}": np.array(value) for key, value in platform().items()}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(args.out, **arrays, **meta)
    print(f"wrote {args.out} ({args.out.stat().st_size / 1024:.0f} KiB, {len(arrays)} arrays)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
