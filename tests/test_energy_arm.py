"""Energy: with ρ∞ = 1 (no numerical dissipation), no damping, no friction,
no clearance and no input, the free swing of the full flexible-joint arm
conserves total energy to 1e-4 of its kinetic-energy scale over 2 s."""
import numpy as np
import pytest

from fj_gym.dynamics.arm_system import TORQUE_INPUT, make_arm_system
from fj_gym.dynamics.energy import plant_energy
from fj_gym.presets import paper_arm
from fj_gym.sim import StepControl, simulate_open_loop

def _energy_drift(pose, rho_inf, damping=0.0):
    arm = paper_arm(clearance_mm=0.0, damping=np.full(6, damping), motor_viscous=np.zeros(6))
    step = StepControl(rho_inf=rho_inf, max_level=0)
    # Zero motor torque: the arm falls from rest, swinging on its springs.
    traj = simulate_open_loop(arm, 2.0, torque=np.zeros(6), q0=pose, step=step, output_period=5e-3)
    assert not traj.failed
    system = make_arm_system(arm, TORQUE_INPUT)
    parts = np.array([plant_energy(system, x, v) for x, v in zip(traj.x, traj.v)])
    total = parts.sum(axis=1)
    kinetic_scale = parts[:, 0].max()
    return np.abs(total - total[0]).max() / kinetic_scale, kinetic_scale, traj


def test_energy_conserved_trapezoidal(pose):
    drift, kinetic_scale, traj = _energy_drift(pose, rho_inf=1.0)
    # The arm really moves: a swing of tens of joules and a fraction of a radian.
    assert kinetic_scale > 10.0
    assert np.abs(traj.q - pose).max() > 0.1
    assert drift < 1e-4


def test_energy_test_detects_dissipation(pose):
    # Same run with ρ∞ = 0.5 and some joint damping must lose measurably more.
    drift, _, _ = _energy_drift(pose, rho_inf=0.5, damping=5.0)
    assert drift > 1e-3


@pytest.mark.parametrize("clearance_mm", [0.25])
def test_contact_potential_counted(clearance_mm, pose):
    # In a seated state, the Hertz energy (2/5)Kδ^2.5 is part of the spring term.
    arm = paper_arm(clearance_mm=clearance_mm)
    from fj_gym.sim import seated_state
    system = make_arm_system(arm)
    x, v, _, _ = seated_state(arm, pose, system)
    _, _, spring, _, _ = plant_energy(system, x, v)
    n_link = system.parameters.chain.parent.shape[0]
    twist = x[n_link:n_link + 6] - x[system.parameters.rev_index]
    spring_only = 0.5 * np.sum(arm.stiffness * twist ** 2)
    assert spring > spring_only
