"""The Newton machinery behind the step's speed: borrowed references, the
profiled LU, the allocation-free contact law and the factor and predictor
history that `make_newton_cache` carries from step to step.

Each speed device must leave the physics alone: the profiled LU and the
scalar contact law are bit-identical to the plain forms, and a step that
starts from a kept (even a wrong) factor converges to the fresh step's
solution within the Newton tolerance.
"""
from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from fj_gym.dynamics.arm_system import make_arm_system
from fj_gym.dynamics.contact import clearance_force, clearance_terms
from fj_gym.integrators import (advance, coefficient_array, generalized_alpha, genalpha_step, initial_acceleration,
                                make_newton_cache)
from fj_gym.integrators.genalpha import (ETA_REUSES, INFO_FACTORIZATIONS, MAX_ETA, N_STATS, STAT_NEWTON_ITERATIONS,
                                         STAT_STEPS)
from fj_gym.integrators.interface import borrowed, system_iteration_matrix, system_residual
from fj_gym.integrators.linalg import lu_factor, lu_solve, make_profile
from fj_gym.presets import paper_arm
from fj_gym.sim import StepControl, seated_state

NEWTON_TOL = 1e-8


@pytest.fixture(scope="module")
def arm_state(pose):
    arm = paper_arm()
    system = make_arm_system(arm)
    x, v, hold, _ = seated_state(arm, pose, system)
    system.inputs.command[:] = hold + np.array([3.0, -3.0, 3.0, 2.0, 2.0, 2.0])
    return arm, system, x, v


# ----------------------------------------------------------------- borrowed
@njit(cache=True)
def _write_through_borrowed(system, value):
    light = borrowed(system)
    light.latches.latch[0] = value
    return light.parameters.chain.mass.sum(), light.latches.latch[0]


def test_borrowed_is_identity_in_python(arm_state):
    _, system, x, _ = arm_state
    assert borrowed(system) is system and borrowed(x) is x


def test_borrowed_system_shares_the_data(arm_state):
    _, system, _, _ = arm_state
    saved = system.latches.latch[0]
    try:
        mass_sum, latch = _write_through_borrowed(system, 0.125)
        assert mass_sum == pytest.approx(system.parameters.chain.mass.sum(), rel=0, abs=0)
        assert latch == 0.125 and system.latches.latch[0] == 0.125
    finally:
        system.latches.latch[0] = saved


# ------------------------------------------------------------- profiled LU
@njit(cache=True)
def _factor_and_solve(matrix, rhs, with_profile):
    n = matrix.shape[0]
    lu = np.zeros((n, n))
    pivots = np.zeros(n, dtype=np.int64)
    order = np.zeros(n, dtype=np.int64)
    out = np.empty(n)
    if with_profile:
        profile = make_profile(n)
        ok = lu_factor(matrix, lu, pivots, order, profile)
        if ok:
            lu_solve(lu, pivots, order, rhs, out, profile, np.empty(n))
    else:
        ok = lu_factor(matrix, lu, pivots, order)
        if ok:
            lu_solve(lu, pivots, order, rhs, out)
    return ok, lu, order, out


def _drive_like(rng, n_link=6):
    """Links dense, plus per joint a motor row (3 entries) and a current row (2), as in the arm."""
    n = n_link + 2 * n_link
    matrix = np.zeros((n, n))
    matrix[:n_link, :n_link] = rng.normal(size=(n_link, n_link))
    matrix[:n_link, :n_link] += n_link * np.eye(n_link)
    for j in range(n_link):
        m, e = n_link + j, 2 * n_link + j
        matrix[j, j] += 1.0
        matrix[j, m] = matrix[m, j] = -rng.uniform(0.1, 1.0)
        matrix[m, m] = rng.uniform(1.0, 2.0)
        matrix[m, e] = -rng.uniform(0.1, 1.0)
        matrix[e, e] = rng.uniform(1.0, 2.0)
        matrix[e, m] = rng.uniform(0.1, 1.0)
    return matrix


@pytest.mark.parametrize("seed", range(12))
def test_profiled_lu_is_bit_identical_and_solves(seed):
    rng = np.random.default_rng(seed)
    if seed % 3 == 0:
        matrix = _drive_like(rng)
    else:
        n = 5 + seed
        matrix = rng.normal(size=(n, n)) * (rng.random((n, n)) < 0.4) + 3.0 * np.eye(n)
    rhs = rng.normal(size=matrix.shape[0])
    ok_a, lu_a, order_a, x_a = _factor_and_solve(matrix, rhs, False)
    ok_b, lu_b, order_b, x_b = _factor_and_solve(matrix, rhs, True)
    assert ok_a and ok_b
    assert np.array_equal(order_a, order_b) and np.array_equal(lu_a, lu_b) and np.array_equal(x_a, x_b)
    # sparsest rows first: the symmetric order is a stable sort by nonzero count
    counts = (matrix != 0).sum(axis=1)
    assert np.array_equal(order_b, np.argsort(counts, kind="stable"))
    assert np.allclose(matrix @ x_b, rhs, rtol=0, atol=1e-10 * np.abs(rhs).max())


def test_profiled_lu_reports_singular_matrices():
    matrix = np.eye(4)
    matrix[2, :] = 0.0
    assert not _factor_and_solve(matrix, np.ones(4), True)[0]
    matrix = np.ones((3, 3))
    assert not _factor_and_solve(matrix, np.ones(3), True)[0]


def test_profiled_lu_on_the_arm_matrix(arm_state):
    _, system, x, v = arm_state
    matrix = _matrix(system, x, v, 1e-8, 1e-4)
    rhs = np.linspace(-1.0, 1.0, matrix.shape[0])
    plain = _factor_and_solve(matrix, rhs, False)
    profiled = _factor_and_solve(matrix, rhs, True)
    assert np.array_equal(plain[1], profiled[1]) and np.array_equal(plain[3], profiled[3])


# ------------------------------------------------------ scalar contact law
@pytest.mark.parametrize("seed", range(6))
def test_clearance_terms_match_clearance_force(seed):
    rng = np.random.default_rng(100 + seed)
    clearance, radius_j, stiffness, chi = 2.5e-4, 0.02, 3e9, 0.1
    for _ in range(50):
        phi = rng.uniform(-np.pi, np.pi)
        r = clearance + rng.choice([-1.0, 1.0]) * 10 ** rng.uniform(-8, -5)
        ecc = r * np.array([np.cos(phi), np.sin(phi)])
        rate = rng.normal(scale=1e-2, size=2)
        rel = rng.normal(scale=1e-1)
        approach = 10 ** rng.uniform(-4, -1)
        for jacobian in (False, True):
            jp_a, jv_a = np.full((3, 3), 7.0), np.full((3, 3), 7.0)
            jp_b, jv_b = np.full((3, 3), 7.0), np.full((3, 3), 7.0)
            q_gen, *rest_a = clearance_force(ecc, rate, rel, clearance, radius_j, stiffness, chi, approach,
                                             0.08, 0.05, 1e-4, 1e-3, jp_a, jv_a, jacobian)
            terms = clearance_terms(ecc[0], ecc[1], rate[0], rate[1], rel, clearance, radius_j, stiffness, chi,
                                    approach, 0.08, 0.05, 1e-4, 1e-3, jp_b, jv_b, jacobian)
            assert np.array_equal(q_gen, np.array(terms[:3])) and list(rest_a) == list(terms[3:])
            assert np.array_equal(jp_a, jp_b) and np.array_equal(jv_a, jv_b)


# ---------------------------------------------- factor kept across steps
@njit(cache=True)
def _matrix(system, x, v, beta_prime, gamma_prime):
    return system_iteration_matrix(system, 0.0, x, v, np.zeros_like(x), beta_prime, gamma_prime)


@njit(cache=True)
def _residual(system, t, x, v, acc):
    return system_residual(system, t, x, v, acc).copy()


def _step(system, coeffs, h, x, v, acc, a_var, cache):
    out = [np.empty_like(x) for _ in range(4)]
    ok, iterations = genalpha_step(system, coeffs, h, h, x, v, acc, a_var, NEWTON_TOL, 20, *out, cache)
    assert ok
    return out, iterations


def _scales(coeffs, h):
    alpha_m, alpha_f, beta, gamma = coeffs
    scale = (1.0 - alpha_f) / (1.0 - alpha_m)
    return h * h * beta * scale, h * gamma * scale


def _first_step_inputs(arm_state):
    """(system, coeffs, h, x, v, ẍ, a): a generalized-α (ρ∞ = 0.8) step of 1e-4 s from the seated fixture state."""
    _, system, x, v = arm_state
    acc = initial_acceleration(system, 0.0, x, v)
    return system, coefficient_array(generalized_alpha(0.8)), 1e-4, x, v, acc, acc.copy()


@pytest.mark.parametrize("kept", ["other state", "wrong matrix"])
def test_step_on_a_kept_factor_converges_to_the_fresh_solution(arm_state, kept):
    """A kept factor only changes Newton's path: the step lands on the fresh step's
    solution (residual ≈ 0) whether the factor is from another state or plainly wrong."""
    system, coeffs, h, x, v, acc, a_var = _first_step_inputs(arm_state)
    fresh, _ = _step(system, coeffs, h, x, v, acc, a_var, None)
    cache = make_newton_cache(x.shape[0])
    beta_prime, gamma_prime = _scales(coeffs, h)
    if kept == "other state":
        x_other = x.copy()
        x_other[system.parameters.rev_index] += 0.02  # beyond the mass-matrix reuse drift
        v_other = v.copy()
        v_other[system.parameters.rev_index] += 0.05
        acc_other = initial_acceleration(system, 0.0, x_other, v_other)
        _step(system, coeffs, h, x_other, v_other, acc_other, acc_other.copy(), cache)
    else:
        lu, pivots, order, profile, work, info, _ = cache
        n = x.shape[0]
        lu[:] = 5.0 * np.eye(n)
        pivots[:] = order[:] = np.arange(n)
        profile[:, 0] = np.arange(n)
        profile[:, 1] = np.arange(n) + 1
        profile[:, 2] = np.arange(n) + 1
        info[0], info[1] = beta_prime, gamma_prime
    assert (cache[5][0], cache[5][1]) == (beta_prime, gamma_prime)  # the next step will start stale
    kept_out, iterations = _step(system, coeffs, h, x, v, acc, a_var, cache)
    if kept == "wrong matrix":
        assert iterations >= 2  # no contraction measured on this factor: a second correction checks it
    # same solution to within the Newton tolerance on the velocities (γ′|Δẍ| ≤ tol per correction)
    assert np.abs(kept_out[1] - fresh[1]).max() < 10 * NEWTON_TOL
    for out in (fresh, kept_out):
        residual = _residual(system, h, out[0], out[1], out[2])
        scale = np.abs(_residual(system, h, out[0], out[1], np.zeros_like(x))).max()
        assert np.abs(residual).max() < 1e-6 * scale


def _kept_factor_step(arm_state, eta, reuses):
    """A step on the factor the previous step made at the same state; eta=None keeps the η that
    step measured, else η is overwritten; reuses: the steps that have already stopped on it."""
    system, coeffs, h, x, v, acc, a_var = _first_step_inputs(arm_state)
    cache = make_newton_cache(x.shape[0])
    fresh, _ = _step(system, coeffs, h, x, v, acc, a_var, cache)  # factors at this state
    info = cache[5]
    info[2] = np.nan  # same predictor as the fresh step (no extrapolation)
    assert 0.0 < info[3] < 1e-6  # the fresh step took two corrections and measured η
    if eta is not None:
        info[3] = eta
    info[4] = reuses
    kept, iterations = _step(system, coeffs, h, x, v, acc, a_var, cache)
    return fresh, kept, iterations, info


def test_one_correction_stop_on_a_kept_factor_follows_the_measured_contraction(arm_state):
    """Hairer–Wanner stopping: a kept factor with a small measured η stops after one correction,
    and the step still lands on the fresh step's solution to within the tolerance."""
    fresh, kept, iterations, info = _kept_factor_step(arm_state, None, 0.0)
    assert iterations == 1 and info[4] == 1.0
    assert np.abs(kept[1] - fresh[1]).max() < 10 * NEWTON_TOL


@pytest.mark.parametrize("eta, reuses, why", [
    (np.nan, 0.0, "no contraction measured"),
    (0.5, 0.0, "estimate above MAX_ETA (θ above STALE_CONTRACTION)"),
    (1e-6, 0.0, "estimated error η^0.8·|δ₀| above the tolerance"),
    (None, float(ETA_REUSES), "estimate used ETA_REUSES times already"),
])
def test_kept_factor_takes_a_second_correction_without_a_usable_estimate(arm_state, eta, reuses, why):
    fresh, kept, iterations, info = _kept_factor_step(arm_state, eta, reuses)
    assert iterations >= 2, why
    assert info[4] == 0.0 and 0.0 < info[3] <= MAX_ETA  # the second correction measured η afresh
    assert np.abs(kept[1] - fresh[1]).max() < 10 * NEWTON_TOL


def test_advance_records_the_predictor_history(arm_state, pose):
    arm, _, _, _ = arm_state
    system = make_arm_system(arm)
    x, v, hold, _ = seated_state(arm, pose, system)
    system.inputs.command[:] = hold
    step = StepControl()
    coeffs = step.coefficient_array()
    units, unit = step.units_per_period(1e-3)
    acc = initial_acceleration(system, 0.0, x, v)
    a_var = acc.copy()
    cache = make_newton_cache(x.shape[0])
    assert np.isnan(cache.info[:INFO_FACTORIZATIONS]).all() and cache.info[INFO_FACTORIZATIONS] == 0.0
    stats = np.zeros(N_STATS, dtype=np.int64)
    level = advance(system, coeffs, x, v, acc, a_var, 0.0, units, unit, 0, step.max_level,
                    step.error_weights(system), step.newton_tol, step.max_newton, stats, cache)
    assert level >= 0 and stats[STAT_STEPS] > 0
    h_last = cache[5][2]
    assert unit <= h_last <= step.base_step
    assert np.isfinite(cache[4][2]).all() and not np.array_equal(cache[4][2], acc)
    assert np.isfinite(cache[5][:2]).all()  # the last factor's (β′, γ′), for the next call
    assert 1 <= cache.info[INFO_FACTORIZATIONS] <= stats[STAT_NEWTON_ITERATIONS]
