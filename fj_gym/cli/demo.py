"""`fj-demo`: the main job until the benchmark CLI lands.

An open-loop run of the paper arm (c = 0.25 mm, seated at a pose, a voltage
step and a tool impact), its modal table beside paper Table 2, the default
`paper` task through `gym.make("FlexJointClearance-v0")` with no PID and with
the paper's gains (10, 23, 25), and the `fj-perf` speed figures (with the
vector-env population of 50). Writes demo_openloop.png and perf.md to a
fresh output folder (default ./fj-demo-output under the working directory,
or --out), never to the repository's results/.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from ..analysis.modal import modal_table
from ..constants import DEMO_IMPACT, DEMO_POSE, DEMO_VOLTAGE_STEP, N_JOINTS, PAPER_GAINS
from ..presets import paper_arm
from ..task.metrics import UNTUNED_COST_DEFAULT
from ..sim import seated_state, simulate_open_loop
from . import perf
from .args import OneLineArgumentParser, finite_positive


def _plot(traj, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    for j in range(N_JOINTS):
        axes[0].plot(traj.t, traj.spring_torque[:, j] - traj.spring_torque[0, j], label=f"joint {j + 1}")
        axes[1].plot(traj.t, traj.normal_force[:, j], label=f"joint {j + 1}")
    tool = (traj.tool_position - traj.tool_position[0]) * 1e3
    for k, axis_name in enumerate("xyz"):
        axes[2].plot(traj.t, tool[:, k], label=axis_name)
    axes[0].set_ylabel("τ_s − τ_s(0) [N·m]")
    axes[1].set_ylabel("contact F_N [N]")
    axes[2].set_ylabel("tool displacement [mm]")
    axes[2].set_xlabel("t [s]")
    for ax in axes:
        ax.legend(fontsize=7, ncol=6)
        ax.grid(alpha=0.3)
    fig.suptitle("Open loop: paper arm, c = 0.25 mm, voltage step + 200 N tool impact at 0.1 s")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


DEFAULT_OUT = "fj-demo-output"


def output_folder(path: str) -> Path:
    """Create the output folder `path`; ValueError with one line if it cannot be used.

    The folder must be new or empty, so a run never overwrites earlier output.
    """
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {path}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()):
        raise ValueError(f"--out {path}: folder is not empty (pick a new one)")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ValueError(f"--out {path}: cannot create it ({error.strerror or error})") from None
    return out


def fresh_default_folder(cwd: Path | None = None) -> Path:
    """./fj-demo-output, or fj-demo-output-2, -3, ... when earlier runs left it non-empty."""
    cwd = Path.cwd() if cwd is None else cwd
    candidate, number = cwd / DEFAULT_OUT, 1
    while candidate.exists() and (not candidate.is_dir() or any(candidate.iterdir())):
        number += 1
        candidate = cwd / f"{DEFAULT_OUT}-{number}"
    return candidate


def main(argv=None) -> int:
    parser = OneLineArgumentParser(prog="fj-demo", description=__doc__.splitlines()[0])
    parser.add_argument("--out", help=f"new or empty output folder (default ./{DEFAULT_OUT}, "
                                      f"or ./{DEFAULT_OUT}-2, -3, ... if that one is taken)")
    parser.add_argument("--duration", type=float, default=0.5, help="simulated seconds [s]")
    args = parser.parse_args(argv)
    finite_positive(parser, "--duration", args.duration)
    try:
        results = output_folder(str(fresh_default_folder()) if args.out is None else args.out)
    except ValueError as error:
        print(f"fj-demo: error: {error}", file=sys.stderr)
        return 2
    print(f"fj-demo: writing to {results.resolve()}\n")
    arm = paper_arm()
    print("Paper arm (SPEC §1): inertia repairs applied:")
    for line in arm.metadata["inertia_repairs"]:
        print(f"  - {line}")
    print("\nModal analysis at the demo pose (motors locked):\n")
    print(modal_table(arm, DEMO_POSE))
    _, _, hold_voltage, _ = seated_state(arm, DEMO_POSE)
    traj = simulate_open_loop(arm, args.duration, voltage=hold_voltage + DEMO_VOLTAGE_STEP, q0=DEMO_POSE,
                              impact=DEMO_IMPACT, output_period=1e-3)
    print(f"\nOpen loop, {args.duration:g} s: {traj.steps} steps in {traj.wall_s:.3f} s wall, "
          f"contact events per joint {traj.contact_events.tolist()}, "
          f"peak contact force {traj.peak_contact_force.round(0).tolist()} N")
    _plot(traj, results / "demo_openloop.png")
    print(f"Wrote {results / 'demo_openloop.png'}\n")
    _closed_loop_task()
    status = perf.main(["--profile", "--vector", "50", "--write", str(results / "perf.md")])
    print(f"\nfj-demo: wrote demo_openloop.png and perf.md to {results.resolve()}")
    return status


def _closed_loop_task() -> None:
    import gymnasium as gym

    from ..envs import ENV_ID

    env = gym.make(ENV_ID)  # the built-in default scenario, `paper`
    print(f"{ENV_ID}, scenario `paper` (tuning mode: one step = one 5 s closed-loop episode):")
    for label, gains in (("no PID", [0.0, 0.0, 0.0]), ("paper gains (10, 23, 25)", list(PAPER_GAINS))):
        env.reset(seed=0)
        _, reward, _, _, info = env.step(gains)
        print(f"  {label:<26} J = {-reward:.3f}  ripple [N·m] {np.round(info['ripple_Nm'], 2).tolist()}  "
              f"diverged {info['diverged']}")
    print(f"  (J = {UNTUNED_COST_DEFAULT:g} is untuned by construction; zero gains equal no PID)\n")


if __name__ == "__main__":
    raise SystemExit(main())
