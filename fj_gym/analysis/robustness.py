"""Robustness to nominal-model error: adaptive vs frozen networks (SPEC acceptance, "Robustness").

The plant is the scenario's arm with its true masses and friction on (the
default journal stick–slip friction, μ_s = 0.08, μ_d = 0.05, and the motor
viscous friction). The controller's nominal model has its link masses scaled
by `mass_scale` (0.8 and 1.2 for a ±20% error); optionally the link inertia
tensors too (same geometry, different density) and optionally without the
motor viscous friction (so friction is an unknown too). The pre-applied
torque τ_pre is the inverse dynamics of that same erroneous nominal model,
so it is consistent with what the controller believes.

The measure is the RMS tracking error over the whole run,
sqrt(mean_k ‖q(t_k) − x_d(t_k)‖²) over the 1 ms output samples [rad].
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..constants import N_JOINTS
from ..control.backstepping import DIAG_W1, DIAG_W2, ControllerGains
from ..sim.closed_loop import ClosedLoopTrajectory, simulate_closed_loop
from ..task.scenario import Reference, Scenario, inverse_dynamics, reference


@dataclass(frozen=True)
class ModelError:
    """How the controller's nominal model differs from the plant.

    mass_scale: nominal link mass / true link mass [-].
    scale_inertia: scale the COM inertia tensors by mass_scale as well.
    drop_viscous: the nominal model has no motor viscous friction.
    """

    mass_scale: float = 1.0
    scale_inertia: bool = False
    drop_viscous: bool = False

    def nominal_arm(self, scenario: Scenario):
        base = scenario.nominal_arm()
        overrides = {"mass": base.mass * self.mass_scale}
        if self.scale_inertia:
            overrides["inertia"] = base.inertia * self.mass_scale
        if self.drop_viscous:
            overrides["motor_viscous"] = np.zeros(N_JOINTS)
        return scenario.nominal_arm(**overrides)


def nominal_reference(scenario: Scenario, nominal_arm) -> Reference:
    """The scenario's reference with τ_pre from `nominal_arm` (what the controller believes)."""
    ref = reference(scenario)
    tau = inverse_dynamics(nominal_arm, ref.x_d, ref.xd_dot, ref.xd_ddot)
    tau.flags.writeable = False
    return replace(ref, tau_pre=tau)


def tracking_rms(traj: ClosedLoopTrajectory) -> float:
    """sqrt(mean_k ‖q − x_d‖²) over the run [rad]."""
    error = traj.q - traj.x_d
    return float(np.sqrt(np.mean(np.sum(error * error, axis=1))))


def run_with_model_error(scenario: Scenario, error: ModelError, gains: ControllerGains | None = None,
                         pid_gains=None) -> ClosedLoopTrajectory:
    """One closed-loop run: true plant, erroneous nominal model."""
    nominal = error.nominal_arm(scenario)
    return simulate_closed_loop(scenario.arm(), nominal, nominal_reference(scenario, nominal), scenario.q0,
                                pid_gains, gains or ControllerGains(), scenario.impact(),
                                control_period=scenario.control_period_s)


def adaptive_vs_frozen(scenario: Scenario, error: ModelError, gains: ControllerGains | None = None,
                       pid_gains=None) -> dict:
    """RMS tracking error [rad] with adaptation on and off (same gains otherwise), and the runs' flags."""
    gains = gains or ControllerGains()
    adaptive = run_with_model_error(scenario, error, replace(gains, adapt=True), pid_gains)
    frozen = run_with_model_error(scenario, error, replace(gains, adapt=False), pid_gains)
    return {"adaptive_rms": tracking_rms(adaptive), "frozen_rms": tracking_rms(frozen),
            "adaptive_diverged": adaptive.diverged, "frozen_diverged": frozen.diverged,
            "adaptive_max_w1": float(adaptive.diagnostics[:, DIAG_W1].max()),
            "adaptive_max_w2": float(adaptive.diagnostics[:, DIAG_W2].max())}


__all__ = ["ModelError", "nominal_reference", "tracking_rms", "run_with_model_error", "adaptive_vs_frozen"]
