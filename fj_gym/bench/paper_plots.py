"""Figures of the paper comparison (`fj-bench paper`): Fig 3/10 tool deviation, Fig 9 torques,
Fig 7 AFSA convergence, drawn from the runs of `fj_gym.bench.paper_runs`."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..constants import N_JOINTS
from .paper_runs import RecordedRun, deviation_mm


def format_values(values, digits: int = 2) -> str:
    """'(a, b, c)' with `digits` decimals."""
    return "(" + ", ".join(f"{v:.{digits}f}" for v in values) + ")"


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_deviation(path: Path, runs: dict, reference: RecordedRun, title: str, command: str) -> dict:
    """Fig 3/10-style x/y/z tool deviation for each clearance; returns {c: max |dev| per axis [mm]}."""
    plt = _pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    peaks = {}
    for clearance, run in runs.items():
        dev = deviation_mm(run, reference)
        t = run.trajectory.t[:dev.shape[0]]
        peaks[clearance] = np.abs(dev).max(axis=0)
        for axis, ax in enumerate(axes):
            ax.plot(t, dev[:, axis], lw=0.8, label=f"c = {clearance:g} mm")
    for axis, ax in enumerate(axes):
        ax.set_ylabel(f"{'xyz'[axis]} deviation [mm]")
        ax.axvline(reference.scenario.impact_time_s, color="k", lw=0.5, ls=":")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[0].set_title(title, fontsize=10)
    axes[-1].set_xlabel(f"t [s]   (rebuild: {command})")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return peaks


def plot_torques(path: Path, untuned: RecordedRun, tuned: RecordedRun, gains, command: str) -> None:
    """Fig 9-style: per joint, τ_s (both runs) and τ_pre, and e_τ = τ_s − τ_pre zoomed on the impact."""
    plt = _pyplot()
    fig, axes = plt.subplots(N_JOINTS, 2, figsize=(12, 14))
    t_imp = untuned.scenario.impact_time_s
    for j in range(N_JOINTS):
        left, right = axes[j]
        for run, label, colour in ((untuned, "τ_s, no PID", "tab:red"), (tuned, "τ_s, tuned PID", "tab:blue")):
            traj = run.trajectory
            left.plot(traj.t, traj.spring_torque[:, j], lw=0.7, color=colour, label=label)
            right.plot(traj.t, 1e3 * (traj.spring_torque[:, j] - traj.tau_pre[:, j]), lw=0.7, color=colour,
                       label=label.replace("τ_s", "e_τ"))
        left.plot(untuned.trajectory.t, untuned.trajectory.tau_pre[:, j], lw=0.9, ls="--", color="k",
                  label="τ_pre")
        left.set_ylabel(f"joint {j + 1} [N·m]")
        right.set_ylabel("e_τ [N·mm]")
        right.set_xlim(max(0.0, t_imp - 0.2), min(untuned.trajectory.t[-1], t_imp + 1.0))
        for ax in (left, right):
            ax.axvline(t_imp, color="k", lw=0.5, ls=":")
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    axes[0, 1].legend(fontsize=7)
    axes[0, 0].set_title("spring torque τ_s and pre-applied torque τ_pre", fontsize=10)
    axes[0, 1].set_title(f"e_τ = τ_s − τ_pre around the impact; PID (Kp, Ki, Kd) = {format_values(gains)}", fontsize=10)
    axes[-1, 0].set_xlabel("t [s]")
    axes[-1, 1].set_xlabel(f"t [s]   (rebuild: {command})")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_convergence(path: Path, runs: list[dict], command: str) -> None:
    """Fig 7-style best-so-far J: the AFSA runs against their generations (left), every long run
    (`paper_long.long_run` results) against charged evaluations (right)."""
    plt = _pyplot()
    fig, (left, right) = plt.subplots(1, 2, figsize=(12, 4.5))
    for run in runs:
        label = f"{run['tuner']}, {run['form']} form"
        history = run["history"]
        if run["tuner"] == "afsa":
            per_generation = {h["generation"]: h["best_cost"] for h in history}  # a generation's last row is its best
            left.plot(list(per_generation), list(per_generation.values()), "-o", ms=3, label=label)
        right.step([h["evaluations"] for h in history], [h["best_cost"] for h in history], where="post", label=label)
    left.set_xlabel("AFSA generation (0 = the initial school)")
    left.set_ylabel("best-so-far J (1 = no PID)")
    right.set_xlabel(f"charged evaluations   (rebuild: {command})")
    for ax in (left, right):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("AFSA with the paper's settings (50 fish, visual 1, step 0.1) and CMA-ES, in-sample J", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
