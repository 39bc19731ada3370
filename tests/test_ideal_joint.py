"""Clearance c = 0 is the ideal joint: the eccentricity is locked by the chain
layout (a single revolute body), not by a stiff contact (SPEC §1.3).

Comparison of an ideal arm with a tiny-clearance arm (c = 1e-7 m). The two
differ physically in three ways, and each has a size we can estimate:

1. Journal friction. In a clearance joint the seated journal slides on its
   bearing, so the friction moment μ F_N R_J acts on q. On the shoulder and elbow
   this is μ·(≈ 250–330 N)·0.02 m ≈ 0.3–0.5 N·m, against link inertias of
   8–26 kg·m². Over t = 0.05 s a free body would drift by τ t²/(2I) ≈
   0.4·0.0025/(2·8) ≈ 6e-5 rad. We measure max |Δq| ≈ 2.5e-5 rad against a
   motion of ≈ 2e-2 rad. The springs react, which is why it comes out below the
   free-body figure. The tolerance is 1e-4 rad.
2. Seating geometry. K ≈ 9.6e12 N/m^1.5 at c = 1e-7 m, so 328 N seats the
   shoulder journal δ = (F/K)^(2/3) ≈ 1.05e-7 m deep, i.e. c + δ ≈ 2e-7 m off
   centre. That is ~3e-7 of a 0.6 m link.
3. Contact compliance. At that depth the Hertz contact stiffness
   dF/dδ = 1.5 K √δ is ~5e9 N/m, i.e. ~2e9 N·m/rad at a 0.6 m lever. The joint
   springs are 3e4 N·m/rad, so the added compliance is ~1.5e-5 relative.

With friction off, only 2 and 3 remain, a relative effect of ~1e-5 on a
2e-2 rad motion. We measure max |Δq| ≈ 6.4e-7 rad. The tolerance is 5e-6 rad,
8× the measurement and still 5× below the friction effect, so the test can
tell "the same rigid arm" from "an arm with journal friction".
"""
from __future__ import annotations

import numpy as np
import pytest

from fj_gym.dynamics.arm_system import make_arm_system
from fj_gym.dynamics.build import build_chain
from fj_gym.dynamics.chain import PRISMATIC, REVOLUTE, mass_matrix
from fj_gym.dynamics.rigid import rigid_mass_matrix
from fj_gym.presets import paper_arm
from fj_gym.sim import seated_state, simulate_open_loop

Q0 = np.array([0.3, -0.5, 0.8, 0.2, 0.5, 0.1])
DURATION = 0.05
STEP_V = 5.0


def _step(arm, **kwargs):
    """+5 V above the holding voltage on every motor, from rest, seated."""
    hold_voltage = seated_state(arm, Q0)[2]
    return simulate_open_loop(arm, DURATION, voltage=hold_voltage + STEP_V, q0=Q0, **kwargs)


@pytest.fixture(scope="module")
def ideal_arm():
    return paper_arm(clearance_mm=0.0)


@pytest.fixture(scope="module")
def ideal_run(ideal_arm):
    return _step(ideal_arm)


# ------------------------------------------------------------------- layout
@pytest.mark.parametrize("clearance_mm", [
    [0.25] * 6, [0.0] * 6, [0.0, 0.25, 0.25, 0.0, 0.0, 0.0], [0.25, 0.0, 0.0, 0.0, 0.0, 0.1],
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.3]])
def test_chain_layout(clearance_mm):
    arm = paper_arm(clearance_mm=clearance_mm)
    layout = build_chain(arm)
    parent, joint_type = layout.chain.parent, layout.chain.joint_type
    n_clear = int(np.count_nonzero(arm.clearance))
    assert len(parent) == 6 + 2 * n_clear
    assert np.array_equal(parent, np.arange(len(parent)) - 1)  # a serial chain
    assert np.count_nonzero(joint_type == REVOLUTE) == 6
    assert np.count_nonzero(joint_type == PRISMATIC) == 2 * n_clear
    for j in range(6):
        r = layout.rev_index[j]
        assert joint_type[r] == REVOLUTE
        if arm.clearance[j] == 0:
            assert np.all(layout.ecc_index[j] == -1)
            # one body: directly after the previous joint's revolute body
            assert r == (layout.rev_index[j - 1] + 1 if j else 0)
        else:
            iu, iw = layout.ecc_index[j]
            # the translation by e comes first, then the rotation q
            assert (iu, iw) == (r - 2, r - 1)
            assert joint_type[iu] == joint_type[iw] == PRISMATIC
            # the eccentricity plane is normal to the joint axis
            axes = layout.chain.axis
            assert abs(axes[iu] @ arm.axis[j]) < 1e-12 and abs(axes[iw] @ arm.axis[j]) < 1e-12
            assert abs(axes[iu] @ axes[iw]) < 1e-12
    assert layout.tool_body == layout.rev_index[5]
    # ideal=True ignores the clearance entirely
    forced = build_chain(arm, ideal=True)
    assert len(forced.chain.parent) == 6 and np.all(forced.ecc_index == -1)
    assert np.array_equal(forced.rev_index, np.arange(6))


def test_with_clearance_zero_gives_ideal_chain():
    arm = paper_arm().with_clearance(0.0)
    assert np.all(arm.clearance == 0)
    assert np.all(arm.contact_stiffness == 0)
    system = make_arm_system(arm)
    assert system.parameters.chain.parent.shape[0] == 6
    assert np.all(system.parameters.ecc_index == -1)


@pytest.mark.parametrize("clearance_mm", [[0.25] * 6, [0.0, 0.25, 0.25, 0.0, 0.0, 0.0]])
def test_clearance_chain_at_zero_eccentricity_is_the_rigid_arm(clearance_mm):
    """The prismatic eccentricity bodies are massless: at e = 0 the link mass
    matrix restricted to the joint angles is the ideal arm's."""
    arm = paper_arm(clearance_mm=clearance_mm)
    layout = build_chain(arm)
    x = np.zeros(len(layout.chain.parent))
    x[layout.rev_index] = Q0
    full = mass_matrix(layout.chain, x)
    rev = layout.rev_index
    np.testing.assert_allclose(full[np.ix_(rev, rev)], rigid_mass_matrix(arm, Q0), rtol=1e-12, atol=1e-12)
    # and the eccentricity block carries the distal mass: M_ee = (mass of links j..6)·I
    for j in range(6):
        if arm.clearance[j] > 0:
            ecc = layout.ecc_index[j]
            np.testing.assert_allclose(full[np.ix_(ecc, ecc)], arm.mass[j:].sum() * np.eye(2), rtol=1e-12)


# ---------------------------------------------------------------- all ideal
def test_all_ideal_arm_static_and_contact_free(ideal_arm):
    x, v, hold_voltage, hold_torque = seated_state(ideal_arm, Q0)
    assert x.shape == v.shape == (6 + 12,)
    traj = simulate_open_loop(ideal_arm, 0.02, q0=Q0)
    assert np.abs(traj.q - Q0).max() < 1e-9
    np.testing.assert_allclose(traj.spring_torque[-1], hold_torque, atol=1e-9)


def test_all_ideal_arm_under_voltage_step(ideal_run):
    traj = ideal_run
    assert not traj.failed
    assert traj.x.shape[1] == 6 + 12  # n_link == 6
    assert np.abs(traj.q[-1] - Q0).max() > 1e-3  # it moves
    assert np.all(traj.eccentricity == 0)
    assert np.all(traj.normal_force == 0)
    assert np.all(traj.friction_force == 0)
    assert np.all(traj.penetration == 0)
    assert np.all(traj.contact_events == 0)
    assert np.all(traj.peak_contact_force == 0)


# ------------------------------------------------------------ tiny clearance
def test_tiny_clearance_without_friction_matches_ideal(ideal_run):
    arm = paper_arm(clearance_mm=1e-4, mu_static=0.0, mu_dynamic=0.0)
    tiny = _step(arm)
    assert not tiny.failed
    # the shoulder journal stays pressed on its bearing all along (328 N at rest)
    assert tiny.normal_force[:, 1].min() > 100.0 and np.all(tiny.penetration[:, 1] > 0)
    assert np.all(tiny.friction_force == 0)
    motion = np.abs(ideal_run.q - Q0).max()
    deviation = np.abs(tiny.q - ideal_run.q).max()
    assert motion > 1e-2
    assert deviation < 5e-6, deviation  # measured 6.4e-7 rad; see module docstring
    # the spring torques agree to < 0.1 % of their ~100 N·m swing (measured 0.03 N·m)
    swing = np.abs(ideal_run.spring_torque - ideal_run.spring_torque[0]).max()
    assert np.abs(tiny.spring_torque - ideal_run.spring_torque).max() < 1e-3 * swing


def test_tiny_clearance_with_friction_is_close_but_not_identical(ideal_run):
    tiny = _step(paper_arm(clearance_mm=1e-4))
    assert not tiny.failed
    deviation = np.abs(tiny.q - ideal_run.q).max()
    # journal friction μ F_N R_J is the leading difference (module docstring): measured 2.5e-5 rad
    assert deviation < 1e-4, deviation
    assert deviation > 5e-6  # it is there: the stiff-contact arm is not the ideal arm
    assert np.abs(tiny.friction_force[:, 1:4]).max() > 10.0
    # journals stay within c + Hertz depth (2.05e-7 m measured, seated shoulder)
    assert np.linalg.norm(tiny.eccentricity, axis=2).max() < 3e-7


# -------------------------------------------------------------------- mixed
def test_mixed_clearance_in_joints_2_and_3(ideal_run):
    arm = paper_arm(clearance_mm=[0.0, 0.25, 0.25, 0.0, 0.0, 0.0])
    system = make_arm_system(arm)
    assert system.parameters.chain.parent.shape[0] == 10
    x, v, _, _ = seated_state(arm, Q0)
    assert x.shape == (10 + 12,)
    traj = _step(arm)
    assert not traj.failed and traj.x.shape[1] == 22
    ideal_joints = [0, 3, 4, 5]
    assert np.all(traj.eccentricity[:, ideal_joints] == 0)
    assert np.all(traj.normal_force[:, ideal_joints] == 0)
    assert np.all(traj.friction_force[:, ideal_joints] == 0)
    assert np.all(traj.contact_events[ideal_joints] == 0)
    # the clearance joints are seated under the distal weight (horizontal axes)
    weight_2, weight_3 = arm.mass[1:].sum() * 9.81, arm.mass[2:].sum() * 9.81
    np.testing.assert_allclose(traj.normal_force[0, 1:3], [weight_2, weight_3], rtol=1e-8)
    radius = np.linalg.norm(traj.eccentricity[:, 1:3], axis=2)
    assert np.all(radius > arm.clearance[1] * 0.99)  # resting on the bearing wall, not centred
    # 0.25 mm play plus friction changes the motion, but it stays the same motion
    deviation = np.abs(traj.q - ideal_run.q).max()
    assert 1e-6 < deviation < 0.1 * np.abs(ideal_run.q - Q0).max()
