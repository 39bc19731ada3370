"""Open-loop simulation API: output layout, seated statics, inputs, impact,
determinism and input validation (SPEC §1.3–1.5, §2).

The statics are checked against quantities computed here, independently of
the compiled dynamics: a plain-numpy forward kinematics of the SPEC §1.1 chain
(with the journal eccentricities as translations in the bearing frame) gives
the joint-axis directions, the tool point and the potential energy. At rest,

* the in-plane force a journal must carry is the weight of every link distal
  to it projected on the plane normal to the joint axis (the axial part is
  neglected by the model, SPEC §1.3), so joint 1 (vertical axis) carries
  none and the journal rests where that projected weight pushes it;
* the spring torque that holds the arm is the gradient of the potential
  energy with respect to the joint angles, eccentricities held.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import fj_gym
from independent_rotations import axis_rotation, rpy_rotation
from fj_gym.model.kinematics import clearance_plane
from fj_gym.presets import paper_arm
from fj_gym.sim import StepControl, seated_state, simulate_open_loop

Q0 = np.array([0.3, -0.5, 0.8, 0.2, 0.5, 0.1])
G = 9.81
FJ_ROOT = Path(fj_gym.__file__).resolve().parent


# ------------------------------------------------------------------ helpers
def _fk(arm, q, ecc=np.zeros((6, 2))):
    """Plain-numpy kinematics: bearing rotations, link rotations/positions, tool point.

    The journal centre of joint j sits at e_u·u + e_w·w in its bearing frame
    (u, w span the plane normal to the axis), then the link rotates by q_j.
    """
    rot, pos = np.eye(3), np.zeros(3)
    bearings, links = [], []
    for j in range(6):
        rot_b = rot @ rpy_rotation(*arm.origin_rpy[j])
        pos_b = pos + rot @ arm.origin_xyz[j]
        u_dir, w_dir = clearance_plane(arm.axis[j])
        pos = pos_b + rot_b @ (ecc[j, 0] * u_dir + ecc[j, 1] * w_dir)
        rot = rot_b @ axis_rotation(arm.axis[j], q[j])
        bearings.append(rot_b)
        links.append((rot, pos))
    tool = pos + rot @ arm.tool_xyz
    return bearings, links, tool


def _potential(arm, q, ecc):
    _, links, tool = _fk(arm, q, ecc)
    energy = sum(arm.mass[j] * G * (links[j][1] + links[j][0] @ arm.com[j])[2] for j in range(6))
    return energy + arm.payload_kg * G * tool[2]


def _gravity_torque(arm, q, ecc, step=1e-6):
    """∂V/∂q by central differences of the independent potential energy."""
    out = np.empty(6)
    for k in range(6):
        dq = np.zeros(6)
        dq[k] = step
        out[k] = (_potential(arm, q + dq, ecc) - _potential(arm, q - dq, ecc)) / (2 * step)
    return out


def _raises(match, call):
    """call() raises ValueError matching `match`, and it is raised by fj_gym's own code."""
    with pytest.raises(ValueError, match=match) as excinfo:
        call()
    origin = Path(str(excinfo.traceback[-1].path)).resolve()
    assert FJ_ROOT in origin.parents, f"ValueError raised outside fj_gym (in {origin}): {excinfo.value}"
    return excinfo


@pytest.fixture(scope="module")
def arm():
    return paper_arm()


@pytest.fixture(scope="module")
def seated(arm):
    return seated_state(arm, Q0)


@pytest.fixture(scope="module")
def hold(arm):
    """Default input (the holding voltage) over 0.02 s, output every 1 ms."""
    return simulate_open_loop(arm, 0.02, q0=Q0)


@pytest.fixture(scope="module")
def step_run(arm, seated):
    """+5 V on every motor above the holding voltage, 0.05 s."""
    return simulate_open_loop(arm, 0.05, voltage=seated[2] + 5.0, q0=Q0)


# ------------------------------------------------------------ layout, decimation
def test_shapes_and_decimation(arm, hold):
    traj = simulate_open_loop(arm, 0.02, q0=Q0, output_period=2e-3)
    n = 11  # t = 0, 2, ..., 20 ms
    assert traj.t.shape == (n,)
    np.testing.assert_allclose(traj.t, 2e-3 * np.arange(n), rtol=0, atol=1e-15)
    n_coord = 18 + 12  # 6 revolute + 12 eccentricity link coordinates, 6 motor angles, 6 charges
    assert traj.x.shape == traj.v.shape == (n, n_coord)
    for name in ("q", "q_dot", "theta", "theta_dot", "current", "spring_torque", "normal_force",
                 "friction_force", "penetration"):
        assert getattr(traj, name).shape == (n, 6), name
    assert traj.eccentricity.shape == (n, 6, 2)
    assert traj.tool_position.shape == (n, 3)
    assert traj.contact_events.shape == traj.peak_contact_force.shape == (6,)
    assert not traj.failed and traj.steps >= 200  # at least one step per 1e-4 s base step
    # Decimation only thins the record: every second 1-ms sample, bit for bit.
    assert np.array_equal(traj.t, hold.t[::2])
    assert np.array_equal(traj.x, hold.x[::2])
    assert np.array_equal(traj.v, hold.v[::2])


def test_fields_are_consistent_with_state(arm, step_run):
    traj = step_run
    expected = arm.stiffness * (traj.theta - traj.q) + arm.damping * (traj.theta_dot - traj.q_dot)
    np.testing.assert_allclose(traj.spring_torque, expected, rtol=1e-12, atol=1e-9)
    # Penetration δ = |e| − c; the normal force is K δ^1.5 (1 + ...) ≥ 0, and 0 out of contact.
    radius = np.linalg.norm(traj.eccentricity, axis=2)
    np.testing.assert_allclose(traj.penetration, radius - arm.clearance, rtol=0, atol=1e-15)
    assert np.all(traj.normal_force >= 0)
    assert np.all(traj.normal_force[traj.penetration <= 0] == 0)
    assert np.all(traj.peak_contact_force >= traj.normal_force.max(axis=0) * (1 - 1e-12))
    # Tool point from independent kinematics, eccentricities included.
    for row in (0, len(traj.t) // 2, -1):
        _, _, tool = _fk(arm, traj.q[row], traj.eccentricity[row])
        np.testing.assert_allclose(traj.tool_position[row], tool, rtol=0, atol=1e-12)


# ------------------------------------------------------------------ statics
def test_seated_start_is_static_under_holding_voltage(hold):
    assert not hold.failed
    assert np.abs(hold.q - Q0).max() < 1e-9
    assert np.abs(hold.q_dot).max() < 1e-9
    assert np.all(hold.contact_events == 0)


def test_seated_normal_force_equals_distal_weight(arm, hold):
    """F_N,j = |in-plane part of the weight of links j..6| (journals resting, static)."""
    bearings, _, _ = _fk(arm, Q0, hold.eccentricity[0])
    weight = np.array([0.0, 0.0, -G])
    for j in range(6):
        axis = bearings[j] @ arm.axis[j]
        load = (arm.mass[j:].sum() + arm.payload_kg) * weight
        in_plane = load - axis * (axis @ load)
        magnitude = np.linalg.norm(in_plane)
        force = hold.normal_force[:, j]
        if j == 0:
            # Vertical axis: gravity is purely axial, nothing presses on the journal.
            assert magnitude < 1e-12
            assert np.abs(force).max() < 1e-9, force
            continue
        assert magnitude > 50.0  # every distal joint is genuinely loaded at this pose
        # The weight is carried exactly (statics), at every sample of the run.
        np.testing.assert_allclose(force, magnitude, rtol=1e-8)
        assert np.all(hold.penetration[:, j] > 0)
        # The journal rests on the side the projected weight pushes it to.
        u_dir, w_dir = clearance_plane(arm.axis[j])
        e = hold.eccentricity[0, j]
        offset = bearings[j] @ (e[0] * u_dir + e[1] * w_dir)
        np.testing.assert_allclose(offset / np.linalg.norm(offset), in_plane / magnitude, atol=1e-9)


def test_seated_normal_force_with_payload():
    arm = paper_arm(payload_kg=3.0)
    traj = simulate_open_loop(arm, 0.005, q0=Q0)
    assert np.abs(traj.q - Q0).max() < 1e-9
    # Joints 2-4 have horizontal axes here: the full distal weight, payload included.
    for j in (1, 2, 3):
        np.testing.assert_allclose(traj.normal_force[:, j], (arm.mass[j:].sum() + 3.0) * G, rtol=1e-8)


def test_holding_torque_is_gravity_gradient(arm, seated, hold):
    x, v, hold_voltage, hold_torque = seated
    gravity = _gravity_torque(arm, Q0, hold.eccentricity[0])
    np.testing.assert_allclose(hold_torque, gravity, rtol=0, atol=1e-6 * np.abs(gravity).max())
    # The springs carry it from t = 0 on, and the motors' currents supply it.
    np.testing.assert_allclose(hold.spring_torque, np.tile(hold_torque, (len(hold.t), 1)), atol=1e-9)
    np.testing.assert_allclose(hold.current[0] * arm.joint_torque_constant, hold_torque, atol=1e-9)
    np.testing.assert_allclose(hold_voltage, arm.resistance * hold.current[0], atol=1e-12)
    assert np.abs(hold_torque[1]) > 100.0  # the shoulder really is loaded


def test_torque_mode_with_holding_torque_is_static(arm, seated):
    traj = simulate_open_loop(arm, 0.02, torque=seated[3], q0=Q0)
    assert not traj.failed
    assert np.abs(traj.q - Q0).max() < 1e-9
    assert np.all(traj.contact_events == 0)
    np.testing.assert_allclose(traj.spring_torque, np.tile(seated[3], (len(traj.t), 1)), atol=1e-9)


# ------------------------------------------------------------------- inputs
def test_voltage_step_moves_arm_and_causes_impacts(step_run):
    traj = step_run
    assert not traj.failed
    assert np.abs(traj.q[-1] - Q0).max() > 1e-3
    # +5 V above hold accelerates every motor the same way (positive θ̇ at the end)
    assert np.all(traj.theta_dot[-1] > 0)
    # Joint 1 is unloaded at rest; the motion flings its journal across the clearance.
    assert traj.contact_events.sum() > 0
    assert traj.contact_events[0] > 0
    assert np.linalg.norm(traj.tool_position[-1] - traj.tool_position[0]) > 1e-3


def test_zero_order_hold_schedule(arm, seated):
    hold_voltage = seated[2]
    schedule = np.tile(hold_voltage, (20, 1))
    schedule[10:] += 5.0  # step at tick 10 (t = 10 ms)
    traj = simulate_open_loop(arm, 0.02, voltage=schedule, q0=Q0)
    assert np.abs(traj.q[:11] - Q0).max() < 1e-9  # nothing happens up to t = 10 ms
    assert np.abs(traj.q[-1] - Q0).max() > 1e-4
    # A (6,) input is the same as that row repeated for every tick.
    a = simulate_open_loop(arm, 0.01, voltage=hold_voltage + 5.0, q0=Q0)
    b = simulate_open_loop(arm, 0.01, voltage=np.tile(hold_voltage + 5.0, (10, 1)), q0=Q0)
    assert np.array_equal(a.x, b.x)


def test_voltage_is_clipped_to_limits(arm):
    signs = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])
    big = simulate_open_loop(arm, 0.02, voltage=1e6 * signs, q0=Q0)
    at_limit = simulate_open_loop(arm, 0.02, voltage=arm.voltage_limit * signs, q0=Q0)
    assert not big.failed
    assert np.array_equal(big.x, at_limit.x)
    assert np.array_equal(big.v, at_limit.v)
    below = simulate_open_loop(arm, 0.02, voltage=0.5 * arm.voltage_limit * signs, q0=Q0)
    assert not np.array_equal(below.x, at_limit.x)  # the comparison can tell inputs apart


# ------------------------------------------------------------------- impact
def test_impact_changes_response_only_after_it_starts(arm):
    impact = (0.01, 0.005, 500.0, (1.0, 0.0, 0.0))
    hit = simulate_open_loop(arm, 0.03, q0=Q0, impact=impact)
    calm = simulate_open_loop(arm, 0.03, q0=Q0)
    assert not hit.failed
    before = hit.t < 0.01 - 1e-12
    assert before.sum() == 10
    assert np.array_equal(hit.x[before], calm.x[before])
    assert np.array_equal(hit.v[before], calm.v[before])
    assert np.array_equal(hit.spring_torque[before], calm.spring_torque[before])
    after = hit.t > 0.012
    assert np.abs(hit.spring_torque[after] - calm.spring_torque[after]).max() > 1.0
    # A +x push moves the tool towards +x while it acts.
    during = (hit.t > 0.0105) & (hit.t < 0.0155)
    assert np.all(hit.tool_position[during, 0] > calm.tool_position[during, 0])
    # The 500 N blow is passed through the bearings: journals re-impact.
    assert hit.contact_events.sum() > calm.contact_events.sum()


# -------------------------------------------------------------- determinism
def test_runs_are_bitwise_deterministic(arm, seated, step_run):
    again = simulate_open_loop(arm, 0.05, voltage=seated[2] + 5.0, q0=Q0)
    assert np.array_equal(again.x, step_run.x)
    assert np.array_equal(again.v, step_run.v)
    assert np.array_equal(again.contact_events, step_run.contact_events)
    assert (again.steps, again.rejected_steps, again.newton_iterations) == \
        (step_run.steps, step_run.rejected_steps, step_run.newton_iterations)


# --------------------------------------------------------------- validation
def test_rejects_both_voltage_and_torque(arm):
    _raises("either voltage or torque", lambda: simulate_open_loop(arm, 0.01, voltage=np.zeros(6),
                                                                      torque=np.zeros(6), q0=Q0))


@pytest.mark.parametrize("shape", [(5,), (7,), (9, 6), (11, 6), (10, 5), (10, 6, 1), ()])
def test_rejects_wrong_input_shape(arm, shape):
    _raises("shape", lambda: simulate_open_loop(arm, 0.01, voltage=np.zeros(shape), q0=Q0))
    _raises("shape", lambda: simulate_open_loop(arm, 0.01, torque=np.zeros(shape), q0=Q0))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_rejects_non_finite_input(arm, bad):
    value = np.zeros(6)
    value[2] = bad
    _raises("non-finite", lambda: simulate_open_loop(arm, 0.01, voltage=value, q0=Q0))
    _raises("non-finite", lambda: simulate_open_loop(arm, 0.01, torque=value, q0=Q0))
    schedule = np.zeros((10, 6))
    schedule[7, 4] = bad
    _raises("non-finite", lambda: simulate_open_loop(arm, 0.01, voltage=schedule, q0=Q0))


@pytest.mark.parametrize("duration", [0.0, -0.01, np.nan, np.inf])
def test_rejects_bad_duration(arm, duration):
    _raises("duration", lambda: simulate_open_loop(arm, duration, q0=Q0))


@pytest.mark.parametrize("period", [1.5e-4, 2.5e-4, 1.05e-3])
def test_rejects_control_period_not_multiple_of_base_step(arm, period):
    _raises("multiple of base_step", lambda: simulate_open_loop(arm, 0.0105, control_period=period, q0=Q0))


@pytest.mark.parametrize("period", [0.0, -1e-3, np.nan])
def test_rejects_non_positive_control_period(arm, period):
    _raises("control_period", lambda: simulate_open_loop(arm, 0.01, control_period=period, q0=Q0))


@pytest.mark.parametrize("period", [0.0, -1e-3, np.nan, 1.5e-3])
def test_rejects_bad_output_period(arm, period):
    _raises("output_period", lambda: simulate_open_loop(arm, 0.01, output_period=period, q0=Q0))


def test_rejects_duration_shorter_than_one_control_period(arm):
    _raises("duration", lambda: simulate_open_loop(arm, 1e-4, control_period=1e-3, q0=Q0))


def test_rejects_bad_initial_state(arm):
    _raises("initial_state", lambda: simulate_open_loop(arm, 0.01, q0=Q0,
                                                       initial_state=(np.zeros(5), np.zeros(5))))


@pytest.mark.parametrize("impact", [(0.0, 0.005, 500.0, (0.0, 0.0, 0.0)), (0.0, 0.0, 500.0, (1.0, 0.0, 0.0)),
                                    (0.0, 0.005, np.nan, (1.0, 0.0, 0.0))])
def test_rejects_bad_impact(arm, impact):
    _raises("impact", lambda: simulate_open_loop(arm, 0.01, q0=Q0, impact=impact))


@pytest.mark.parametrize("kwargs, match", [
    (dict(base_step=-1e-4), "base_step"),
    (dict(base_step=0.0), "base_step"),
    (dict(base_step=np.nan), "base_step"),
    (dict(atol_eccentricity=np.nan), "atol_eccentricity"),
    (dict(atol_angle=-1e-6), "atol_angle"),
    (dict(newton_tol=np.inf), "newton_tol"),
    (dict(max_level=-1), "max_level"),
    (dict(max_level=21), "max_level"),
    (dict(max_level=2.5), "max_level"),
    (dict(max_newton=0), "max_newton"),
    (dict(method="runge-kutta"), "method"),
    (dict(rho_inf=1.5), "rho_inf"),
    (dict(rho_inf=-0.1), "rho_inf"),
    (dict(rho_inf=np.nan), "rho_inf"),
    (dict(method="hht", rho_inf=0.3), "rho_inf"),
])
def test_step_control_validation(kwargs, match):
    _raises(match, lambda: StepControl(**kwargs))


def test_step_control_is_used(arm):
    """A coarser base step changes the integration (the StepControl reaches the integrator)."""
    fine = simulate_open_loop(arm, 0.01, voltage=np.full(6, 5.0), q0=Q0)
    coarse = simulate_open_loop(arm, 0.01, voltage=np.full(6, 5.0), q0=Q0,
                                step=StepControl(base_step=5e-4, max_level=2))
    assert not coarse.failed
    assert coarse.steps < fine.steps
    assert not np.array_equal(coarse.x, fine.x)


@pytest.mark.parametrize("q0", [np.zeros(5), np.zeros(7), np.zeros((6, 1)),
                                np.array([0.0, 0.1, np.nan, 0.0, 0.0, 0.0]),
                                np.array([0.0, 0.1, 0.0, np.inf, 0.0, 0.0])])
def test_rejects_bad_q0(arm, q0):
    _raises("q0", lambda: seated_state(arm, q0))
    _raises("q0", lambda: simulate_open_loop(arm, 0.01, q0=q0))
