"""`fj-sim`: one closed-loop run of a scenario, scored (SPEC §3–4).

    fj-sim --scenario paper --clearance-mm 0.25 --gains 10,23,25 --json
    fj-sim --scenario paper --no-pid --plot results/fig9.png
    fj-sim --task-file fj_gym/tasks/paper.toml --gains 10,23,25
"""
from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from ..constants import N_JOINTS, PAPER_GAINS
from ..task.metrics import UNTUNED_COST_DEFAULT


def _parse_gains(text: str) -> np.ndarray:
    try:
        values = np.array([float(part) for part in text.split(",")])
    except ValueError:
        raise argparse.ArgumentTypeError(f"gains must be comma-separated numbers, got {text!r}") from None
    if values.shape not in ((3,), (18,)):
        raise argparse.ArgumentTypeError(f"gains need 3 (Kp,Ki,Kd) or 18 (per joint) numbers, got {values.size}")
    if not np.all(np.isfinite(values)):
        raise argparse.ArgumentTypeError(f"gains must be finite, got {text!r}")
    return values


def _plot(path, scenario, traj_pid, traj_nopid, traj_ideal, gains) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(4, 2, figsize=(12, 11))
    for j in range(N_JOINTS):
        ax = axes[j // 2, j % 2]
        ax.plot(traj_nopid.t, traj_nopid.tau_pre[:, j], "k--", lw=1, label="τ_pre")
        ax.plot(traj_nopid.t, traj_nopid.spring_torque[:, j], lw=0.8, label="τ_s, no PID")
        if traj_pid is not None:
            ax.plot(traj_pid.t, traj_pid.spring_torque[:, j], lw=0.8, label=f"τ_s, PID {gains}")
        ax.axvline(scenario.impact_time_s, color="grey", lw=0.5)
        ax.set_title(f"joint {j + 1}", fontsize=9)
        ax.set_ylabel("N·m")
        ax.legend(fontsize=6)
    for k, label in enumerate("xyz"):
        for traj, name in ((traj_nopid, "no PID"), (traj_pid, "PID")):
            if traj is None:
                continue
            n = min(len(traj.t), len(traj_ideal.t))
            deviation = 1e3 * (traj.tool_position[:n, k] - traj_ideal.tool_position[:n, k])
            axes[3, k // 2 if k < 2 else 1].plot(traj.t[:n], deviation, lw=0.8, label=f"{label}, {name}")
    axes[3, 0].set_ylabel("tool deviation from c = 0 [mm]")
    axes[3, 0].legend(fontsize=6)
    axes[3, 1].legend(fontsize=6)
    for ax in axes[3]:
        ax.set_xlabel("t [s]")
    fig.suptitle(f"{scenario.name}: clearance {np.round(scenario.clearance_mm, 3).tolist()} mm, "
                 f"impact {scenario.impact_peak_N:g} N at {scenario.impact_time_s:g} s (paper Fig 9 / Fig 3,10 style)",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _plot_suffixes() -> set:
    """File endings matplotlib can write (".png", ".pdf", ...)."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    return {f".{kind}" for kind in Figure().canvas.get_supported_filetypes()}


def _run(scenario, gains, plot_path, weights=None, controller=None):
    """(result dict, metrics, trajectory, wall [s]) of the scored run, plus the plot if asked for;
    controller: the `ControllerGains` (None: the default)."""
    from ..task.episode import DEFAULT_CONTROLLER_GAINS, evaluate, run_scenario

    controller = controller or DEFAULT_CONTROLLER_GAINS
    started = time.perf_counter()
    metrics, traj = evaluate(scenario, gains, controller, weights=weights)
    wall = time.perf_counter() - started
    result = metrics.to_dict()
    result.update({"scenario": scenario.name, "clearance_mm": np.asarray(scenario.clearance_mm).tolist(),
                   "gains": None if gains is None else np.asarray(gains).tolist(),
                   "settling_s": result["settling_s"], "wall_s": wall, "episode_wall_s": traj.wall_s})
    if plot_path:
        untuned = run_scenario(scenario, None, controller) if gains is not None else traj
        ideal = run_scenario(scenario.replace(clearance_mm=np.zeros(N_JOINTS)), None, controller)
        _plot(plot_path, scenario, traj if gains is not None else None, untuned, ideal,
              None if gains is None else np.round(gains, 2).tolist())
        result["plot"] = plot_path
    return result, metrics, traj, wall


def _task(parser, path):
    """The loaded task file of --task-file (None without it); a bad file exits 2 with its one line."""
    if path is None:
        return None
    from ..task.task_file import load_task

    try:
        return load_task(path)
    except ValueError as error:
        parser.error(f"--task-file: {error}")


def main(argv=None) -> int:
    """Run the CLI; 0 on success, 2 (one line on stderr) on a bad argument or configuration."""
    from ..task.scenario import SCENARIOS, make_scenario
    from .args import OneLineArgumentParser, output_path

    parser = OneLineArgumentParser(prog="fj-sim", description="One scored closed-loop run.")
    parser.add_argument("--scenario", help=f"one of {sorted(SCENARIOS)} (default paper)")
    parser.add_argument("--task-file", metavar="TASK.toml",
                        help="a task file (docs/task-file.md): its arm, scenario, cost weights and controller")
    parser.add_argument("--clearance-mm", type=float, default=None, help="clearance in every joint [mm]")
    parser.add_argument("--gains", type=_parse_gains, default=None, help="Kp,Ki,Kd (or 18 per-joint values)")
    parser.add_argument("--no-pid", action="store_true", help="run without the PID torque loop")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--plot", metavar="PATH.png", help="write torque and tool-deviation curves")
    args = parser.parse_args(argv)
    if args.no_pid and args.gains is not None:
        parser.error("--no-pid and --gains exclude each other")
    if args.task_file is not None and args.scenario is not None:
        parser.error("--task-file and --scenario exclude each other (the task file sets the scenario)")
    task = _task(parser, args.task_file)
    try:
        overrides = {} if args.clearance_mm is None else {"clearance_mm": args.clearance_mm}
        if task is not None:
            scenario = task.scenario.replace(**overrides)
        else:
            scenario = make_scenario(args.scenario or "paper", **overrides)
        # Build the plant and the nominal model now: their checks (e.g. clearance < bearing radius)
        # must answer before the run, not as a traceback from inside it.
        scenario.arm()
        scenario.nominal_arm()
    except ValueError as error:
        from_clearance = args.clearance_mm is not None and str(error).startswith("clearance_mm")
        source = "--scenario" if task is None else "--task-file"
        parser.error(f"{'--clearance-mm' if from_clearance else source}: {error}")
    if args.plot:
        output_path(parser, "--plot", args.plot, _plot_suffixes())
    gains = None if args.no_pid else (args.gains if args.gains is not None else np.array(PAPER_GAINS))
    try:
        result, metrics, traj, wall = _run(scenario, gains, args.plot, None if task is None else task.weights,
                                           None if task is None else task.controller)
    except ValueError as error:  # a configuration the checks above could not see
        parser.error(str(error))
    if args.json:
        print(json.dumps(result, allow_nan=False))
        return 0
    print(f"scenario {scenario.name}, gains {result['gains']}: cost J = {metrics.cost:.4f} "
          f"({UNTUNED_COST_DEFAULT:g} = untuned), diverged = {metrics.diverged}")
    print(f"  ripple [N·m]   {np.round(metrics.ripple_Nm, 4).tolist()}")
    print(f"  settling [s]   {np.round(metrics.settling_s, 3).tolist()}  never settled {metrics.never_settled.tolist()}")
    print(f"  tracking max [rad] {np.round(metrics.tracking_max_rad, 5).tolist()}")
    print(f"  contact events {np.asarray(metrics.contact_events).tolist()}, barrier violations "
          f"{metrics.barrier_violations}, wall {wall:.2f} s (episode {traj.wall_s:.2f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
