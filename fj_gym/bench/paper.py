"""`fj-bench paper`: this model beside each figure and table of the source paper.

    fj-bench paper [--out results/paper] [--gains Kp,Ki,Kd] [--afsa-budget N] [--afsa-tries N] [--quick]
                   [--pid-form {scaled,raw}] [--pid-reference {demand,pre}]
                   [--afsa-objective {single,train}] [--heldout-draws N]

Writes, in --out:

| file | paper | what this model gives |
|---|---|---|
| fig3_deviation_before_control.png | Fig 3 | tool x/y/z deviation [mm] from the clearance-free run, c = 0.1, 0.25, 0.5 mm, backstepping alone (no PID) |
| fig9_spring_torque.png | Fig 9(b)-(g) | τ_s and τ_pre of joints 1-6 and e_τ = τ_s − τ_pre, without PID and with the tuned PID + adaptive control |
| fig9_amplitudes.csv | Fig 9 text | half peak-to-peak of e_τ after the impact [N·mm], beside the paper's |
| fig10_deviation_after_control.png | Fig 10 | as Fig 3, with the tuned PID |
| table2_modes.csv | Table 2 | motors-locked natural frequencies [Hz] (`fj_gym.analysis.modal`) |
| table4_deformation.csv | Table 4 | per joint: max spring deflection |θ − q| [mrad], journal eccentricity [mm], penetration [µm], peak contact force [N] |
| fig7_afsa_convergence.png/.csv | Fig 7 | best-so-far J of the paper-settings AFSA and of CMA-ES, both forms, at --afsa-budget evaluations |
| long/<tuner>-<form>.jsonl | - | every simulated evaluation of those runs (`paper_long`): a rerun resumes from them |
| paper_results.json | Figs 3, 9, 10, Tables 2, 4, Fig 7 | the held-out panels (`paper_heldout`, both forms, c = 0.1, 0.25, 0.5 mm, mean ± SE), Table 2 with the calibrated stiffness, the long runs |
| README.md | - | the claims table (`paper_claims`), the held-out tables, the point-by-point comparison |

Every simulated run is the `paper` task (c = 0.25 mm in every joint unless the
figure sweeps it; impact at 3 s of 5 s); `--quick` swaps in the 1-s `short`
task, a tiny tuner budget and 2 held-out draws, for tests. The recorded runs and
figures are single episodes; every number the claims rest on is a held-out mean
± SE (`paper_results.json`), in both controller forms whatever --pid-form says,
with each form's own AFSA incumbent as its tuned gains. `--pid-form raw --pid-reference pre` runs
every simulated run (the recorded runs and the Fig 7 AFSA objective) with the
paper's PID form, u = κ(Kp e + Ki Σe + Kd Δe) on e = τ_pre − τ_s, instead of the
default scaled form on e = τ_d − τ_s; without --gains the tuned gains are then
the paper's (10, 23, 25), since the study's tuned gains belong to the default form.
Each J is normalised by the same no-PID run whatever the form.

The runs are simulated in `fj_gym.bench.paper_runs`, drawn in `fj_gym.bench.paper_plots`;
this module writes the files.
"""
from __future__ import annotations

import csv
import json
import math
import re
import time
from pathlib import Path

import numpy as np

from ..constants import N_JOINTS, PAPER_GAINS, SWEEP_CLEARANCES_MM
from .paper_claims import claims_table
from .paper_heldout import (FORMS, GAIN_LABELS, HELDOUT_DRAWS, QUICK_HELDOUT_DRAWS, SAMPLE_ROWS, cell,
                            heldout_panels)
from .paper_long import DEFAULT_AFSA_TRIES, LONG_TUNERS, long_run
from .paper_plots import format_values, plot_convergence, plot_deviation, plot_torques
from .paper_runs import deviation_mm, post_impact, run_recorded, torque_amplitudes_nmm

REBUILD_COMMAND = "fj-bench paper"  # with the options the files were written with, see README.md
STUDY_FILE = Path("results/problem_study.md")
#: Fig 3 / Fig 10 clearances [mm]: the sweep's nonzero ones; 0 mm is the reference
FIGURE_CLEARANCES_MM = tuple(c for c in SWEEP_CLEARANCES_MM if c > 0)
#: Evaluations of each long run by default: 4 runs (AFSA, CMA-ES × 2 forms) of ~5 min each on 2 shared cores;
#: the paper's 5,000 is `--afsa-budget 5000` (docs/paper.md).
DEFAULT_AFSA_BUDGET = 1200
QUICK_AFSA_BUDGET = 12
#: Held-out draws of each long run's incumbent with --quick (the default: TuningProblem's 128).
QUICK_VALIDATION_DRAWS = 2
#: --quick reads the runs' state every 10 ms: a smoke run, where the per-read overhead dominates.
QUICK_SAMPLE_ROWS = 10
PAPER_FORM = "paper"  # the key of the paper's form (raw, pre) in paper_heldout.FORMS
#: What `fj-bench paper` writes for the claims table and the held-out tables to be read from.
RESULTS_FILE = "paper_results.json"
#: Fig 9 text: amplitudes of the torque fluctuation [N·mm] (None: not given).
PAPER_AMPLITUDE_BEFORE_NMM = "> 30 (largest joint)"
PAPER_AMPLITUDE_AFTER_NMM = ("≤ 1.2", "≤ 1.2", "0.1", "0.1", "0.08", "not given (\"basically unchanged\")")
#: Table 4 "maximum deformation of each stage" [mm], after control (orders 1-6).
PAPER_TABLE4_MM = (0.02, 0.03, 0.2, 0.97, 1.2, 1.5)
#: Table 2, the paper's maximum deformation of each mode [mm] (finite-element mode shapes).
PAPER_TABLE2_DEFORMATION_MM = (7.03, 7.13, 7.40, 7.56, 7.77, 7.89)


# ------------------------------------------------------------------ gains
def controller_form(pid_form: str | None = None, pid_reference: str | None = None):
    """The `ControllerGains` of every run of the report: the default, in `pid_form` and
    `pid_reference` where given (the env's keywords; ValueError naming the keyword and the allowed
    values)."""
    from ..envs.options import controller_gains
    from ..task.episode import DEFAULT_CONTROLLER_GAINS

    return controller_gains(DEFAULT_CONTROLLER_GAINS.pid_form if pid_form is None else pid_form,
                            DEFAULT_CONTROLLER_GAINS.pid_reference if pid_reference is None else pid_reference)


def is_default_form(controller) -> bool:
    """True when `controller` has the default PID form and error reference."""
    from ..task.episode import DEFAULT_CONTROLLER_GAINS

    return (controller.pid_form, controller.pid_reference) == (DEFAULT_CONTROLLER_GAINS.pid_form,
                                                               DEFAULT_CONTROLLER_GAINS.pid_reference)


def default_gains(study_file: Path = STUDY_FILE, controller=None) -> tuple[tuple[float, float, float], str]:
    """The tuned (Kp, Ki, Kd): the "best (refined)" row of the problem study if present, else the paper's.

    The study tunes the default PID form: with another `controller` form (e.g. the paper's raw
    form) they are the paper's (10, 23, 25). Returns (gains, where they came from) — the second
    item is quoted in README.md.
    """
    if controller is not None and not is_default_form(controller):
        return tuple(float(g) for g in PAPER_GAINS), (f"the paper's (10, 23, 25) ({study_file} tunes the default "
                                                      f"PID form, not pid_form={controller.pid_form!r}, "
                                                      f"pid_reference={controller.pid_reference!r})")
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


# ----------------------------------------------------------------- output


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
                       log=print, pid_form: str | None = None, pid_reference: str | None = None,
                       afsa_objective: str = "single", heldout_draws: int | None = None) -> list[Path]:
    """Simulate everything and write the figures, tables and README.md into `out`. Returns the files.

    Long: one pass through the paper's items in the order of the README it writes (the recorded
    runs, Fig 3/10, Fig 9, Tables 2 and 4, Fig 7), each writing its file from the runs before it;
    the simulating is `paper_runs`, the drawing `paper_plots`.

    gains: the tuned shared (Kp, Ki, Kd) (default `default_gains(controller=...)`); quick: the
    `short` task and QUICK_AFSA_BUDGET instead of `paper` and DEFAULT_AFSA_BUDGET; pid_form,
    pid_reference: the controller's PID form for every recorded run (`controller_form`; None: the
    default); afsa_objective: the long runs' objective (`paper_long.OBJECTIVES`); heldout_draws:
    draws per held-out panel cell (default HELDOUT_DRAWS, QUICK_HELDOUT_DRAWS with quick).
    """
    from ..analysis.modal import PAPER_TABLE2_HZ, modal_analysis
    from ..constants import DEMO_POSE
    from ..task.scenario import make_scenario, sweep_scenario_name

    from .runner import provenance

    started = time.perf_counter()
    source = provenance()  # before this run writes its files, which may be tracked ones
    controller = controller_form(pid_form, pid_reference)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if gains is None:
        gains, gains_source = default_gains(controller=controller)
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
    sample_rows = QUICK_SAMPLE_ROWS if quick else 1  # the single-episode tables read every row
    runs = run_recorded(cases, controller, sample_every=sample_rows)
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
                           f"Fig 10: tool deviation from the c = 0 run, tuned PID {format_values(gains)} + "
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
        mask = post_impact(run.trajectory, run.scenario)[::sample_rows][:run.deflection_rad.shape[0]]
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

    # Fig 7 and the tuned gains: the paper-settings AFSA and CMA-ES in both forms (resumable logs).
    long_runs = run_long(out, base_name, afsa_budget, seed, afsa_tries, afsa_objective,
                         QUICK_VALIDATION_DRAWS if quick else None, log)
    afsa = next(r for r in long_runs if (r["tuner"], r["form"]) == ("afsa", PAPER_FORM))
    path = out / "fig7_afsa_convergence.png"
    plot_convergence(path, long_runs, command)
    files.append(path)
    path = out / "fig7_afsa_convergence.csv"
    _write_csv(path, ["tuner", "form", "generation", "evaluations", "best_cost"],
               [[r["tuner"], r["form"], h["generation"], h["evaluations"], round(h["best_cost"], 6)]
                for r in long_runs for h in r["history"]], command)
    files.append(path)

    # Fig 3, 9, 10 and Table 4 held out, both forms; Table 2 with the calibrated stiffness; the claims.
    tuned_gains = {form: next(r["best_gains"] for r in long_runs if (r["tuner"], r["form"]) == ("afsa", form))
                   for form in FORMS}
    heldout = heldout_panels(tuned_gains, FIGURE_CLEARANCES_MM,
                             heldout_draws or (QUICK_HELDOUT_DRAWS if quick else HELDOUT_DRAWS), base_name, log,
                             QUICK_SAMPLE_ROWS if quick else SAMPLE_ROWS)
    results = {"command": command, "heldout": heldout, "modes": table2_modes(arm, untuned[0.25].scenario.q0),
               "long": [{k: v for k, v in r.items() if k != "history"} for r in long_runs]}
    path = out / RESULTS_FILE
    path.write_text(json.dumps(results, indent=1) + "\n")
    files.append(path)

    total_wall = time.perf_counter() - started
    path = out / "README.md"
    text = readme_text(
        command=command, base_name=base_name, gains=gains, gains_source=gains_source, quick=quick, runs=runs,
        controller=controller,
        untuned=untuned, before=window_peaks, ripple=(ripple0, ripple1), vibration=(vib0, vib1, pre0, pre1), modes=(modes_task, modes_demo),
        deformation=deformation, arm=arm, afsa=afsa, sim_wall=sim_wall, total_wall=total_wall,
        commit=f"Commit {source.git_commit} (dirty tree: {source.git_dirty}).")
    # the tables are generated from the results file as written, not from the runs in memory
    path.write_text(with_paper_results(text, json.loads((out / RESULTS_FILE).read_text())))
    files.append(path)
    return files


def run_long(out: Path, base_name: str, budget: int, seed: int, afsa_tries: int, objective: str,
             validation_size: int | None, log=print) -> list[dict]:
    """The long runs (`paper_long`): every tuner of LONG_TUNERS in every form of FORMS, paper form first."""
    runs = []
    for tuner in LONG_TUNERS:
        settings = {"try_number": afsa_tries} if tuner == "afsa" else {}
        for form in sorted(FORMS, key=lambda name: name != PAPER_FORM):
            runs.append(long_run(out, tuner, form, base_name, budget, seed, objective, validation_size, settings, log))
    return runs


def table2_modes(arm, q0) -> dict:
    """Table 2 beside this model: the motors-locked frequencies [Hz] at pose q0 [rad] with the default
    stiffness and with the stiffness calibrated to the paper's at q0 (`analysis.modal.calibrate_stiffness`)."""
    from ..analysis.modal import PAPER_TABLE2_HZ, calibrate_stiffness, modal_analysis

    modes_task = modal_analysis(arm, q0)
    calibrated_arm, calibrated = calibrate_stiffness(arm, q0=q0)
    k = np.asarray(calibrated_arm.stiffness, dtype=float)
    return {"paper_hz": [float(f) for f in PAPER_TABLE2_HZ],
            "default_hz": [float(f) for f in modes_task.frequencies_hz],
            "calibrated_hz": [float(f) for f in calibrated.frequencies_hz],
            "default_stiffness_Nm_per_rad": [float(v) for v in arm.stiffness],
            "calibrated_stiffness_Nm_per_rad": [float(v) for v in k],
            "calibrated_stiffness_range": f"{k.min():.3g}-{k.max():.3g} N·m/rad"}


#: The held-out tables of README.md: (title, metric, per joint?, digits, unit, the paper's value).
HELDOUT_TABLES = (
    ("Fig 3 / Fig 10: RMS tool deviation from the draw's clearance-free run", "tool_rms_mm", False, 4, "mm",
     "grows with c before control; closer to ideal after"),
    ("Fig 9: largest joint's torque ripple (half peak-to-peak of τ_s − τ_pre after the impact)", "ripple_Nmm", True, 4,
     "N·mm", "> 30 before; ≤ 1.2 after"),
    ("Fig 9: worst joint's settling time after the impact", "settling_max_s", False, 3, "s", "within 1 s"),
    ("Table 4: largest joint's max spring deflection |θ − q| after the impact", "deflection_mrad", True, 4, "mrad",
     "0.02-1.5 mm (quantity not given)"),
    ("J (1 = no PID)", "cost", False, 4, "-", "-"),
)


def _heldout_value(metrics, name, per_joint) -> str:
    entry = metrics[name]
    if per_joint:
        means = np.array([np.nan if m is None else m for m in entry["mean"]])
        if not np.any(np.isfinite(means)):
            return "n/a"
        j = int(np.nanargmax(means))
        return f"{means[j]:.4g} ± {entry['se'][j]:.2g} (j{j + 1})"
    return "n/a" if entry["mean"] is None else f"{entry['mean']:.4g} ± {entry['se']:.2g}"


def heldout_section(results: dict) -> list[str]:
    """README lines: each held-out table, rows (clearance, gains), columns paper / paper form / default form."""
    heldout = results["heldout"]
    lines = ["## Both controller forms side by side (held out)", "",
             f"Mean ± SE over {heldout['n_draws']} held-out draws per cell (`fj_gym.bench.paper_heldout`; the "
             "validation set around each clearance: impact time, direction and per-joint clearance ×U(0.8, 1.2) "
             "drawn), base task `" + heldout["base"] + "`. *Paper form*: `pid_form=\"raw\", pid_reference=\"pre\"`; "
             "*default form*: scaled PID on τ_d − τ_s. *tuned*: each form's own fish-swarm incumbent "
             + ", ".join(f"{form} {format_values(g['tuned'])}" for form, g in heldout["gains"].items())
             + f". No PID is the same run in both forms. Every number is in `{RESULTS_FILE}`.", ""]
    for title, name, per_joint, _, unit, paper in HELDOUT_TABLES:
        lines += [f"### {title} [{unit}]", "", f"Paper: {paper}.", "",
                  "| c [mm] | gains | paper form | default form |", "|---|---|---|---|"]
        for c in heldout["clearances_mm"]:
            for label in GAIN_LABELS:
                values = [_heldout_value(cell(heldout, form, label, c), name, per_joint) for form in (PAPER_FORM, "default")]
                lines.append(f"| {c:g} | {label} | {values[0]} | {values[1]} |")
        lines.append("")
    return lines


#: The per-joint held-out tables of README.md: (title, metric, unit, the paper's value per joint).
JOINT_TABLES = (
    ("Fig 9 per joint: torque ripple after the impact", "ripple_Nmm", "N·mm",
     tuple(f"{PAPER_AMPLITUDE_BEFORE_NMM if j == 0 else ''} / {after}".strip(" /")
           for j, after in enumerate(PAPER_AMPLITUDE_AFTER_NMM))),
    ("Fig 9 per joint: settling time after the impact", "settling_s", "s", ("within 1 s",) * N_JOINTS),
    ("Table 4 per joint: max spring deflection |θ − q| after the impact", "deflection_mrad", "mrad",
     tuple(f"{mm} mm" for mm in PAPER_TABLE4_MM)),
    ("Table 4 per joint: max journal eccentricity", "eccentricity_mm", "mm", tuple(f"{mm} mm" for mm in PAPER_TABLE4_MM)),
)


def heldout_joint_section(results: dict, clearance_mm: float = 0.25) -> list[str]:
    """README lines: per joint, the paper's value beside every (form, gains) cell at `clearance_mm`."""
    heldout = results["heldout"]
    columns = [(PAPER_FORM, label) for label in GAIN_LABELS] + [("default", label) for label in GAIN_LABELS[1:]]
    lines = [f"### Per joint at c = {clearance_mm:g} mm (held out, mean ± SE)", ""]
    for title, name, unit, paper in JOINT_TABLES:
        lines += [f"{title} [{unit}]:", "", "| joint | paper (before / after) | "
                  + " | ".join(f"{form} form, {label}" for form, label in columns) + " |",
                  "|---|---|" + "---|" * len(columns)]
        for j in range(N_JOINTS):
            values = []
            for form, label in columns:
                entry = cell(heldout, form, label, clearance_mm)[name]
                mean = entry["mean"][j]
                values.append("n/a" if mean is None else f"{mean:.4g} ± {entry['se'][j]:.2g}")
            lines.append(f"| {j + 1} | {paper[j]} | " + " | ".join(values) + " |")
        lines.append("")
    return lines


def long_section(results: dict) -> list[str]:
    """README lines: the long runs' table (tuner, form, budget, in-sample, held-out, gains, wall)."""
    lines = ["## The paper's procedure at its budget: AFSA and CMA-ES in both forms", "",
             "Resumable (`fj_gym.bench.paper_long`: every simulated batch is in `long/<tuner>-<form>.jsonl`; a "
             "rerun replays the log and continues). Incumbent validated on the held-out set beside (10, 23, 25):", "",
             "| tuner | form | objective | evaluations (simulated) | best J in-sample | incumbent (Kp, Ki, Kd) "
             "| held-out J | (10, 23, 25) held out | wall [s] |", "|---|---|---|---|---|---|---|---|---|"]
    for run in results["long"]:
        lines.append(f"| {run['tuner']} | {run['form']} | {run['objective']} | {run['evaluations']} ({run['simulated']}) "
                     f"| {run['best_cost']:.4f} | {format_values(run['best_gains'])} "
                     f"| {run['validated'][0]:.4f} ± {run['validated'][1]:.4f} (n = {run['validation_draws']}) "
                     f"| {run['paper_validated'][0]:.4f} ± {run['paper_validated'][1]:.4f} | {run['wall_s']:.0f} |")
    mixed = [f"{r['tuner']}-{r['form']} (started on {str(r['log_commit'])[:10]})" for r in results["long"]
             if r.get("log_commit") != r.get("commit")]
    if mixed:
        lines += ["", "**Resumed on another commit:** " + ", ".join(mixed) + "; rerun from an empty `long/` for one commit."]
    return lines + [""]


def with_paper_results(text: str, results: dict) -> str:
    """README.md: its title, the claims table (`paper_claims`), the held-out and long-run sections,
    then the single-episode page `text` (`readme_text`)."""
    title, _, rest = text.partition("\n")
    lines = [title, "", "## Claims of the paper against this model", "", claims_table(results), ""]
    lines += heldout_section(results) + heldout_joint_section(results) + long_section(results)
    return "\n".join(lines) + rest


def form_text(controller) -> str:
    """README.md's sentence on how the tuned gains enter the PID in `controller`'s form."""
    if is_default_form(controller):
        return ("They enter the PID on the backstepping's torque demand with the scales κ of "
                "`fj_gym.analysis.pid_scales` (docs/control-and-cost.md), so they are not numerically the paper's gains.")
    if controller.pid_form == "raw":
        form = (f"in the paper's raw form u = κ(Kp e + Ki Σe + Kd Δe) per 1 ms tick, κ = {controller.pid_scale:g} "
                "(`--pid-form raw`)")
    else:
        form = ("in the scaled form u = κ_P Kp e + κ_I Ki T_s Σe + κ_D Kd Δe/T_s with the scales κ of "
                "`fj_gym.analysis.pid_scales`")
    if controller.pid_reference == "pre":
        error = "on the paper's torque error e = τ_pre − τ_s (`--pid-reference pre`)"
    else:
        error = "on the backstepping's link-side torque demand, e = τ_d − τ_s"
    paper = (controller.pid_form, controller.pid_reference) == ("raw", "pre")
    tail = ("the paper's form, so they compare with the paper's gains number for number" if paper else
            "not the paper's form (that is `--pid-form raw --pid-reference pre`)")
    return (f"They enter the PID {form}, {error}: {tail}. J is normalised by the same no-PID runs as in the "
            "default form (docs/control-and-cost.md).")


def readme_text(*, command, base_name, gains, gains_source, quick, runs, untuned, before, ripple, vibration, modes,
                deformation, arm, afsa, sim_wall, total_wall, controller=None, commit: str = "") -> str:
    """README.md of the folder: each paper figure/table beside what this model gives, from the numbers above.

    Long: it is the page's text, one block per paper item in the page's order."""
    from ..analysis.modal import PAPER_TABLE2_HZ

    ripple0, ripple1 = ripple
    vib0, vib1, pre0, pre1 = vibration
    modes_task, modes_demo = modes
    lines = [
        "# The paper's figures and tables beside this model",
        "",
        f"Rebuild every file here with `{command}` ({total_wall:.0f} s on the machine that wrote it; "
        f"{sim_wall:.0f} s of it the eight closed-loop runs). {commit}".rstrip(),
        "",
        "This model is **not tuned to reproduce the paper**: the arm is the paper's Table 1 data with its "
        "repairs (docs/model.md), the joint springs, motors and contact law are documented assumptions, and the "
        "paper does not give its trajectory or impact, so the task is fj-gym's own "
        f"(`{base_name}`: {'a 1-s test task, --quick' if quick else 'c = 0.25 mm in every joint, impact 200 N at 3 s of 5 s'}). "
        "The numbers below are what this model gives, not a reproduction.",
        "",
        f"Tuned PID gains (Kp, Ki, Kd) = {format_values(gains)}, shared by the six joints: {gains_source}. "
        + form_text(controller_form() if controller is None else controller),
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
        lines.append(f"| {c:g} | {format_values(w0, 3)} / {format_values(l0, 3)} | {format_values(w1, 3)} / {format_values(l1, 3)} "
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
        f"{'τ_pre − τ_s' if controller is not None and controller.pid_reference == 'pre' else 'the torque demand'} "
        "with the paper's gain box cannot remove them (docs/findings.md).",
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
        f"`{afsa['objective']}` objective (single: `fj_gym.TuningProblem(scenario_set=None)`, the paper's "
        f"procedure, one `{base_name}` episode per candidate, J = 1 is no PID), in the paper's form: "
        f"**{afsa['budget']} evaluations, the budget ends in generation {generations} (0 = the initial school)**, "
        f"{afsa['wall_s']:.0f} s (`fig7_afsa_convergence.csv`, with the default form and CMA-ES beside it; "
        "the long-run table above).",
        "",
        f"- Best J found: {afsa['best_cost']:.4f} at {format_values(afsa['best_gains'])}; on the same episode the "
        f"paper's (10, 23, 25) scores {afsa['paper_gains_cost']:.4f} and no PID {afsa['zero_gains_cost']:.4f}; "
        f"held out: {afsa['validated'][0]:.4f} ± {afsa['validated'][1]:.4f} against "
        f"{afsa['paper_validated'][0]:.4f} ± {afsa['paper_validated'][1]:.4f}.",
        f"- The initial school of 50 reaches {school_best:.4f}; the generations after it "
        f"{'improve it to ' + format(afsa['best_cost'], '.4f') if afsa['best_cost'] < school_best else 'do not improve it'}. "
        "With step 0.1 in a box 40-60 wide a fish moves at most 0.1 per behaviour, so over a few generations "
        "the school stays near its random start. The equal-budget benchmark (`fj-bench run`, results/bench/) is "
        "where the tuners are compared. The in-sample best of one episode is not the validated best: J of a "
        "single episode is noisy at the few-% level (docs/findings.md, `scripts/near_points.py`).",
        "",
    ]
    return "\n".join(lines)
