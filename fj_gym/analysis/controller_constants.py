"""The controller's arm-dependent design constants, derived for any arm and task by one rule.

The default `ControllerGains` were set on the `paper` task (its UR10-like arm and 5 s motion). Five
of them normalise or bound a quantity that depends on the arm and the motion; each is scaled with
that quantity, measured on your task and on `paper`:

    constant   scales with                                       paper value    measured on
    v_ref      peak |ẋ_d| over joints and time [rad/s]            1.0 rad/s      the reference
    a_ref      peak |ẍ_d| [rad/s²]                                5.0 rad/s²     the reference
    pid_limit  peak |τ_pre| over joints (nominal inverse dyn.)    60 N·m         the reference
    b1         max ‖z₁‖ of the untuned (no-PID) run [rad]         0.2 rad        a closed-loop run
    b2         max ‖z₂‖ of the untuned run [rad/s]                2.0 rad/s      a closed-loop run

i.e. X_arm = X_paper · (measure_arm / measure_paper), rounded to `SIGNIFICANT_DIGITS`. So the RBF
inputs (ẍ_d/a_ref, q̇/v_ref) span the same part of the [−1, 1]² grid, the PID may correct the same
fraction of the torque the motion needs, and the barriers keep the same margin over the errors the
loop makes without PID. On `paper` the rule returns the defaults. The untuned run of your task uses
the derived v_ref, a_ref and pid_limit (pid_limit does not act without PID).

The others are not derived (docs/own-arm.md says how to choose them): c1, c2 [1/s] (tracking
bandwidths, well below the first joint-flexibility mode), c3 [V/A], filter_tau [s] (above the
control period, below the mechanical time constants), the adaptation gains gamma1, sigma1 (at the
acceleration level, so the same rate on every joint and any arm), gamma2, sigma2, rbf_width (in the
scaled input units), and the PID's form. The κ's come from `fj_gym.analysis.pid_scales`.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..control.backstepping import DIAG_Z1, DIAG_Z2, ControllerGains
from ..task.episode import run_scenario
from ..task.scenario import Scenario, make_scenario, reference

#: the task whose arm and motion the default ControllerGains were set on
ANCHOR_SCENARIO = "paper"
#: the derived constants, in the order of `DerivedConstants.values`
DERIVED = ("v_ref", "a_ref", "pid_limit", "b1", "b2")
SIGNIFICANT_DIGITS = 2


@dataclass(frozen=True)
class DerivedConstants:
    """values: {constant: derived value}; measures, anchor_measures: {constant: the quantity it scales
    with, on the task and on `paper`} (units in the module table)."""

    values: dict
    measures: dict
    anchor_measures: dict

    def gains(self, base: ControllerGains | None = None) -> ControllerGains:
        """`base` (default ControllerGains) with the derived values."""
        return replace(base or ControllerGains(), **self.values)


def _round(value: float) -> float:
    return float(f"{value:.{SIGNIFICANT_DIGITS}g}")


def reference_measures(scenario: Scenario) -> dict:
    """{v_ref: peak |ẋ_d| [rad/s], a_ref: peak |ẍ_d| [rad/s²], pid_limit: peak |τ_pre| [N·m]}."""
    ref = reference(scenario)
    measures = {"v_ref": float(np.abs(ref.xd_dot).max()), "a_ref": float(np.abs(ref.xd_ddot).max()),
                "pid_limit": float(np.abs(ref.tau_pre).max())}
    for name, value in measures.items():
        if not (np.isfinite(value) and value > 0):
            raise ValueError(f"scenario: {scenario.name!r} has no positive peak for {name} ({value!r}): "
                             f"a motion that does not move leaves nothing to scale it by")
    return measures


def untuned_measures(scenario: Scenario, gains: ControllerGains) -> dict:
    """{b1: max ‖z₁‖ [rad], b2: max ‖z₂‖ [rad/s]} of the no-PID run; ValueError if it diverges."""
    trajectory = run_scenario(scenario, None, gains)
    if trajectory.diverged:
        raise ValueError(f"scenario: the untuned run of {scenario.name!r} diverges at {trajectory.diverged_at_s:.3f} s "
                         f"({trajectory.diverged_cause}); no barrier margin to measure")
    return {"b1": float(trajectory.diagnostics[:, DIAG_Z1].max()),
            "b2": float(trajectory.diagnostics[:, DIAG_Z2].max())}


def derive_controller_constants(scenario: Scenario | str, base: ControllerGains | None = None) -> DerivedConstants:
    """v_ref, a_ref, pid_limit, b1, b2 for the task's arm and motion by the module's rule; `base`: the
    other settings (default ControllerGains), used for the untuned runs. Deterministic."""
    scenario = make_scenario(scenario) if isinstance(scenario, str) else scenario
    base = base or ControllerGains()
    defaults = ControllerGains()
    measures = reference_measures(scenario)
    anchor = make_scenario(ANCHOR_SCENARIO)
    anchor_measures = {**reference_measures(anchor), **untuned_measures(anchor, defaults)}
    values = {name: _round(getattr(defaults, name) * measures[name] / anchor_measures[name]) for name in measures}
    measures.update(untuned_measures(scenario, replace(base, **values)))
    for name in ("b1", "b2"):
        values[name] = _round(getattr(defaults, name) * measures[name] / anchor_measures[name])
    return DerivedConstants(values={name: values[name] for name in DERIVED},
                            measures={name: measures[name] for name in DERIVED},
                            anchor_measures={name: anchor_measures[name] for name in DERIVED})
