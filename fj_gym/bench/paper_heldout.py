r"""Held-out panels of `fj-bench paper`: Fig 3, Fig 9, Fig 10 and Table 4 as means ± SE over draws,
in both controller forms, at every figure clearance, for no PID, the paper's gains and the tuned gains.

A single episode's numbers move by several % under any perturbation (docs/findings.md), so each
panel value is the mean over the first `n_draws` draws of the held-out validation set
(`fj_gym.task.scenario_sets`) around the figure's clearance, with its standard error sd/√n. The
draws are the same for every form and gain vector (common random numbers), and the no-PID run
does not read the PID form, so it is simulated once and stands in both forms' panels.

Per run (one draw, one form, one gain vector), from `paper_runs.run_recorded`:

| metric | what | unit |
|---|---|---|
| `cost` | J of the draw, 1 = the draw's no-PID run | - |
| `ripple_Nmm` | half peak-to-peak of e_τ = τ_s − τ_pre after the impact, per joint (Fig 9) | N·mm |
| `vibration_Nmm` | the same of e_τ high-passed above 5 Hz, per joint (Fig 9) | N·mm |
| `settling_s` | the cost's envelope settling time after the impact, per joint | s |
| `settling_max_s` | its largest joint | s |
| `settled_within_1s` | 1 when every joint settles within 1 s of the impact, else 0 | - |
| `tool_rms_mm` | RMS ‖tool − tool of the draw's clearance-free no-PID run‖ (Fig 3/10) | mm |
| `tool_max_xyz_mm` | peak \|deviation\| per axis x, y, z (Fig 3/10) | mm |
| `deflection_mrad` | max spring deflection \|θ − q\| after the impact, per joint, read every 2 ms (Table 4) | mrad |
| `eccentricity_mm` | max journal eccentricity \|e\|, per joint, read every 2 ms (Table 4) | mm |
| `diverged` | 1 when the run diverged | - |
"""
from __future__ import annotations

import math

import numpy as np

from ..constants import N_JOINTS, PAPER_GAINS

#: The two controller forms side by side: name → (pid_form, pid_reference).
FORMS = {"default": ("scaled", "demand"), "paper": ("raw", "pre")}
#: Held-out draws per panel cell. 32 puts the SE of J near 1.5% (per-draw sd ≈ 8%, docs/control-and-cost.md),
#: under the gaps at stake (no PID 1, tuned ≈ 0.9, paper gains ≈ 1.2); at ~0.3 s per 5-s episode the
#: 3 clearances × (1 no-PID + 2 forms × 2 gain vectors) × 32 draws = 480 episodes cost ~2.5 CPU-min.
HELDOUT_DRAWS = 32
QUICK_HELDOUT_DRAWS = 2
#: The gain vectors of every panel, in table order ("tuned": the form's own fish-swarm incumbent).
GAIN_LABELS = ("no PID", "paper (10, 23, 25)", "tuned")
PAPER_LABEL = GAIN_LABELS[1]
#: Cases per simulated batch: bounds the memory of the recorded trajectories.
BATCH = 48
#: The state (θ − q, eccentricity) is read every 2 output rows (2 ms): each read is a Python call per
#: run, the cost of the panels, and 2 ms still resolves the highest mode here (~50 Hz, 10 reads a period).
SAMPLE_ROWS = 2
#: Metrics with one value per joint (the rest are scalars).
PER_JOINT = ("ripple_Nmm", "vibration_Nmm", "settling_s", "deflection_mrad", "eccentricity_mm")
SETTLING_CLAIM_S = 1.0  # the paper's "within 1 second"


def _run_metrics(run, normalisation, sample_rows: int) -> dict:
    """The module table's metrics of one `RecordedRun` (its draw's no-PID `Baseline`; the state read
    every `sample_rows` output rows)."""
    from ..task.episode import score
    from .paper_runs import post_impact, torque_amplitudes_nmm

    metrics = score(run.scenario, run.trajectory, normalisation)
    ripple, vibration, _ = torque_amplitudes_nmm(run) if not run.trajectory.diverged else (
        np.full(N_JOINTS, np.nan),) * 3
    settling = np.asarray(metrics.settling_s, dtype=float)
    tool = run.trajectory.tool_position
    reference = normalisation.tool_reference if normalisation is not None else tool
    k = min(len(tool), len(reference))
    deviation = 1e3 * (tool[:k] - reference[:k])
    window = post_impact(run.trajectory, run.scenario)[::sample_rows][:run.deflection_rad.shape[0]]
    deflection = run.deflection_rad[window] if window.any() else run.deflection_rad
    return {
        "cost": float(metrics.cost),
        "ripple_Nmm": ripple, "vibration_Nmm": vibration, "settling_s": settling,
        "settling_max_s": float(np.max(settling)),
        "settled_within_1s": float(np.all(settling <= SETTLING_CLAIM_S)),
        "tool_rms_mm": float(np.sqrt(np.mean(np.sum(deviation ** 2, axis=1)))),
        "tool_max_xyz_mm": np.abs(deviation).max(axis=0),
        "deflection_mrad": 1e3 * np.abs(deflection).max(axis=0),
        "eccentricity_mm": 1e3 * run.eccentricity_m.max(axis=0),
        "diverged": float(bool(metrics.diverged)),
    }


def summarise(rows: list[dict]) -> dict:
    """{metric: {"mean", "se", "n"}} over per-draw metric dicts (lists for per-joint/per-axis
    metrics; NaN draws, e.g. a diverged run's, are left out of that metric's mean)."""
    out = {}
    for name in rows[0]:
        values = np.array([np.atleast_1d(np.asarray(row[name], dtype=float)) for row in rows])
        count = np.sum(np.isfinite(values), axis=0)
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = np.nanmean(values, axis=0) if np.any(count) else np.full(values.shape[1], np.nan)
            sd = np.nanstd(values, axis=0, ddof=1) if values.shape[0] > 1 else np.zeros(values.shape[1])
            se = np.where(count > 1, sd / np.sqrt(np.maximum(count, 1)), 0.0)
        scalar = np.ndim(rows[0][name]) == 0
        out[name] = {"mean": _plain(mean[0] if scalar else mean), "se": _plain(se[0] if scalar else se),
                     "n": int(count.min())}
    return out


def _plain(value):
    """JSON-ready: NaN/inf → None, arrays → lists."""
    if np.ndim(value) == 0:
        value = float(value)
        return value if math.isfinite(value) else None
    return [_plain(v) for v in value]


def _simulate(cases, controller, sample_rows: int = SAMPLE_ROWS) -> list[dict]:
    """Metrics of (scenario, pid gains or None) cases under `controller`, BATCH cases at a time, the
    state read every `sample_rows` output rows."""
    from ..task.episode import prepare_baselines
    from .paper_runs import run_recorded

    out = []
    for start in range(0, len(cases), BATCH):
        chunk = cases[start:start + BATCH]
        normalisations = prepare_baselines([scenario for scenario, _ in chunk], controller)
        runs = run_recorded([(scenario.name, scenario, gains) for scenario, gains in chunk], controller,
                            sample_every=sample_rows, penetration=False)
        out += [_run_metrics(run, normalisation, sample_rows) for run, normalisation in zip(runs, normalisations)]
    return out


def heldout_panels(tuned_gains: dict, clearances_mm, n_draws: int = HELDOUT_DRAWS, base_name: str = "paper",
                   log=print, sample_rows: int = SAMPLE_ROWS) -> dict:
    """Simulate every panel cell and return the JSON-ready result (written as heldout.json).

    tuned_gains: {form name of FORMS: (Kp, Ki, Kd)} (the form's fish-swarm incumbent); clearances_mm:
    the figure clearances [mm]; n_draws: held-out draws per cell; base_name: the base scenario
    (`paper`, or `short` for smoke runs); sample_rows: the state is read every that many output
    rows (SAMPLE_ROWS; a smoke run may read less often). Returns {"n_draws", "base", "clearances_mm", "gains":
    {form: {label: gains or None}}, "cells": [{"form", "gains", "clearance_mm", "metrics":
    `summarise`}]}; the no-PID cells are the same runs in both forms.
    """
    from ..envs.options import controller_gains
    from ..task.scenario import make_scenario
    from ..task.scenario_sets import scenario_set

    if isinstance(n_draws, bool) or not isinstance(n_draws, int) or n_draws < 1:
        raise ValueError(f"n_draws: expected a positive integer, got {n_draws!r}")
    missing = [form for form in FORMS if form not in tuned_gains]
    if missing:
        raise ValueError(f"tuned_gains: no gains for form {missing[0]!r} (need {', '.join(FORMS)})")
    draws = {c: scenario_set(make_scenario(base_name, clearance_mm=c), "validation", n_draws) for c in clearances_mm}
    gains = {form: {GAIN_LABELS[0]: None, PAPER_LABEL: tuple(float(g) for g in PAPER_GAINS),
                    GAIN_LABELS[2]: tuple(float(g) for g in tuned_gains[form])} for form in FORMS}
    cells = []
    default = controller_gains(*FORMS["default"])
    log(f"fj-bench paper: held-out panels, {n_draws} draws x {len(draws)} clearances, no PID ...")
    no_pid = _simulate([(s, None) for c in draws for s in draws[c]], default, sample_rows)
    for index, c in enumerate(draws):
        summary = summarise(no_pid[index * n_draws:(index + 1) * n_draws])
        cells += [{"form": form, "gains": GAIN_LABELS[0], "clearance_mm": c, "metrics": summary} for form in FORMS]
    for form, (pid_form, pid_reference) in FORMS.items():
        labels = GAIN_LABELS[1:]
        log(f"fj-bench paper: held-out panels, {form} form ({pid_form}, {pid_reference}) ...")
        cases = [(s, gains[form][label]) for label in labels for c in draws for s in draws[c]]
        rows = _simulate(cases, controller_gains(pid_form, pid_reference), sample_rows)
        for li, label in enumerate(labels):
            for ci, c in enumerate(draws):
                start = (li * len(draws) + ci) * n_draws
                cells.append({"form": form, "gains": label, "clearance_mm": c,
                              "metrics": summarise(rows[start:start + n_draws])})
    return {"n_draws": n_draws, "base": base_name, "clearances_mm": list(clearances_mm), "sample_rows": sample_rows,
            "forms": {form: list(pair) for form, pair in FORMS.items()},
            "gains": {form: {label: (list(v) if v is not None else None) for label, v in g.items()}
                      for form, g in gains.items()}, "cells": cells}


def cell(heldout: dict, form: str, gains: str, clearance_mm: float) -> dict:
    """The metrics of one panel cell of a heldout.json result (KeyError naming it if absent)."""
    for entry in heldout["cells"]:
        if entry["form"] == form and entry["gains"] == gains and math.isclose(entry["clearance_mm"], clearance_mm):
            return entry["metrics"]
    raise KeyError(f"heldout.json: no cell form={form!r}, gains={gains!r}, clearance_mm={clearance_mm!r}")


def heldout_metrics(gain_vectors, controller=None, n_draws: int = HELDOUT_DRAWS, base_name: str = "paper",
                    set_name: str = "validation") -> list[list]:
    """`EpisodeMetrics` of each gain vector (None: no PID) on the first `n_draws` draws of the
    held-out set around `base_name`, under `controller` (a `ControllerGains`; None: the default):
    a list per vector, in draw order (the same draws for every vector and controller). One
    thread-parallel batch (`fj_gym.task.episode.evaluate_many`), for the scripts' studies."""
    from ..task.episode import DEFAULT_CONTROLLER_GAINS, evaluate_many
    from ..task.scenario import make_scenario
    from ..task.scenario_sets import scenario_set

    draws = scenario_set(make_scenario(base_name), set_name, n_draws)
    vectors = [None if g is None else tuple(float(v) for v in g) for g in gain_vectors]
    metrics = evaluate_many([d for _ in vectors for d in draws], [g for g in vectors for _ in draws],
                            DEFAULT_CONTROLLER_GAINS if controller is None else controller)
    return [metrics[i * n_draws:(i + 1) * n_draws] for i in range(len(vectors))]


def mean_se(values) -> tuple[float, float]:
    """(mean, standard error sd/√n) of a sequence of numbers [its unit]; SE 0 for one value."""
    values = np.asarray(values, dtype=float)
    se = values.std(ddof=1) / math.sqrt(values.size) if values.size > 1 else 0.0
    return float(values.mean()), float(se)
