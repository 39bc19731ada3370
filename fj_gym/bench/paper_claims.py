"""Every quantitative claim of the paper, in one place, and the claims table of results/paper/README.md.

`CLAIMS` is the registry: per claim its source in the paper, the claim in short, the paper's value
and unit, and the name of the check in `CHECKS` that reads this model's value from the results
file `fj-bench paper` writes (`paper_results.json`; None: not attempted, with the reason). The table
is generated from that file alone, so it always shows the numbers of the run beside it.

The model's values are held-out means ± SE over draws (`fj_gym.bench.paper_heldout`) on the
c = 0.25 mm task unless the claim sweeps the clearance, in the paper's controller form
(`pid_form="raw"`, `pid_reference="pre"`) with the paper's gains (10, 23, 25): the paper's own
procedure. The default form with its fish-swarm-tuned gains stands beside it. A difference counts
when it exceeds 2 SE of the two means together (unpaired, so conservative: the draws are common).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..constants import PAPER_GAINS, PID_HIGH, PID_LOW
from .paper_heldout import GAIN_LABELS, PAPER_LABEL, SETTLING_CLAIM_S, cell

PAPER_FORM, DEFAULT_FORM = "paper", "default"
NO_PID, TUNED = GAIN_LABELS[0], GAIN_LABELS[2]
TASK_CLEARANCE_MM = 0.25
REPRODUCED, DIFFERS, NOT_ATTEMPTED = "reproduced", "differs", "not attempted"
#: Table 2 frequencies count as reproduced within this relative error [-].
FREQUENCY_TOLERANCE = 0.05
#: Fig 7: the incumbent "converges to (10, 23, 25)" within this fraction of each box width [-].
GAINS_TOLERANCE = 0.1


@dataclass(frozen=True)
class Claim:
    """One quantitative claim: where (source), what (claim), the paper's value and unit, and the
    check of `CHECKS` that reads this model's value (None: not attempted, `why` says why)."""

    source: str
    claim: str
    paper_value: str
    unit: str
    check: str | None
    why: str = ""


@dataclass(frozen=True)
class Finding:
    """This model's value(s) for a claim: paper form (10, 23, 25), default form tuned, the verdict and why."""

    paper_form: str
    default_form: str
    verdict: str
    why: str


# ---------------------------------------------------------------- helpers
def _pm(stat, digits=3) -> str:
    mean, se = stat
    if mean is None:
        return "n/a"
    return f"{mean:.{digits}g} ± {se:.2g}"


def _joint(metrics, name, joint) -> tuple[float, float]:
    entry = metrics[name]
    return entry["mean"][joint], entry["se"][joint]


def _scalar(metrics, name) -> tuple[float, float]:
    return metrics[name]["mean"], metrics[name]["se"]


def _worst_joint(metrics, name) -> tuple[int, tuple[float, float]]:
    means = np.array([np.nan if m is None else m for m in metrics[name]["mean"]], dtype=float)
    joint = int(np.nanargmax(means))
    return joint, _joint(metrics, name, joint)


def _lower(a, b) -> bool:
    """a is lower than b by more than 2 combined SE."""
    return a[0] is not None and b[0] is not None and a[0] + 2 * math.hypot(a[1], b[1]) < b[0]


def _cells(results, clearance=TASK_CLEARANCE_MM):
    heldout = results["heldout"]
    return {"none": cell(heldout, PAPER_FORM, NO_PID, clearance),
            "paper": cell(heldout, PAPER_FORM, PAPER_LABEL, clearance),
            "tuned": cell(heldout, DEFAULT_FORM, TUNED, clearance)}


# ----------------------------------------------------------------- checks
def _amplitude_reduced(results) -> Finding:
    c = _cells(results)
    j0, none = _worst_joint(c["none"], "ripple_Nmm")
    paper, tuned = _joint(c["paper"], "ripple_Nmm", j0), _joint(c["tuned"], "ripple_Nmm", j0)
    verdict = REPRODUCED if _lower(paper, none) else DIFFERS
    return Finding(f"{_pm(paper)} (no PID {_pm(none)})", _pm(tuned), verdict,
                   f"largest-ripple joint {j0 + 1}; ratio with PID / without {paper[0] / none[0]:.2f}")


def _settles_within_1s(results) -> Finding:
    c = _cells(results)
    paper, tuned, none = (_scalar(c[k], "settling_max_s") for k in ("paper", "tuned", "none"))
    share = c["paper"]["settled_within_1s"]["mean"]
    within = paper[0] is not None and paper[0] + 2 * paper[1] <= SETTLING_CLAIM_S
    verdict = REPRODUCED if within and not _lower(none, paper) else DIFFERS
    return Finding(f"{_pm(paper)} s (no PID {_pm(none)} s; all joints within 1 s in {100 * share:.0f}% of draws)",
                   f"{_pm(tuned)} s", verdict,
                   "worst joint's envelope settling time after the impact (the cost's definition)")


def _clearance_spread(results, key) -> tuple[float, float]:
    low, high = (cell(results["heldout"], *key, c)["tool_rms_mm"] for c in (0.1, 0.5))
    return high["mean"] - low["mean"], math.hypot(high["se"], low["se"])


def _clearance_influence(results) -> Finding:
    none = _clearance_spread(results, (PAPER_FORM, NO_PID))
    paper = _clearance_spread(results, (PAPER_FORM, PAPER_LABEL))
    tuned = _clearance_spread(results, (DEFAULT_FORM, TUNED))
    verdict = REPRODUCED if _lower(paper, none) else DIFFERS
    return Finding(f"{_pm(paper)} mm (no PID {_pm(none)} mm)", f"{_pm(tuned)} mm", verdict,
                   "growth of the RMS tool deviation from c = 0.1 to 0.5 mm; the deviation is the journals' free "
                   "play, which a torque loop does not remove")


def _table2(results) -> Finding:
    modes = results["modes"]
    paper = np.asarray(modes["paper_hz"], dtype=float)
    default, calibrated = (np.asarray(modes[k], dtype=float) for k in ("default_hz", "calibrated_hz"))
    error = np.abs(default / paper - 1.0).max()
    error_cal = np.abs(calibrated / paper - 1.0).max()
    values = ", ".join(f"{f:.2f}" for f in default)
    verdict = REPRODUCED if error <= FREQUENCY_TOLERANCE else DIFFERS
    return Finding(values, f"calibrated stiffness: {', '.join(f'{f:.2f}' for f in calibrated)}", verdict,
                   f"default stiffness: worst mode off by {100 * error:.0f}%; with `calibrate_stiffness` "
                   f"(k = {modes['calibrated_stiffness_range']}) {100 * error_cal:.1f}%: the stiffness is an "
                   "assumption, the paper's modes come from flexible links (docs/model.md)")


def _grows_with_clearance(results) -> Finding:
    clearances = results["heldout"]["clearances_mm"]  # the figure clearances the results were built at
    stats = [_scalar(cell(results["heldout"], PAPER_FORM, NO_PID, c), "tool_rms_mm") for c in clearances]
    grows = all(_lower(a, b) for a, b in zip(stats, stats[1:]))
    return Finding(", ".join(f"{_pm(s)}" for s in stats)
                   + f" mm (c = {', '.join(f'{c:g}' for c in clearances)} mm, no PID)", "same runs",
                   REPRODUCED if grows else DIFFERS, "RMS tool deviation from the draw's clearance-free run")


def _afsa_converges(results) -> Finding:
    runs = {(r["tuner"], r["form"]): r for r in results.get("long", [])}
    if ("afsa", PAPER_FORM) not in runs:
        return Finding("n/a", "n/a", NOT_ATTEMPTED, "no fish-swarm run in paper_results.json")
    width = np.asarray(PID_HIGH) - np.asarray(PID_LOW)

    def text(run):
        return (f"({', '.join(f'{g:.2f}' for g in run['best_gains'])}) after {run['evaluations']} evaluations, "
                f"held-out J {_pm(run['validated'])} vs (10, 23, 25) {_pm(run['paper_validated'])}")

    paper = runs[("afsa", PAPER_FORM)]
    near = np.all(np.abs(np.asarray(paper["best_gains"]) - np.asarray(PAPER_GAINS)) <= GAINS_TOLERANCE * width)
    default = runs.get(("afsa", DEFAULT_FORM))
    return Finding(text(paper), text(default) if default else "n/a", REPRODUCED if near else DIFFERS,
                   f"within {100 * GAINS_TOLERANCE:.0f}% of each box width counts as (10, 23, 25); the paper gives "
                   "neither its budget nor its objective's values")


def _before_control(scale, unit):
    def check(results) -> Finding:
        c = _cells(results)
        joint, none = _worst_joint(c["none"], "ripple_Nmm")
        value = (none[0] / scale, none[1] / scale)
        verdict = REPRODUCED if value[0] + 2 * value[1] > 30.0 else DIFFERS
        return Finding(f"{_pm(value, 4)} {unit} (joint {joint + 1}, no PID)", "same runs", verdict,
                       f"{value[0] / 30.0:.3g}× the paper's 30 {unit}")
    return check


def _after_control(joints, limits, scale, unit):
    def check(results) -> Finding:
        c = _cells(results)
        paper = [_joint(c["paper"], "ripple_Nmm", j) for j in joints]
        tuned = [_joint(c["tuned"], "ripple_Nmm", j) for j in joints]
        within = all(m / scale + 2 * s / scale <= limit for (m, s), limit in zip(paper, limits))

        def text(stats):
            return "; ".join(f"j{j + 1} {_pm((m / scale, s / scale))}" for j, (m, s) in zip(joints, stats)) + f" {unit}"
        factor = max(m / scale / limit for (m, _), limit in zip(paper, limits))
        return Finding(text(paper), text(tuned), REPRODUCED if within else DIFFERS,
                       f"up to {factor:.3g}× the paper's bound; ripple = half peak-to-peak of τ_s − τ_pre after the impact")
    return check


def _joint6_unchanged(results) -> Finding:
    c = _cells(results)
    none, paper, tuned = (_joint(c[k], "ripple_Nmm", 5) for k in ("none", "paper", "tuned"))
    ratio = paper[0] / none[0]
    verdict = REPRODUCED if abs(ratio - 1.0) <= 0.1 else DIFFERS
    return Finding(f"ratio {ratio:.2f} ({_pm(paper)} vs no PID {_pm(none)} N·mm)", f"ratio {tuned[0] / none[0]:.2f}",
                   verdict, "unchanged = within ±10%")


def _closer_to_ideal(results) -> Finding:
    parts, tuned_parts, closer = [], [], True
    for c in results["heldout"]["clearances_mm"]:
        none = _scalar(cell(results["heldout"], PAPER_FORM, NO_PID, c), "tool_rms_mm")
        paper = _scalar(cell(results["heldout"], PAPER_FORM, PAPER_LABEL, c), "tool_rms_mm")
        tuned = _scalar(cell(results["heldout"], DEFAULT_FORM, TUNED, c), "tool_rms_mm")
        closer = closer and _lower(paper, none)
        parts.append(f"c {c:g}: {100 * (paper[0] / none[0] - 1):+.1f}%")
        tuned_parts.append(f"c {c:g}: {100 * (tuned[0] / none[0] - 1):+.1f}%")
    return Finding("; ".join(parts), "; ".join(tuned_parts), REPRODUCED if closer else DIFFERS,
                   "change of the RMS tool deviation with the PID against no PID")


def _table4_nearest(results) -> Finding:
    c = _cells(results)
    paper = ", ".join(f"{_joint(c['paper'], 'eccentricity_mm', j)[0]:.3f}" for j in range(6))
    tuned = ", ".join(f"{_joint(c['tuned'], 'eccentricity_mm', j)[0]:.3f}" for j in range(6))
    return Finding(f"max journal eccentricity {paper}", tuned, NOT_ATTEMPTED,
                   "the paper does not say what is measured (probably finite-element deformation); the nearest "
                   "quantity here, the journal eccentricity, is shown")


def _deformation_reduced(results) -> Finding:
    c = _cells(results)
    reduced = [j + 1 for j in range(6)
               if _lower(_joint(c["paper"], "deflection_mrad", j), _joint(c["none"], "deflection_mrad", j))]
    tuned = [j + 1 for j in range(6)
             if _lower(_joint(c["tuned"], "deflection_mrad", j), _joint(c["none"], "deflection_mrad", j))]
    return Finding(f"lower in joints {reduced or 'none'} of 1-6", f"lower in joints {tuned or 'none'}",
                   REPRODUCED if len(reduced) == 6 else DIFFERS,
                   "max spring deflection |θ − q| after the impact; it is set by the torque the spring carries")


def _minimum_amplitude(results) -> Finding:
    c = _cells(results)
    means = [_joint(c["paper"], "ripple_Nmm", j) for j in range(6)]
    joint = int(np.argmin([m for m, _ in means]))
    tuned = min(_joint(c["tuned"], "ripple_Nmm", j)[0] for j in range(6))
    verdict = REPRODUCED if means[joint][0] + 2 * means[joint][1] < 0.1 else DIFFERS
    return Finding(f"{_pm(means[joint])} N·mm (joint {joint + 1})", f"{tuned:.3g} N·mm", verdict,
                   f"{means[joint][0] / 0.1:.3g}× the paper's 0.1 N·mm")


CHECKS = {
    "amplitude_reduced": _amplitude_reduced,
    "settles_within_1s": _settles_within_1s,
    "clearance_influence": _clearance_influence,
    "table2_frequencies": _table2,
    "grows_with_clearance": _grows_with_clearance,
    "afsa_converges": _afsa_converges,
    "before_control_as_Nmm": _before_control(1.0, "N·mm"),
    "before_control_as_Nm": _before_control(1e3, "N·m"),
    "after_control_12_as_Nmm": _after_control((0, 1), (1.2, 1.2), 1.0, "N·mm"),
    "after_control_12_as_Nm": _after_control((0, 1), (1.2, 1.2), 1e3, "N·m"),
    "after_control_345_as_Nmm": _after_control((2, 3, 4), (0.1, 0.1, 0.08), 1.0, "N·mm"),
    "joint6_unchanged": _joint6_unchanged,
    "closer_to_ideal": _closer_to_ideal,
    "table4_nearest": _table4_nearest,
    "deformation_reduced": _deformation_reduced,
    "minimum_amplitude": _minimum_amplitude,
}

_READING = ("a reading, not a finding: this arm's spring-torque ripple is N·m-sized before control, and the "
            "paper's Fig 9 axes are not legible in the text, so its \"N·mm\" probably means N·m")
CLAIMS = (
    Claim("Abstract", "the control torque's amplitude is reduced", "reduced", "N·mm", "amplitude_reduced"),
    Claim("Abstract; Conclusions (3)", "the vibration time is shortened within 1 s", "≤ 1", "s", "settles_within_1s"),
    Claim("Abstract; Conclusions (3)", "the clearance's influence on the end position is reduced", "reduced", "mm",
          "clearance_influence"),
    Claim("Table 1", "link masses, centres of mass, inertia tensors", "Table 1", "kg, m, kg·m²", None,
          "input data, used as given with the repairs of docs/model.md: not a result"),
    Claim("Table 2", "first six natural frequencies", "1.95, 1.95, 8.61, 32.39, 54.77, 81.41", "Hz",
          "table2_frequencies"),
    Claim("Table 2", "maximum deformation of each mode", "7.03-7.89", "mm", None,
          "a finite-element mode-shape amplitude; the links are rigid here"),
    Claim("Table 3 text", "modal deformation ≤ 7.9 mm, stress ≤ 543 MPa", "≤ 7.9; ≤ 543", "mm; MPa", None,
          "no finite-element model or stresses here"),
    Claim("Fig 3", "the larger the clearance, the larger the end displacement", "grows", "mm", "grows_with_clearance"),
    Claim("Fig 7", "AFSA (50 fish, visual 1, step 0.1) converges to (Kp, Ki, Kd)", "(10, 23, 25)", "-",
          "afsa_converges"),
    Claim("Fig 9 text", "torque fluctuation before control (as written, N·mm)", "> 30", "N·mm",
          "before_control_as_Nmm"),
    Claim("Fig 9 text", "torque fluctuation before control (read as N·m)", "> 30", "N·m", "before_control_as_Nm",
          _READING),
    Claim("Fig 9 text", "after control, joints 1-2 within (as written)", "≤ 1.2", "N·mm", "after_control_12_as_Nmm"),
    Claim("Fig 9 text", "after control, joints 1-2 within (read as N·m)", "≤ 1.2", "N·m", "after_control_12_as_Nm",
          _READING),
    Claim("Fig 9 text", "after control, joints 3, 4, 5 within", "0.1, 0.1, 0.08", "N·mm", "after_control_345_as_Nmm"),
    Claim("Fig 9 text", "joint 6 torque basically unchanged", "unchanged", "-", "joint6_unchanged"),
    Claim("Fig 10", "after control closer to the ideal joint, whatever the clearance", "closer", "mm",
          "closer_to_ideal"),
    Claim("Table 4", "maximum deformation of each stage after control", "0.02, 0.03, 0.2, 0.97, 1.2, 1.5", "mm",
          "table4_nearest"),
    Claim("Table 4 text", "deformations significantly reduced after control", "reduced", "mrad", "deformation_reduced"),
    Claim("Conclusions (3)", "torque fluctuation reduced to < 0.1 N·mm at the least", "< 0.1", "N·mm",
          "minimum_amplitude"),
)


def findings(results: dict) -> list[tuple[Claim, Finding]]:
    """Each claim of CLAIMS with this model's finding from a paper_results.json dict."""
    out = []
    for claim in CLAIMS:
        if claim.check is None:
            out.append((claim, Finding("-", "-", NOT_ATTEMPTED, claim.why)))
            continue
        found = CHECKS[claim.check](results)
        why = f"{found.why}; {claim.why}" if claim.why else found.why
        out.append((claim, Finding(found.paper_form, found.default_form, found.verdict, why)))
    return out


def claims_table(results: dict) -> str:
    """The markdown claims table of README.md, from a paper_results.json dict."""
    n = results["heldout"]["n_draws"]
    lines = [
        "| # | source | claim | paper | this model: paper form, (10, 23, 25) | default form, tuned | verdict | why |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for number, (claim, found) in enumerate(findings(results), start=1):
        cells = [str(number), claim.source, claim.claim, f"{claim.paper_value} {claim.unit}".strip(), found.paper_form,
                 found.default_form, f"**{found.verdict}**", found.why]
        lines.append("| " + " | ".join(text.replace("|", "\\|") for text in cells) + " |")
    counts = {v: sum(1 for _, f in findings(results) if f.verdict == v) for v in (REPRODUCED, DIFFERS, NOT_ATTEMPTED)}
    lines += ["", f"{counts[REPRODUCED]} reproduced, {counts[DIFFERS]} differ, {counts[NOT_ATTEMPTED]} not attempted. "
              f"Values: mean ± SE over {n} held-out draws (c = 0.25 mm unless swept); a difference counts beyond "
              "2 SE of the two means together."]
    return "\n".join(lines)
