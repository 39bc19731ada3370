"""Cross-check of the rigid, ideal-joint arm dynamics against Pinocchio (SPEC §1.2).

The arm is exported to URDF by our code and loaded by Pinocchio's own parser,
so the comparison covers the URDF export (frames, rpy, axes, inertials) and
our recursive algorithms (CRBA for M, RNEA for g and C(q, q̇)q̇ + g).
"""
from __future__ import annotations

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")
pytestmark = pytest.mark.pinocchio

from fj_gym.dynamics import rigid_bias, rigid_gravity, rigid_mass_matrix
from fj_gym.presets import TABLE1_COM, TABLE1_MASS, paper_arm

N_STATES = 20
RTOL = 1e-9


def _load(arm, tmp_path, name="arm.urdf"):
    path = tmp_path / name
    arm.to_urdf(path)
    model = pin.buildModelFromUrdf(str(path))
    model.gravity.linear[:] = arm.gravity
    return model


def _states(seed, n=N_STATES):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield rng.uniform(-np.pi, np.pi, 6), rng.uniform(-3.0, 3.0, 6)


def _close(ours, ref, what):
    ours = np.asarray(ours)
    ref = np.asarray(ref)
    assert ours.shape == ref.shape, what
    scale = np.abs(ref).max()
    assert scale > 0.0, f"{what}: degenerate reference"
    err = np.abs(ours - ref).max() / scale
    assert err <= RTOL, f"{what}: relative error {err:.3e} > {RTOL:g}\nours={ours}\nref={ref}"


def _pin_terms(model, data, q, qd):
    mass = pin.crba(model, data, q).copy()
    mass = np.triu(mass) + np.triu(mass, 1).T  # CRBA fills the upper triangle
    grav = pin.computeGeneralizedGravity(model, data, q).copy()
    bias = pin.rnea(model, data, q, qd, np.zeros(model.nv)).copy()
    return mass, grav, bias


def _compare(arm, model, seed):
    data = model.createData()
    for q, qd in _states(seed):
        m_ref, g_ref, b_ref = _pin_terms(model, data, q, qd)
        _close(rigid_mass_matrix(arm, q), m_ref, f"M(q) at q={q}")
        _close(rigid_gravity(arm, q), g_ref, f"g(q) at q={q}")
        _close(rigid_bias(arm, q, qd), b_ref, f"C(q,qd)qd+g at q={q}, qd={qd}")
        # the velocity terms must be exercised, not swamped by gravity
        assert np.abs(b_ref - g_ref).max() > 1e-2 * np.abs(g_ref).max()


def test_urdf_loads_as_six_revolute_joints(tmp_path):
    arm = paper_arm()
    model = _load(arm, tmp_path)
    assert model.nq == 6 and model.nv == 6
    assert np.allclose(model.gravity.linear, [0.0, 0.0, -9.81])
    total = sum(model.inertias[j].mass for j in range(1, model.njoints))
    assert total == pytest.approx(TABLE1_MASS.sum(), rel=1e-12)


def test_paper_arm_uses_table1_coms():
    arm = paper_arm()
    np.testing.assert_array_equal(arm.com, TABLE1_COM)
    np.testing.assert_array_equal(arm.mass, TABLE1_MASS)


@pytest.mark.parametrize("payload_kg", [0.0, 2.5])
def test_rigid_dynamics_match_pinocchio(tmp_path, payload_kg):
    arm = paper_arm(payload_kg=payload_kg)
    _compare(arm, _load(arm, tmp_path), seed=1234 + int(payload_kg * 10))


def test_payload_matches_independent_point_mass(tmp_path):
    """Payload lumping is checked against a payload body appended in Pinocchio,
    not against our own lumping (which the URDF export shares)."""
    payload = 3.0
    arm = paper_arm(payload_kg=payload)
    bare = paper_arm(payload_kg=0.0)
    model = _load(bare, tmp_path)
    point = pin.Inertia(payload, np.asarray(arm.tool_xyz, dtype=float), np.zeros((3, 3)))
    model.appendBodyToJoint(model.getJointId("joint6"), point, pin.SE3.Identity())
    _compare(arm, model, seed=77)
    # The payload must actually change the dynamics (the test can fail).
    q = np.array([0.3, -1.0, 0.7, 0.2, -0.4, 0.9])
    assert np.abs(rigid_gravity(arm, q) - rigid_gravity(bare, q)).max() > 1e-3


def test_random_valid_inertials_and_coms_match_pinocchio(tmp_path):
    """Full (non-diagonal) inertias and other COMs exercise every URDF inertial term."""
    rng = np.random.default_rng(99)
    inertia = np.empty((6, 3, 3))
    for j in range(6):
        rot, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        a, b = rng.uniform(0.05, 0.5, 2)
        c = rng.uniform(abs(a - b) + 0.01, a + b - 0.01)  # triangle inequality holds
        inertia[j] = rot @ np.diag([a, b, c]) @ rot.T
        inertia[j] = 0.5 * (inertia[j] + inertia[j].T)
    com = TABLE1_COM + rng.uniform(-0.05, 0.05, (6, 3))
    arm = paper_arm(payload_kg=1.0).replace(inertia=inertia, com=com)
    _compare(arm, _load(arm, tmp_path), seed=4321)


def test_non_default_gravity_matches_pinocchio(tmp_path):
    """A tilted gravity vector: catches code that hard-codes (0, 0, -9.81)."""
    arm = paper_arm(payload_kg=0.5, gravity=[1.3, -0.7, -9.6])
    model = _load(arm, tmp_path)
    np.testing.assert_array_equal(model.gravity.linear, arm.gravity)
    _compare(arm, model, seed=2024)
