"""The closed-loop task on an arm of your own (an `ArmModel`, e.g. from `fj_gym.model.from_urdf`).

`Scenario` builds its plant and nominal model from the paper preset; here they are given. The
scenario supplies everything else: the motion x_d(t) about its q0, the impact (time, pulse,
peak, direction), the control period and the duration. Its clearance_mm, payload_kg,
nominal_payload_kg and friction_scale are not used: those are the arms' own.

Scoring follows `fj_gym.task.episode`: J is normalised by the same task run without PID, and the
tool deviation is measured against the plant run with ideal joints (clearance 0). On the paper
preset's arms the result is bitwise `episode.evaluate`'s (a test checks it).
"""
from __future__ import annotations

import numpy as np

from ..control.backstepping import ControllerGains
from ..sim.closed_loop import ClosedLoopTrajectory, pid_gain_matrix, simulate_closed_loop
from ..sim.stepping import StepControl
from .episode import DEFAULT_CONTROLLER_GAINS, DEFAULT_STEP, _baseline_from, score
from .metrics import CostWeights, EpisodeMetrics
from .scenario import Reference, Scenario, desired_state, inverse_dynamics


def arm_reference(scenario: Scenario, nominal_arm) -> Reference:
    """The scenario's x_d and derivatives at every control tick, with τ_pre [N·m] the rigid inverse
    dynamics of `nominal_arm` along x_d (not cached: the arm is not part of the key)."""
    t = np.arange(scenario.n_ticks + 1) * scenario.control_period_s
    x, v, a, jerk = desired_state(scenario, t)
    arrays = [t, x, v, a, jerk, inverse_dynamics(nominal_arm, x, v, a)]
    for array in arrays:
        array.flags.writeable = False
    return Reference(*arrays)


def run_arm(scenario: Scenario, plant_arm, nominal_arm, pid_gains=None, gains: ControllerGains = DEFAULT_CONTROLLER_GAINS,
            step: StepControl = DEFAULT_STEP, reference: Reference | None = None) -> ClosedLoopTrajectory:
    """One closed-loop run of the scenario's task on `plant_arm`, the controller built on
    `nominal_arm`; pid_gains None runs without the PID loop."""
    reference = arm_reference(scenario, nominal_arm) if reference is None else reference
    return simulate_closed_loop(plant_arm, nominal_arm, reference, scenario.q0, pid_gains, gains, scenario.impact(),
                                step, control_period=scenario.control_period_s)


def arm_baseline(scenario: Scenario, plant_arm, nominal_arm, gains: ControllerGains = DEFAULT_CONTROLLER_GAINS,
                 step: StepControl = DEFAULT_STEP):
    """The `Baseline` that J is normalised by: the run without PID, and the tool path of the plant
    with ideal joints; None when the no-PID run diverges (then every run of it scores as diverged)."""
    reference = arm_reference(scenario, nominal_arm)
    untuned = run_arm(scenario, plant_arm, nominal_arm, None, gains, step, reference)
    ideal = run_arm(scenario, plant_arm.with_clearance(np.zeros(6)), nominal_arm, None, gains, step, reference)
    return _baseline_from(scenario, untuned, ideal)


def evaluate_arm(scenario: Scenario, plant_arm, nominal_arm, pid_gains=None, gains: ControllerGains = DEFAULT_CONTROLLER_GAINS,
                 step: StepControl = DEFAULT_STEP, weights: CostWeights | None = None,
                 normalisation=...) -> tuple[EpisodeMetrics, ClosedLoopTrajectory]:
    """Metrics and cost J of one run on your arms, normalised by their own no-PID run. Never raises
    for a diverging run.

    normalisation: the `arm_baseline` of these arguments, to reuse over many gains; by default it
    is computed (two more runs)."""
    if pid_gains is not None:
        pid_gains = pid_gain_matrix(pid_gains)
    if normalisation is ...:
        normalisation = arm_baseline(scenario, plant_arm, nominal_arm, gains, step)
    traj = run_arm(scenario, plant_arm, nominal_arm, pid_gains, gains, step)
    return score(scenario, traj, normalisation, weights), traj
