"""Stick–slip friction (SPEC §1.3, paper eq 7 corrected), the cubic STEP blend,
the normal-force law and the analytic contact Jacobians."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st

from fj_gym.dynamics.contact import (FLORES, LANKARANI_NIKRAVESH, clearance_force, cubic_step,
                                     friction_coefficient, hysteresis_factor, normal_force)
from fj_gym.presets import paper_arm

MU_S, MU_D, V_S, V_D = 0.08, 0.05, 1e-4, 1e-3
# Steepest slope of μ(v): the stick branch, a cubic from −μ_s to μ_s over 2 v_s (peak 1.5·rise/run).
LIPSCHITZ = 1.5 * max(2 * MU_S / (2 * V_S), (MU_S - MU_D) / (V_D - V_S))
SETTINGS = settings(max_examples=200, deadline=None, derandomize=True)

speeds = st.floats(min_value=-2e-2, max_value=2e-2, allow_nan=False)
boundaries = st.sampled_from([-V_D, -V_S, 0.0, V_S, V_D])


def mu(v):
    return friction_coefficient(v, MU_S, MU_D, V_S, V_D)[0]


def dmu(v):
    return friction_coefficient(v, MU_S, MU_D, V_S, V_D)[1]


def reference_step(x, x0, h0, x1, h1):
    s = min(max((x - x0) / (x1 - x0), 0.0), 1.0)
    return h0 + (h1 - h0) * s * s * (3.0 - 2.0 * s)


def reference_mu(v):
    """SPEC §1.3 verbatim."""
    sign = math.copysign(1.0, v) if v != 0 else 0.0
    if abs(v) > V_D:
        return MU_D * sign
    if abs(v) >= V_S:
        return reference_step(abs(v), V_S, MU_S, V_D, MU_D) * sign
    return reference_step(v, -V_S, -MU_S, V_S, MU_S)


# ------------------------------------------------------------- μ(v) shape
@SETTINGS
@given(speeds)
def test_matches_spec_definition(v):
    assert mu(v) == pytest.approx(reference_mu(v), rel=1e-12, abs=1e-15)


@SETTINGS
@given(speeds)
def test_odd(v):
    if abs(v) >= V_S:
        assert mu(-v) == -mu(v)  # exact by construction outside the stick band
    else:  # the stick cubic is odd up to round-off
        assert mu(-v) == pytest.approx(-mu(v), rel=0, abs=4 * np.finfo(float).eps * MU_S)
    assert dmu(-v) == pytest.approx(dmu(v), rel=1e-12, abs=1e-12)


@SETTINGS
@given(st.floats(min_value=-1e3, max_value=1e3, allow_nan=False))
def test_bounded(v):
    assert abs(mu(v)) <= MU_S
    assert np.isfinite(dmu(v))


@SETTINGS
@given(st.floats(min_value=V_D, max_value=1e3, exclude_min=True, allow_nan=False))
def test_dynamic_beyond_v_d(v):
    assert mu(v) == MU_D and mu(-v) == -MU_D
    assert dmu(v) == 0.0 and dmu(-v) == 0.0


def test_special_values():
    assert mu(0.0) == 0.0
    assert mu(V_S) == pytest.approx(MU_S, abs=1e-15)
    assert mu(-V_S) == pytest.approx(-MU_S, abs=1e-15)
    assert mu(V_D) == pytest.approx(MU_D, abs=1e-15)
    assert mu(-V_D) == pytest.approx(-MU_D, abs=1e-15)
    # the static peak is the maximum: just inside and just outside v_s are lower
    assert mu(0.999 * V_S) < MU_S and mu(1.001 * V_S) < MU_S


def _lipschitz_ok(v, eps):
    return abs(mu(v + eps) - mu(v)) <= LIPSCHITZ * abs(eps) * (1 + 1e-9) + 1e-16


@SETTINGS
@given(speeds, st.floats(min_value=-1e-6, max_value=1e-6, allow_nan=False))
def test_continuous(v, eps):
    assert _lipschitz_ok(v, eps)


@SETTINGS
@given(boundaries, st.floats(min_value=-1e-6, max_value=1e-6, allow_nan=False),
       st.floats(min_value=-1e-6, max_value=1e-6, allow_nan=False))
@example(V_S, 0.0, 1e-15)
@example(-V_S, 0.0, -1e-15)
@example(V_D, 0.0, 1e-15)
@example(-V_D, 0.0, -1e-15)
def test_continuous_at_branch_boundaries(boundary, offset, eps):
    v = boundary + offset
    assert _lipschitz_ok(v, eps)
    # no jump in the slope either (μ is C¹): the derivative is Lipschitz with
    # the cubic's curvature bound 6·rise/run² on each branch
    curvature = 6 * max(2 * MU_S / (2 * V_S) ** 2, (MU_S - MU_D) / (V_D - V_S) ** 2)
    assert abs(dmu(v + eps) - dmu(v)) <= curvature * abs(eps) * (1 + 1e-9) + 1e-9


def _near_kink(v, margin):
    return any(abs(abs(v) - b) < margin for b in (V_S, V_D))


@SETTINGS
@given(st.floats(min_value=-3e-3, max_value=3e-3, allow_nan=False))
def test_derivative_matches_central_difference(v):
    eps = 1e-9
    assume(not _near_kink(v, 10 * eps))
    fd = (mu(v + eps) - mu(v - eps)) / (2 * eps)
    scale = MU_S / V_S
    assert abs(dmu(v) - fd) <= 1e-6 * scale, (v, dmu(v), fd)


# ------------------------------------------------------------ cubic STEP
step_args = st.tuples(
    st.floats(min_value=-10, max_value=10, allow_nan=False),          # x0
    st.floats(min_value=1e-3, max_value=10, allow_nan=False),         # x1 − x0
    st.floats(min_value=-10, max_value=10, allow_nan=False),          # h0
    st.floats(min_value=-10, max_value=10, allow_nan=False),          # h1
)


@SETTINGS
@given(step_args)
def test_cubic_step_endpoints(args):
    x0, width, h0, h1 = args
    x1 = x0 + width
    assert cubic_step(x0, x0, h0, x1, h1) == (h0, 0.0)
    assert cubic_step(x1, x0, h0, x1, h1) == (h1, 0.0)
    assert cubic_step(x0 - 1.0, x0, h0, x1, h1) == (h0, 0.0)
    assert cubic_step(x1 + 1.0, x0, h0, x1, h1) == (h1, 0.0)
    mid = cubic_step(x0 + 0.5 * width, x0, h0, x1, h1)[0]
    # s = (x − x0)/(x1 − x0) loses digits when |x0| ≫ width: tolerance follows the conditioning
    tol = 8 * np.finfo(float).eps * ((abs(x0) + abs(x1)) / width + 1) * (abs(h0) + abs(h1) + 1)
    assert mid == pytest.approx(0.5 * (h0 + h1), abs=tol)


@SETTINGS
@given(step_args, st.floats(0.0, 1.0), st.floats(0.0, 1.0))
def test_cubic_step_monotone_and_bounded(args, sa, sb):
    x0, width, h0, h1 = args
    x1 = x0 + width
    xa, xb = sorted((x0 - 0.2 * width + 1.4 * width * sa, x0 - 0.2 * width + 1.4 * width * sb))
    va, slope_a = cubic_step(xa, x0, h0, x1, h1)
    vb, _ = cubic_step(xb, x0, h0, x1, h1)
    tol = 1e-12 * (1 + abs(h0) + abs(h1))
    assert min(h0, h1) - tol <= va <= max(h0, h1) + tol
    assert (vb - va) * math.copysign(1.0, h1 - h0) >= -tol
    assert slope_a * (h1 - h0) >= -tol
    assert va == pytest.approx(reference_step(xa, x0, h0, x1, h1), abs=tol)


@SETTINGS
@given(step_args, st.floats(0.01, 0.99))
def test_cubic_step_slope_matches_central_difference(args, s):
    x0, width, h0, h1 = args
    x1 = x0 + width
    x = x0 + s * width
    eps = 1e-6 * width
    fd = (cubic_step(x + eps, x0, h0, x1, h1)[0] - cubic_step(x - eps, x0, h0, x1, h1)[0]) / (2 * eps)
    assert cubic_step(x, x0, h0, x1, h1)[1] == pytest.approx(fd, rel=1e-6, abs=1e-6 * abs(h1 - h0) / width)


# ----------------------------------------------------------- normal force
def test_hysteresis_factors():
    for ce in (0.5, 0.7, 0.9, 1.0):
        assert hysteresis_factor(ce, LANKARANI_NIKRAVESH) == pytest.approx(0.75 * (1 - ce ** 2), abs=1e-15)
        assert hysteresis_factor(ce, FLORES) == pytest.approx(8 * (1 - ce) / (5 * ce), abs=1e-15)


def test_normal_force_law_and_clipping():
    k, chi, approach = 1.9e11, hysteresis_factor(0.9, 0), 0.05
    pen, rate = 3e-6, 0.02
    f, df_dpen, df_drate = normal_force(pen, rate, approach, k, chi)
    assert f == pytest.approx(k * pen ** 1.5 * (1 + chi * rate / approach), rel=1e-13)
    assert df_dpen == pytest.approx(1.5 * k * pen ** 0.5 * (1 + chi * rate / approach), rel=1e-13)
    assert df_drate == pytest.approx(k * pen ** 1.5 * chi / approach, rel=1e-13)
    assert normal_force(0.0, rate, approach, k, chi) == (0.0, 0.0, 0.0)
    assert normal_force(-1e-6, rate, approach, k, chi) == (0.0, 0.0, 0.0)
    # pull-back: F_N ≥ 0, never negative
    assert normal_force(pen, -2 * approach / chi, approach, k, chi) == (0.0, 0.0, 0.0)


# ----------------------------------------------- clearance force and Jacobians
@pytest.fixture(scope="module")
def contact_params():
    arm = paper_arm()
    k = float(arm.contact_stiffness[0])
    assert k == pytest.approx(1.9e11, rel=0.02)
    return dict(clearance=float(arm.clearance[0]), journal_radius=float(arm.journal_radius[0]), stiffness=k,
                chi=hysteresis_factor(0.9, 0))


def _call(p, ecc, ecc_rate, rel_rate, approach):
    jac_pos = np.full((3, 3), np.nan)
    jac_vel = np.full((3, 3), np.nan)
    out = clearance_force(np.asarray(ecc, float), np.asarray(ecc_rate, float), float(rel_rate), p["clearance"],
                          p["journal_radius"], p["stiffness"], p["chi"], approach, MU_S, MU_D, V_S, V_D,
                          jac_pos, jac_vel)
    return out, jac_pos, jac_vel


def _random_state(rng, p, regime):
    pen = 10 ** rng.uniform(-7, -5)
    phi = rng.uniform(-math.pi, math.pi)
    n = np.array([math.cos(phi), math.sin(phi)])
    t = np.array([-n[1], n[0]])
    rate_n = rng.choice([-1, 1]) * 10 ** rng.uniform(-3, -1)
    rate_t = rng.choice([-1, 1]) * 10 ** rng.uniform(-3, -1)
    sign = rng.choice([-1, 1])
    if regime == "stick":
        slip = sign * rng.uniform(0.0, 0.9) * V_S
    elif regime == "transition":
        slip = sign * rng.uniform(1.1 * V_S, 0.9 * V_D)
    else:
        slip = sign * 10 ** rng.uniform(math.log10(1.1 * V_D), -1)
    rel_rate = (slip - rate_t) / p["journal_radius"]
    ecc = (p["clearance"] + pen) * n
    ecc_rate = rate_n * n + rate_t * t
    approach = rng.uniform(0.05, 0.2)  # latched; keeps 1 + χ δ̇/δ̇⁻ ≥ 0.7, away from the clip
    return ecc, ecc_rate, rel_rate, approach, pen, slip, rate_n


def _row_errors(analytic, numeric):
    errs = []
    for row in range(3):
        scale = np.abs(numeric[row]).max()
        assert scale > 0.0, f"row {row} of the Jacobian is identically zero"
        errs.append(np.abs(analytic[row] - numeric[row]).max() / scale)
    return np.array(errs)


@pytest.mark.parametrize("regime", ["stick", "transition", "slip"])
def test_clearance_force_jacobians_match_central_differences(contact_params, regime):
    p = contact_params
    rng = np.random.default_rng({"stick": 11, "transition": 12, "slip": 13}[regime])
    for _ in range(60):
        ecc, ecc_rate, rel_rate, approach, pen, slip, rate_n = _random_state(rng, p, regime)
        (q_gen, f_n, f_t, pen_out, rate_out, slip_out), jac_pos, jac_vel = _call(p, ecc, ecc_rate, rel_rate,
                                                                               approach)
        assert f_n > 0.0
        assert pen_out == pytest.approx(pen, rel=1e-6)
        assert rate_out == pytest.approx(rate_n, rel=1e-9)
        assert slip_out == pytest.approx(slip, rel=1e-6, abs=1e-12)
        # FD step small against both scales the force varies on: δ, and v_s for
        # the slip, which moves with e at the rate |ė|/|e|.
        h_e = min(1e-4 * pen, 1e-5 * V_S * np.linalg.norm(ecc) / np.linalg.norm(ecc_rate))
        num_pos = np.zeros((3, 3))
        for k in range(2):
            d = np.zeros(2)
            d[k] = h_e
            qp = _call(p, ecc + d, ecc_rate, rel_rate, approach)[0][0]
            qm = _call(p, ecc - d, ecc_rate, rel_rate, approach)[0][0]
            num_pos[:, k] = (qp - qm) / (2 * h_e)
        # Q does not depend on the joint angle q itself
        np.testing.assert_array_equal(jac_pos[:, 2], 0.0)
        h_v = 1e-8
        num_vel = np.zeros((3, 3))
        for k in range(3):
            if k < 2:
                d = np.zeros(2)
                d[k] = h_v
                qp = _call(p, ecc, ecc_rate + d, rel_rate, approach)[0][0]
                qm = _call(p, ecc, ecc_rate - d, rel_rate, approach)[0][0]
                num_vel[:, k] = (qp - qm) / (2 * h_v)
            else:
                h_q = h_v / p["journal_radius"]
                qp = _call(p, ecc, ecc_rate, rel_rate + h_q, approach)[0][0]
                qm = _call(p, ecc, ecc_rate, rel_rate - h_q, approach)[0][0]
                num_vel[:, k] = (qp - qm) / (2 * h_q)
        err_pos = _row_errors(jac_pos[:, :2], num_pos[:, :2])
        err_vel = _row_errors(jac_vel, num_vel)
        assert err_pos.max() < 1e-5, (regime, err_pos, jac_pos, num_pos)
        assert err_vel.max() < 1e-5, (regime, err_vel, jac_vel, num_vel)


def test_clearance_force_matches_spec_formula(contact_params):
    p = contact_params
    rng = np.random.default_rng(21)
    for regime in ("stick", "transition", "slip") * 10:
        ecc, ecc_rate, rel_rate, approach, pen, slip, rate_n = _random_state(rng, p, regime)
        (q_gen, f_n, f_t, *_), _, _ = _call(p, ecc, ecc_rate, rel_rate, approach)
        n = ecc / np.linalg.norm(ecc)
        t = np.array([-n[1], n[0]])
        f_ref = p["stiffness"] * pen ** 1.5 * (1 + p["chi"] * rate_n / approach)
        mu_ref = reference_mu(slip)
        assert f_n == pytest.approx(f_ref, rel=1e-6)
        assert f_t == pytest.approx(-mu_ref * f_n, rel=1e-6, abs=1e-12 * f_n)
        np.testing.assert_allclose(q_gen[:2], -f_n * (n + mu_ref * t), rtol=1e-6, atol=1e-9 * f_n)
        assert q_gen[2] == pytest.approx(-p["journal_radius"] * mu_ref * f_n, rel=1e-6, abs=1e-12 * f_n)


def test_clearance_force_zero_out_of_contact(contact_params):
    p = contact_params
    ecc = np.array([0.6, -0.7]) * p["clearance"]  # |e| < c
    (q_gen, f_n, f_t, pen, *_), jac_pos, jac_vel = _call(p, ecc, [0.01, 0.02], 0.3, 0.1)
    assert pen < 0.0 and f_n == 0.0 and f_t == 0.0
    np.testing.assert_array_equal(q_gen, 0.0)
    np.testing.assert_array_equal(jac_pos, 0.0)
    np.testing.assert_array_equal(jac_vel, 0.0)
    # |e| = 0 exactly must not divide by zero
    (q_gen, f_n, *_), jac_pos, jac_vel = _call(p, [0.0, 0.0], [0.01, 0.02], 0.3, 0.1)
    assert f_n == 0.0 and np.all(q_gen == 0.0) and np.all(jac_pos == 0.0) and np.all(jac_vel == 0.0)
