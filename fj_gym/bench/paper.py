"""`fj-bench paper`: this model beside each figure and table of the source paper.

    fj-bench paper [--out results/paper] [--gains Kp,Ki,Kd] [--afsa-budget N] [--afsa-tries N] [--quick]

Writes, in --out:

| file | paper | what this model gives |
|---|---|---|
| fig3_deviation_before_control.png | Fig 3 | tool x/y/z deviation [mm] from the clearance-free run, c = 0.1, 0.25, 0.5 mm, backstepping alone (no PID) |
| fig9_spring_torque.png | Fig 9(b)-(g) | τ_s and τ_pre of joints 1-6 and e_τ = τ_s − τ_pre, without PID and with the tuned PID + adaptive control |
| fig9_amplitudes.csv | Fig 9 text | half peak-to-peak of e_τ after the impact [N·mm], beside the paper's |
| fig10_deviation_after_control.png | Fig 10 | as Fig 3, with the tuned PID |
| table2_modes.csv | Table 2 | motors-locked natural frequencies [Hz] (`fj_gym.analysis.modal`) |
| table4_deformation.csv | Table 4 | per joint: max spring deflection |θ − q| [mrad], journal eccentricity [mm], penetration [µm], peak contact force [N] |
| fig7_afsa_convergence.png/.csv | Fig 7 | best-so-far J of a short paper-settings AFSA run against generations |
| README.md | - | the point-by-point comparison |

Every simulated run is the `paper` task (c = 0.25 mm in every joint unless the
figure sweeps it; impact at 3 s of 5 s); `--quick` swaps in the 1-s `short`
task and a tiny AFSA budget, for tests.
"""
from __future__ import annotations

import csv
import importlib
import math
import re
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..constants import N_JOINTS, PAPER_GAINS, SWEEP_CLEARANCES_MM

REBUILD_COMMAND = "fj-bench paper"  # with the options the files were written with, see README.md
STUDY_FILE = Path("results/problem_study.md")
#: Fig 3 / Fig 10 clearances [mm]: the sweep's nonzero ones; 0 mm is the reference
FIGURE_CLEARANCES_MM = tuple(c for c in SWEEP_CLEARANCES_MM if c > 0)
DEFAULT_AFSA_BUDGET = 1200  # ~5 min at ~4 evaluations/s on 2 shared cores: the command stays under 10 min
#: Prey tries per behaviour. The paper does not give it; the MATLAB reference's 100 makes one generation cost
#: up to ~10,000 evaluations (1,000 did not finish generation 1 here), so a few generations need fewer tries.
DEFAULT_AFSA_TRIES = 3
QUICK_AFSA_BUDGET = 12
#: Fig 9 text: amplitudes of the torque fluctuation [N·mm] (None: not given).
PAPER_AMPLITUDE_BEFORE_NMM = "> 30 (largest joint)"
PAPER_AMPLITUDE_AFTER_NMM = ("≤ 1.2", "≤ 1.2", "0.1", "0.1", "0.08", "not given (\"basically unchanged\")")
#: Table 4 "maximum deformation of each stage" [mm], after control (orders 1-6).
PAPER_TABLE4_MM = (0.02, 0.03, 0.2, 0.97, 1.2, 1.5)
#: Table 2, the paper's maximum deformation of each mode [mm] (finite-element mode shapes).
PAPER_TABLE2_DEFORMATION_MM = (7.03, 7.13, 7.40, 7.56, 7.77, 7.89)


# ------------------------------------------------------------------ gains
def default_gains(study_file: Path = STUDY_FILE) -> tuple[tuple[float, float, float], str]:
    """The tuned (Kp, Ki, Kd): the "best (refined)" row of the problem study if present, else the paper's.

    Returns (gains, where they came from) — the second item is quoted in README.md.
    """
    try:
        text = Path(study_file).read_text()
    except OSError:
        text = ""
    match = re.search(r"\|\s*best \(refined\)\s*\(([^)]*)\)", text)
    if match:
        try:
            values = tuple(float(v) for v in match.group(1).split(","))
        except ValueError:
            values = ()
        if len(values) == 3 and all(math.isfinite(v) for v in values):
            return values, f'the "best (refined)" row of {study_file}'
    return tuple(float(g) for g in PAPER_GAINS), (f"the paper's (10, 23, 25) ({study_file} has no "
                                                  f'"best (refined)" row)')


def parse_gains(text: str) -> tuple[float, float, float]:
    """'Kp,Ki,Kd' → three finite floats (ValueError naming the problem)."""
    parts = [p.strip() for p in text.split(",")]
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        raise ValueError(f"--gains {text!r}: expected three numbers Kp,Ki,Kd") from None
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise ValueError(f"--gains {text!r}: expected three finite numbers Kp,Ki,Kd")
    return values


# ------------------------------------------------------------ recorded runs
@dataclass
class RecordedRun:
    """One closed-loop run with what the trajectory does not carry, sampled at every output row.

    deflection_rad (k, 6): spring deflection θ − q [rad]; eccentricity_m (k, 6): journal
    eccentricity |e| [m] (0 for ideal joints); penetration_m (k, 6): contact penetration [m]
    (0 when not in contact).
    """

    label: str
    scenario: object
    pid_gains: tuple | None
    trajectory: object
    deflection_rad: np.ndarray
    eccentricity_m: np.ndarray
    penetration_m: np.ndarray


def run_recorded(cases) -> list[RecordedRun]:
    """Simulate (label, scenario, pid_gains or None) cases in one batch, tick by tick.

    The batch advances one output row at a time (`advance_loops` up to a tick, as `run_episodes`
    with tick_end does), which is bitwise the same run as in one piece; between calls the state at
    that row's time is read for θ − q, the eccentricities and the penetrations.
    """
    from ..dynamics.arm_system import contact_state
    from ..sim.closed_loop import advance_loops, pid_gain_matrix, run_episodes, trajectory
    from ..task.episode import start_episode

    # numba.typed by name: a module whose source imports numba joins the key of fj_gym's numba
    # cache folder (fj_gym._numba_cache_dir), and editing this file must not recompile the package.
    typed = importlib.import_module("numba.typed")

    episodes = [start_episode(scenario) for _, scenario, _ in cases]
    pid = np.stack([pid_gain_matrix(g) if g is not None else np.zeros((6, 3)) for _, _, g in cases])
    pid_on = np.array([g is not None for _, _, g in cases])
    n_ticks = max(e.n_ticks for e in episodes)
    stride = int(episodes[0].state.ints[1])  # control ticks per output row
    samples = [([], [], []) for _ in episodes]

    def sample():
        for episode, (deflection, eccentricity, penetration) in zip(episodes, samples):
            if episode.done:
                continue
            system, x, v = episode.system, episode.state.x, episode.state.v
            n_link = system.parameters.chain.parent.shape[0]
            rev, ecc = system.parameters.rev_index, system.parameters.ecc_index
            deflection.append(x[n_link:n_link + N_JOINTS] - x[rev])
            e = np.zeros(N_JOINTS)
            for j in range(N_JOINTS):
                if ecc[j, 0] >= 0:
                    e[j] = math.hypot(x[ecc[j, 0]], x[ecc[j, 1]])
            eccentricity.append(e)
            penetration.append(np.maximum(contact_state(system, x, v)[:, 2], 0.0))

    # The typed Lists are built once: `run_episodes` rebuilds them per call, ~3 ms, which would
    # dominate thousands of one-row segments. They hold the episodes' own arrays, advanced in place.
    systems = typed.List([e.system for e in episodes])
    nominals = typed.List([e.nominal for e in episodes])
    states = typed.List([e.state for e in episodes])
    controller_gains = np.ascontiguousarray(np.stack([e.gains for e in episodes]))
    for tick in range(0, n_ticks + 1, stride):
        advance_loops(systems, nominals, controller_gains, pid, pid_on, states,
                      np.full(len(episodes), tick, dtype=np.int64))
        sample()
    run_episodes(episodes, pid, pid_on)
    runs = []
    for (label, scenario, gains), episode, arrays in zip(cases, episodes, samples):
        traj = trajectory(episode)
        k = len(traj.t)
        runs.append(RecordedRun(label, scenario, gains, traj, *(np.array(a)[:k] for a in arrays)))
    return runs


# --------------------------------------------------------------- analysis
def post_impact(traj, scenario) -> np.ndarray:
    """Mask of the samples at or after the impact."""
    return traj.t >= scenario.impact_time_s - 1e-9 * max(1.0, scenario.impact_time_s)


def torque_amplitudes_nmm(run: RecordedRun) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per joint [N·mm]: half peak-to-peak of e_τ over [t_impact, T]; of e_τ high-passed above
    5 Hz (the vibration part, the slow tracking part removed) over the same window; and of the
    high-passed e_τ before the impact, over [ramp end, t_impact) (the chatter the impact adds to)."""
    from ..task.metrics import torque_ripple, vibration_envelope

    traj = run.trajectory
    error = traj.spring_torque - traj.tau_pre
    ripple, _ = torque_ripple(error, traj.t, run.scenario.impact_time_s)
    vibration, _ = vibration_envelope(error, traj.t)
    window = post_impact(traj, run.scenario)
    vib = 0.5 * (vibration[window].max(axis=0) - vibration[window].min(axis=0))
    quiet = (traj.t >= run.scenario.ramp_s) & ~window
    pre = 0.5 * (vibration[quiet].max(axis=0) - vibration[quiet].min(axis=0))
    return 1e3 * ripple, 1e3 * vib, 1e3 * pre


def deviation_mm(run: RecordedRun, reference: RecordedRun) -> np.ndarray:
    """Tool deviation from the reference run (k, 3) [mm]."""
    k = min(len(run.trajectory.t), len(reference.trajectory.t))
    return 1e3 * (run.trajectory.tool_position[:k] - reference.trajectory.tool_position[:k])


# ------------------------------------------------------------------ plots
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
    axes[0, 1].set_title(f"e_τ = τ_s − τ_pre around the impact; PID (Kp, Ki, Kd) = {_fmt(gains)}", fontsize=10)
    axes[-1, 0].set_xlabel("t [s]")
    axes[-1, 1].set_xlabel(f"t [s]   (rebuild: {command})")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_afsa(path: Path, history: list[dict], command: str) -> None:
    """Fig 7-style best-so-far J against AFSA generations (and against charged evaluations)."""
    plt = _pyplot()
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4))
    generations = [h["generation"] for h in history]
    evaluations = [h["evaluations"] for h in history]
    best = [h["best_cost"] for h in history]
    per_generation = {g: b for g, b in zip(generations, best)}  # the last row of a generation is its best so far
    left.plot(list(per_generation), list(per_generation.values()), "-", color="tab:blue")
    left.plot(list(per_generation), list(per_generation.values()), "o", color="tab:red", ms=4)
    left.set_xlabel("AFSA generation (0 = the initial school)")
    left.set_ylabel("best-so-far J (1 = no PID)")
    left.grid(alpha=0.3)
    right.step(evaluations, best, where="post", color="tab:blue")
    right.set_xlabel(f"charged evaluations   (rebuild: {command})")
    right.grid(alpha=0.3)
    fig.suptitle("AFSA, paper settings (50 fish, visual 1, step 0.1), single-scenario J", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ------------------------------------------------------------------- AFSA
def run_afsa(scenario_name: str, budget: int, seed: int = 0, try_number: int = DEFAULT_AFSA_TRIES) -> dict:
    """An AFSA run with the paper's settings (50 fish, visual 1, step 0.1; `try_number` prey tries) on the
    single-scenario objective (`scenario_set=None`).

    Returns {"history": [{generation, evaluations, best_cost}], "best_gains", "best_cost",
    "paper_gains_cost", "wall_s"}; history has one row per tell (the last row of each generation
    is its best-so-far).
    """
    import fj_gym
    from optimizers import make

    problem = fj_gym.TuningProblem({"scenario": scenario_name}, budget=budget, seed=seed, scenario_set=None)
    tuner = make("afsa", bounds=problem.bounds, seed=seed, budget=budget, try_number=try_number)
    started = time.perf_counter()
    history, best_cost, best_gains = [], math.inf, None
    try:
        while not tuner.stop():
            remaining = problem.budget - problem.evaluations
            if remaining <= 0:
                break
            batch = tuner.ask()
            if batch.shape[0] == 0:
                break
            generation = int(tuner.generation)  # the batch's own generation: tell() may start the next
            keep = min(batch.shape[0], remaining)  # every new point is charged once; never overspend
            costs, _ = problem.evaluate(batch[:keep])
            tuner.tell(batch[:keep], costs)
            row = int(np.argmin(costs))
            if costs[row] < best_cost:
                best_cost, best_gains = float(costs[row]), batch[row].copy()
            history.append({"generation": generation, "evaluations": int(problem.evaluations),
                            "best_cost": best_cost})
            if keep < batch.shape[0]:
                break
        wall = time.perf_counter() - started
    finally:
        tuner.close()
    # J of the paper's gains on the same single scenario (a fresh problem: no budget is charged above)
    reference = fj_gym.TuningProblem({"scenario": scenario_name}, budget=2, seed=seed, scenario_set=None)
    costs, _ = reference.evaluate(np.array([PAPER_GAINS, np.zeros(3)], dtype=float))
    reference.close()
    problem.close()
    return {"history": history, "best_gains": best_gains, "best_cost": best_cost, "paper_gains_cost": float(costs[0]),
            "zero_gains_cost": float(costs[1]), "wall_s": wall, "budget": budget,
            "try_number": try_number}


# ----------------------------------------------------------------- output
def _fmt(values, digits: int = 2) -> str:
    return "(" + ", ".join(f"{v:.{digits}f}" for v in values) + ")"


def _span(values) -> str:
    """'a' or 'a to b' (one decimal)."""
    low, high = f"{min(values):.1f}", f"{max(values):.1f}"
    return low if low == high else f"{low} to {high}"


def _stiffness_text(stiffness) -> str:
    stiffness = np.asarray(stiffness, dtype=float)
    if np.allclose(stiffness, stiffness[0]):
        return f"{stiffness[0]:.3g} N·m/rad in every joint"
    return f"{stiffness.min():.3g}-{stiffness.max():.3g} N·m/rad"


def _write_csv(path: Path, header: list, rows: list, command: str) -> None:
    with open(path, "w", newline="") as handle:
        handle.write(f"# rebuild: {command}\n")
        writer = csv.writer(handle)
        writer.writerow(header)
        writer.writerows(rows)


def build_paper_report(out: Path, gains=None, gains_source: str | None = None, quick: bool = False,
                       afsa_budget: int | None = None, afsa_tries: int = DEFAULT_AFSA_TRIES, seed: int = 0, command: str = REBUILD_COMMAND,
                       log=print) -> list[Path]:
    """Simulate everything and write the figures, tables and README.md into `out`. Returns the files.

    gains: the tuned shared (Kp, Ki, Kd) (default `default_gains()`); quick: the `short` task
    and QUICK_AFSA_BUDGET instead of `paper` and DEFAULT_AFSA_BUDGET.
    """
    from ..analysis.modal import PAPER_TABLE2_HZ, modal_analysis
    from ..constants import DEMO_POSE
    from ..task.scenario import make_scenario, sweep_scenario_name

    started = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if gains is None:
        gains, gains_source = default_gains()
    gains = tuple(float(g) for g in gains)
    gains_source = gains_source or "--gains"
    base_name = "short" if quick else "paper"
    afsa_budget = afsa_budget or (QUICK_AFSA_BUDGET if quick else DEFAULT_AFSA_BUDGET)

    def scenario(clearance):
        if quick:
            return make_scenario("short", clearance_mm=clearance)
        return make_scenario(sweep_scenario_name(clearance))

    cases = []
    for pid, tag in ((None, "no PID"), (gains, "tuned PID")):
        for clearance in (0.0, *FIGURE_CLEARANCES_MM):
            cases.append((f"c = {clearance:g} mm, {tag}", scenario(clearance), pid))
    log(f"fj-bench paper: simulating {len(cases)} closed-loop runs of `{base_name}` ...")
    runs = run_recorded(cases)
    n = 1 + len(FIGURE_CLEARANCES_MM)
    untuned = dict(zip((0.0, *FIGURE_CLEARANCES_MM), runs[:n]))
    tuned = dict(zip((0.0, *FIGURE_CLEARANCES_MM), runs[n:]))
    diverged = [r.label for r in runs if r.trajectory.diverged]
    sim_wall = time.perf_counter() - started
    log(f"fj-bench paper: runs done in {sim_wall:.0f} s" + (f"; diverged: {diverged}" if diverged else ""))
    files = []

    # Fig 3 and Fig 10: tool deviation from the clearance-free run of the same controller.
    path = out / "fig3_deviation_before_control.png"
    before = plot_deviation(path, {c: untuned[c] for c in FIGURE_CLEARANCES_MM}, untuned[0.0],
                            f"Fig 3: tool deviation from the clearance-free run, backstepping alone (no PID), "
                            f"`{base_name}`", command)
    files.append(path)
    path = out / "fig10_deviation_after_control.png"
    after = plot_deviation(path, {c: tuned[c] for c in FIGURE_CLEARANCES_MM}, tuned[0.0],
                           f"Fig 10: tool deviation from the c = 0 run, tuned PID {_fmt(gains)} + "
                           f"backstepping", command)
    files.append(path)
    window_peaks = {}
    for name, group in (("no PID", untuned), ("tuned PID", tuned)):
        for c in FIGURE_CLEARANCES_MM:
            dev = deviation_mm(group[c], group[0.0])
            mask = post_impact(group[c].trajectory, group[c].scenario)[:dev.shape[0]]
            window_peaks[(name, c)] = (np.abs(dev).max(axis=0), np.abs(dev[mask]).max(axis=0),
                                       float(np.sqrt(np.mean(np.sum(dev ** 2, axis=1)))), dev.mean(axis=0))
    path = out / "fig3_fig10_deviation.csv"
    _write_csv(path, ["controller", "clearance_mm", "max_abs_x_mm", "max_abs_y_mm", "max_abs_z_mm",
                      "max_abs_x_after_impact_mm", "max_abs_y_after_impact_mm", "max_abs_z_after_impact_mm",
                      "rms_norm_mm", "mean_x_mm", "mean_y_mm", "mean_z_mm"],
               [[name, c, *np.round(whole, 5), *np.round(late, 5), round(rms, 5), *np.round(mean, 5)]
                for (name, c), (whole, late, rms, mean) in window_peaks.items()], command)
    files.append(path)

    # Fig 9: spring torque on the 0.25 mm task (= `paper`), without and with the tuned PID.
    path = out / "fig9_spring_torque.png"
    plot_torques(path, untuned[0.25], tuned[0.25], gains, command)
    files.append(path)
    ripple0, vib0, pre0 = torque_amplitudes_nmm(untuned[0.25])
    ripple1, vib1, pre1 = torque_amplitudes_nmm(tuned[0.25])
    path = out / "fig9_amplitudes.csv"
    _write_csv(path, ["joint", "ripple_no_pid_Nmm", "ripple_tuned_Nmm", "vibration_no_pid_Nmm",
                      "vibration_tuned_Nmm", "vibration_before_impact_no_pid_Nmm", "vibration_before_impact_tuned_Nmm",
                      "paper_before_Nmm", "paper_after_Nmm"],
               [[j + 1, round(ripple0[j], 3), round(ripple1[j], 3), round(vib0[j], 3), round(vib1[j], 3),
                 round(pre0[j], 3), round(pre1[j], 3),
                 PAPER_AMPLITUDE_BEFORE_NMM if j == 0 else "", PAPER_AMPLITUDE_AFTER_NMM[j]] for j in range(N_JOINTS)],
               command)
    files.append(path)

    # Table 2: modal frequencies of the plant arm (c = 0.25 mm; the clearances do not enter the modes).
    arm = untuned[0.25].scenario.arm()
    modes_task = modal_analysis(arm, untuned[0.25].scenario.q0)
    modes_demo = modal_analysis(arm, np.asarray(DEMO_POSE))
    path = out / "table2_modes.csv"
    _write_csv(path, ["mode", "this_model_task_pose_Hz", "dominant_joint_task_pose", "this_model_demo_pose_Hz",
                      "paper_Hz", "paper_max_deformation_mm"],
               [[k + 1, round(float(modes_task.frequencies_hz[k]), 2),
                 int(np.argmax(np.abs(modes_task.mode_shapes[:, k]))) + 1,
                 round(float(modes_demo.frequencies_hz[k]), 2), float(PAPER_TABLE2_HZ[k]),
                 PAPER_TABLE2_DEFORMATION_MM[k]] for k in range(N_JOINTS)], command)
    files.append(path)

    # Table 4: maximum deformation per joint on the 0.25 mm task.
    deformation = {}
    for name, run in (("no PID", untuned[0.25]), ("tuned PID", tuned[0.25])):
        mask = post_impact(run.trajectory, run.scenario)[:run.deflection_rad.shape[0]]
        deformation[name] = dict(
            deflection_mrad=1e3 * np.abs(run.deflection_rad).max(axis=0),
            deflection_after_mrad=1e3 * np.abs(run.deflection_rad[mask]).max(axis=0),
            eccentricity_mm=1e3 * run.eccentricity_m.max(axis=0),
            penetration_um=1e6 * run.penetration_m.max(axis=0),
            peak_force_N=np.asarray(run.trajectory.peak_contact_force, dtype=float),
            contact_events=np.asarray(run.trajectory.contact_events))
    path = out / "table4_deformation.csv"
    header = ["joint", "stiffness_Nm_per_rad", "clearance_mm"]
    for name in deformation:
        tag = name.replace(" ", "_")
        header += [f"max_deflection_mrad_{tag}", f"max_deflection_after_impact_mrad_{tag}",
                   f"max_eccentricity_mm_{tag}", f"max_penetration_um_{tag}", f"peak_contact_force_N_{tag}"]
    header += ["paper_table4_mm"]
    rows = []
    for j in range(N_JOINTS):
        row = [j + 1, float(arm.stiffness[j]), round(1e3 * float(arm.clearance[j]), 4)]
        for d in deformation.values():
            row += [round(float(d["deflection_mrad"][j]), 4), round(float(d["deflection_after_mrad"][j]), 4),
                    round(float(d["eccentricity_mm"][j]), 5), round(float(d["penetration_um"][j]), 3),
                    round(float(d["peak_force_N"][j]), 1)]
        rows.append(row + [PAPER_TABLE4_MM[j]])
    _write_csv(path, header, rows, command)
    files.append(path)

    # Fig 7: a short AFSA run with the paper's settings on the single-scenario objective.
    log(f"fj-bench paper: AFSA (paper settings) on `{base_name}`, {afsa_budget} evaluations ...")
    afsa = run_afsa(base_name, afsa_budget, seed, afsa_tries)
    path = out / "fig7_afsa_convergence.png"
    plot_afsa(path, afsa["history"], command)
    files.append(path)
    path = out / "fig7_afsa_convergence.csv"
    _write_csv(path, ["generation", "evaluations", "best_cost"],
               [[h["generation"], h["evaluations"], round(h["best_cost"], 6)] for h in afsa["history"]], command)
    files.append(path)
    log(f"fj-bench paper: AFSA done in {afsa['wall_s']:.0f} s")

    total_wall = time.perf_counter() - started
    path = out / "README.md"
    path.write_text(readme_text(
        command=command, base_name=base_name, gains=gains, gains_source=gains_source, quick=quick, runs=runs,
        untuned=untuned, before=window_peaks, ripple=(ripple0, ripple1), vibration=(vib0, vib1, pre0, pre1), modes=(modes_task, modes_demo),
        deformation=deformation, arm=arm, afsa=afsa, sim_wall=sim_wall, total_wall=total_wall))
    files.append(path)
    return files


def readme_text(*, command, base_name, gains, gains_source, quick, runs, untuned, before, ripple, vibration, modes,
                deformation, arm, afsa, sim_wall, total_wall) -> str:
    """README.md of the folder: each paper figure/table beside what this model gives, from the numbers above."""
    from ..analysis.modal import PAPER_TABLE2_HZ

    ripple0, ripple1 = ripple
    vib0, vib1, pre0, pre1 = vibration
    modes_task, modes_demo = modes
    lines = [
        "# The paper's figures and tables beside this model",
        "",
        f"Rebuild every file here with `{command}` ({total_wall:.0f} s on the machine that wrote it; "
        f"{sim_wall:.0f} s of it the eight closed-loop runs).",
        "",
        "This model is **not tuned to reproduce the paper**: the arm is the paper's Table 1 data with its "
        "repairs (docs/model.md), the joint springs, motors and contact law are documented assumptions, and the "
        "paper does not give its trajectory or impact, so the task is fj-gym's own "
        f"(`{base_name}`: {'a 1-s test task, --quick' if quick else 'c = 0.25 mm in every joint, impact 200 N at 3 s of 5 s'}). "
        "The numbers below are what this model gives, not a reproduction.",
        "",
        f"Tuned PID gains (Kp, Ki, Kd) = {_fmt(gains)}, shared by the six joints: {gains_source}. "
        "They enter the PID on the backstepping's torque demand with the scales κ of `fj_gym.analysis.pid_scales` "
        "(docs/control-and-cost.md), so they are not numerically the paper's gains.",
        "",
    ]
    if any(r.trajectory.diverged for r in runs):
        lines += ["**Diverged runs:** " + ", ".join(f"{r.label} (at {r.trajectory.diverged_at_s:.3f} s)"
                                                  for r in runs if r.trajectory.diverged), ""]
    # Fig 3 / Fig 10
    lines += [
        "## Fig 3 and Fig 10: tool deviation before and after control",
        "",
        "![Fig 3](fig3_deviation_before_control.png)",
        "![Fig 10](fig10_deviation_after_control.png)",
        "",
        "The paper plots the displacement of the sixth joint (the end of the arm) for several clearances, "
        "before (Fig 3) and after (Fig 10) control, against the ideal joint. Here: the tool point's x/y/z "
        "deviation [mm] from the clearance-free (c = 0) run *of the same controller*, for c = 0.1, 0.25 and "
        "0.5 mm in every joint. \"Before control\" is the adaptive backstepping alone (no PID torque loop): "
        "the arm cannot run open loop, so this is the paper's \"without torque control\" case as this model "
        "has it. \"After control\" adds the tuned PID. Peak |deviation| [mm] (whole run / after the impact), "
        "from `fig3_fig10_deviation.csv`:",
        "",
        "| clearance [mm] | no PID: x, y, z | tuned PID: x, y, z | RMS ‖dev‖ no PID → PID [mm] |",
        "|---|---|---|---|",
    ]
    for c in FIGURE_CLEARANCES_MM:
        w0, l0, r0, _ = before[("no PID", c)]
        w1, l1, r1, _ = before[("tuned PID", c)]
        lines.append(f"| {c:g} | {_fmt(w0, 3)} / {_fmt(l0, 3)} | {_fmt(w1, 3)} / {_fmt(l1, 3)} "
                     f"| {r0:.4f} → {r1:.4f} |")
    rms_before = [before[("no PID", c)][2] for c in FIGURE_CLEARANCES_MM]
    rms_change = [100.0 * (before[("tuned PID", c)][2] / before[("no PID", c)][2] - 1.0) for c in FIGURE_CLEARANCES_MM]
    peak_per_clearance = [before[("no PID", c)][0].max() / c for c in FIGURE_CLEARANCES_MM]
    z_offset_per_clearance = [before[("no PID", c)][3][2] / c for c in FIGURE_CLEARANCES_MM]
    grows = all(a <= b for a, b in zip(rms_before, rms_before[1:]))
    clearances = ", ".join(f"{c:g}" for c in FIGURE_CLEARANCES_MM)
    lines += [
        "",
        f"- Paper (Fig 3): the larger the clearance, the larger the displacement. This model: the RMS deviation "
        f"{'grows' if grows else 'does not grow monotonically'} with the clearance "
        f"({', '.join(f'{r:.3f}' for r in rms_before)} mm for c = {clearances} mm), about in proportion: the peak "
        f"deviation is {_span(peak_per_clearance)} times c, and z carries a steady "
        f"offset of {_span(z_offset_per_clearance)} times c (mean z "
        "deviation; the journals sit in their bearings under the arm's weight), with the impact at "
        f"{untuned[0.25].scenario.impact_time_s:g} s as a short spike.",
        f"- Paper (Fig 10): after control the curves lie closer to the ideal joint's, whatever the clearance. "
        f"This model: the tuned PID changes the RMS deviation by "
        f"{', '.join(f'{r:+.1f}%' for r in rms_change)} (c = {clearances} mm), i.e. "
        f"{'not measurably' if max(abs(r) for r in rms_change) < 2.0 else 'somewhat'}: the deviation is the "
        "journals' free play within c, amplified by the lever arms to the tool, and the torque loop acts on the "
        "spring torque, not on where the journals sit.",
        "",
    ]
    # Fig 9
    lines += [
        "## Fig 9: spring torque against the pre-applied torque, joints 1-6",
        "",
        "![Fig 9](fig9_spring_torque.png)",
        "",
        "The paper (Fig 9(b)-(g) and its text) reports the torque fluctuation after the impact: more than 30 N·mm "
        "without torque control, and with it at most 1.2 N·mm (joints 1-2), 0.1, 0.1 and 0.08 N·mm (joints 3, 4, "
        "5); joint 6 \"basically unchanged\". Here, on the c = 0.25 mm task: *ripple* = half peak-to-peak of "
        "e_τ = τ_s − τ_pre over [t_impact, T] (the cost's A_j), and *vibration* = half peak-to-peak of e_τ "
        "high-passed above 5 Hz over the same window (the impact and chatter part, without the slow tracking "
        "part); and the same vibration amplitude *before* the impact, over [end of the ramp-in, t_impact), "
        "the clearance chatter at the load reversals that the impact adds to. All in N·mm "
        "(`fig9_amplitudes.csv`):",
        "",
        "| joint | ripple no PID | ripple tuned PID | vibration no PID | vibration tuned PID "
        "| before impact no PID / PID | paper before | paper after |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for j in range(N_JOINTS):
        lines.append(f"| {j + 1} | {ripple0[j]:.1f} | {ripple1[j]:.1f} | {vib0[j]:.1f} | {vib1[j]:.1f} "
                     f"| {pre0[j]:.1f} / {pre1[j]:.1f} "
                     f"| {PAPER_AMPLITUDE_BEFORE_NMM if j == 0 else ''} | {PAPER_AMPLITUDE_AFTER_NMM[j]} |")
    ratio = ripple1 / np.maximum(ripple0, 1e-12)
    lines += [
        "",
        f"- Before control: the largest ripple is {ripple0.max():.0f} N·mm (joint {int(np.argmax(ripple0)) + 1}); "
        f"the paper's \"> 30 N·mm\" holds {'here too' if ripple0.max() > 30 else 'not here'}.",
        f"- After control: the tuned PID changes the ripple by a factor {ratio.min():.2f}-{ratio.max():.2f} per "
        f"joint (largest after: {ripple1.max():.0f} N·mm). The paper's reduction to ≤ 1.2 N·mm (25× or more) is "
        f"{'reached' if ripple1.max() <= 1.2 else 'not reached'}: on this arm the impact pulse and the clearance "
        "chatter at each load reversal put N·m-level, not N·mm-level, fluctuations into the springs, and a PID on "
        "the torque demand with the paper's gain box cannot remove them (docs/findings.md).",
        "",
    ]
    # Table 2
    lines += [
        "## Table 2: natural frequencies",
        "",
        "`fj_gym.analysis.modal.modal_analysis`: rigid links on the joint springs, motors locked, linearised with the "
        "gravity stiffness, at the task's centre pose q0 and at the demo pose (docs/model.md). The paper's "
        "come from a finite-element model with flexible links (`table2_modes.csv`):",
        "",
        "| mode | this model, task pose [Hz] | this model, demo pose [Hz] | paper [Hz] | paper max deformation [mm] |",
        "|---|---|---|---|---|",
    ]
    for k in range(N_JOINTS):
        lines.append(f"| {k + 1} | {modes_task.frequencies_hz[k]:.2f} | {modes_demo.frequencies_hz[k]:.2f} "
                     f"| {PAPER_TABLE2_HZ[k]:.2f} | {PAPER_TABLE2_DEFORMATION_MM[k]:.2f} |")
    lines += [
        "",
        f"- The lowest mode here is {modes_task.frequencies_hz[0]:.2f} Hz against the paper's 1.95 Hz, the "
        f"highest {modes_task.frequencies_hz[5]:.1f} Hz against 81.41 Hz: the joint stiffness "
        f"({_stiffness_text(arm.stiffness)}) is an assumption (harmonic-drive "
        "range), not fitted to Table 2; `fj_gym.analysis.modal.calibrate_stiffness` can fit it, at stiffnesses outside "
        "that range. The paper's repeated 1.95 Hz pair and its \"maximum deformation\" column (a finite-element "
        "mode-shape amplitude) have no counterpart in a rigid-link model; mode shapes here are normalised to a "
        "unit largest entry.",
        "",
    ]
    # Table 4
    lines += [
        "## Table 4: maximum deformation per joint",
        "",
        "The paper's Table 4 (\"maximum deformation of each stage\", after control) lists 0.02, 0.03, 0.2, "
        "0.97, 1.2 and 1.5 mm for orders 1-6 without saying what is measured; by its place after Table 2 it is "
        "probably the finite-element deformation, per mode or per joint. This model has rigid links, so its "
        "deformations are the joints': the spring deflection |θ − q| (motor-side angle through the gear minus "
        "link angle), the journal eccentricity |e| (≤ c while the journal floats, > c in contact) and the contact "
        "penetration |e| − c, sampled every 1 ms, plus the peak contact force over every integrator step. "
        "c = 0.25 mm task (`table4_deformation.csv`):",
        "",
        "| joint | max \\|θ − q\\| [mrad] no PID → PID | after impact [mrad] no PID → PID | max \\|e\\| [mm] no PID → PID "
        "| max penetration [µm] no PID → PID | peak contact force [N] no PID → PID | paper [mm] |",
        "|---|---|---|---|---|---|---|",
    ]
    d0, d1 = deformation["no PID"], deformation["tuned PID"]
    for j in range(N_JOINTS):
        lines.append(
            f"| {j + 1} | {d0['deflection_mrad'][j]:.3f} → {d1['deflection_mrad'][j]:.3f} "
            f"| {d0['deflection_after_mrad'][j]:.3f} → {d1['deflection_after_mrad'][j]:.3f} "
            f"| {d0['eccentricity_mm'][j]:.4f} → {d1['eccentricity_mm'][j]:.4f} "
            f"| {d0['penetration_um'][j]:.2f} → {d1['penetration_um'][j]:.2f} "
            f"| {d0['peak_force_N'][j]:.0f} → {d1['peak_force_N'][j]:.0f} | {PAPER_TABLE4_MM[j]} |")
    lower = int(np.sum(d1["deflection_after_mrad"] < d0["deflection_after_mrad"]))
    change = 100.0 * (d1["deflection_after_mrad"] / np.maximum(d0["deflection_after_mrad"], 1e-12) - 1.0)
    lines += [
        "",
        f"- The paper: deformations after control are \"significantly reduced\". This model: the post-impact "
        f"spring deflection is lower with the tuned PID in {lower} of 6 joints; it changes by "
        f"{', '.join(f'{c:+.1f}%' for c in change)} (joints 1-6). The deflection is set mostly by "
        "the torque the spring carries (τ_pre / k, gravity and inertia), which no controller can remove while "
        "it tracks x_d; the penetration (µm) is set by the contact stiffness.",
        "",
    ]
    # Fig 7
    history = afsa["history"]
    generations = history[-1]["generation"] if history else 0
    school = [h["best_cost"] for h in history if h["generation"] == 0]
    school_best = school[-1] if school else math.inf
    lines += [
        "## Fig 7: AFSA convergence",
        "",
        "![Fig 7](fig7_afsa_convergence.png)",
        "",
        "The paper: AFSA with 50 fish, visual 1, step 0.1, box Kp ∈ [−20, 20], Ki, Kd ∈ [−30, 30], converges to "
        "(10, 23, 25); its Fig 7 shows the best objective against iterations (it gives neither the budget nor "
        "the objective's values). Here: the same settings (`optimizers` tuner `afsa`) with "
        f"try_number = {afsa['try_number']} prey tries (the paper gives none; with the MATLAB reference's 100 a "
        f"generation of 50 fish can cost up to 50 × (2·100 + 4) = {50 * (2 * 100 + 4):,} evaluations), on the "
        "single-scenario "
        f"objective (`fj_gym.TuningProblem(scenario_set=None)`, the paper's procedure: one `{base_name}` episode "
        "per candidate, J = 1 is no PID), with a deliberately small budget so that the whole command fits "
        f"10 minutes: **{afsa['budget']} evaluations, the budget ends in generation {generations} (0 = the initial school)**, "
        f"{afsa['wall_s']:.0f} s (`fig7_afsa_convergence.csv`).",
        "",
        f"- Best J found: {afsa['best_cost']:.4f} at {_fmt(afsa['best_gains'])}; on the same episode the "
        f"paper's (10, 23, 25) scores {afsa['paper_gains_cost']:.4f} and no PID {afsa['zero_gains_cost']:.4f}.",
        f"- The initial school of 50 reaches {school_best:.4f}; the generations after it "
        f"{'improve it to ' + format(afsa['best_cost'], '.4f') if afsa['best_cost'] < school_best else 'do not improve it'}. "
        "With step 0.1 in a box 40-60 wide a fish moves at most 0.1 per behaviour, so over a few generations "
        "the school stays near its random start. A longer run (`python scripts/afsa_paper.py`, results/afsa_paper.md) and the equal-budget "
        "benchmark (`fj-bench run`, results/bench/) are where the tuners are compared. "
        "The best gains of one episode are not the validated best: J of a single episode is noisy at the "
        "few-% level (docs/findings.md).",
        "",
    ]
    return "\n".join(lines)
