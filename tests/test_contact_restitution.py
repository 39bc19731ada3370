"""Single journal–bearing impact reproduces the restitution coefficient (SPEC §1.3, §2).

The integrator (generalized-α `advance` stepping a JournalSystem that uses the
compiled `clearance_force`) is checked against an independent solve_ivp
reference with a plain-Python force law, and the reference against the
published restitution table of the two hysteresis laws.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

from fj_gym.dynamics.contact import FLORES, LANKARANI_NIKRAVESH, normal_force
from fj_gym.dynamics.journal import (H_FN, H_FT, journal_system, reference_impact, simulate_impact)
from fj_gym.integrators.genalpha import (N_STATS, advance, coefficient_array, generalized_alpha,
                                         initial_acceleration, make_newton_cache)
from fj_gym.integrators.interface import system_iteration_matrix, system_residual

MASS = 10.0          # kg
STIFFNESS = 1e11     # N/m^1.5
SPEED = 0.1          # m/s
RESTITUTIONS = (0.5, 0.7, 0.9, 0.95)
LAWS = (LANKARANI_NIKRAVESH, FLORES)


@pytest.fixture(scope="module")
def runs():
    out = {}
    for law in LAWS:
        for ce in RESTITUTIONS:
            out[law, ce] = (simulate_impact(MASS, STIFFNESS, ce, SPEED, law),
                            reference_impact(MASS, STIFFNESS, ce, SPEED, law))
    return out


@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("ce", RESTITUTIONS)
def test_integrator_matches_reference(runs, law, ce):
    sim, ref = runs[law, ce]
    assert sim.status == 0 and sim.finite
    assert sim.contact_events == 1
    assert sim.forced_acceptances == 0
    # the latch took the approach speed at the start of the onset step
    assert sim.latched_approach_speed == pytest.approx(SPEED, rel=1e-12)
    assert sim.restitution == pytest.approx(ref.restitution, rel=5e-3)
    # separation bookkeeping: first open-gap state agrees with the free-flight exit speed
    assert sim.restitution_first_open == pytest.approx(sim.restitution, rel=1e-3)
    assert sim.contact_time == pytest.approx(ref.contact_time, rel=1e-2)
    assert sim.peak_force == pytest.approx(ref.peak_force, rel=2e-2)
    assert sim.peak_force <= ref.peak_force * 1.001  # sampled peak cannot exceed the true one by much
    assert sim.contact_steps >= 20                   # the impact is resolved, not stepped over


def test_reference_reproduces_published_table():
    table = {  # (law, c_e): published effective restitution
        (LANKARANI_NIKRAVESH, 0.95): 0.9535,
        (LANKARANI_NIKRAVESH, 0.9): 0.913,
        (LANKARANI_NIKRAVESH, 0.7): 0.796,
        (FLORES, 0.7): 0.683,
    }
    for (law, ce), published in table.items():
        ref = reference_impact(MASS, STIFFNESS, ce, SPEED, law)
        assert ref.restitution == pytest.approx(published, abs=2e-3), (law, ce)
        if ce == 0.7:
            assert 0.4e-3 < ref.contact_time < 0.6e-3
    # the DOP853 reference is converged: an implicit solver agrees
    radau = reference_impact(MASS, STIFFNESS, 0.7, SPEED, LANKARANI_NIKRAVESH, method="Radau")
    dop = reference_impact(MASS, STIFFNESS, 0.7, SPEED, LANKARANI_NIKRAVESH)
    assert radau.restitution == pytest.approx(dop.restitution, rel=1e-7)
    # restitution of the hysteresis model depends on χ only (scale invariance in m, K, v)
    other = reference_impact(1.0, 3e10, 0.7, 0.37, LANKARANI_NIKRAVESH)
    assert other.restitution == pytest.approx(dop.restitution, rel=1e-8)


def test_law_accuracy_against_ce():
    err = {(law, ce): reference_impact(MASS, STIFFNESS, ce, SPEED, law).restitution / ce - 1.0
           for law in LAWS for ce in RESTITUTIONS}
    # Flores: within a few % of c_e down to 0.5 (−0.3 % at 0.95, −2.4 % at 0.7, −5.9 % at 0.5)
    for ce in RESTITUTIONS:
        assert abs(err[FLORES, ce]) < 0.06, ce
    for ce in (0.7, 0.9, 0.95):
        assert abs(err[FLORES, ce]) < 0.025, ce
    # Lankarani–Nikravesh overestimates: ≈ +1.5 % at 0.9, ≈ +13.7 % at 0.7
    assert err[LANKARANI_NIKRAVESH, 0.9] == pytest.approx(0.015, abs=1.5e-3)
    assert err[LANKARANI_NIKRAVESH, 0.7] == pytest.approx(0.137, abs=2e-3)
    for ce in RESTITUTIONS:
        assert err[LANKARANI_NIKRAVESH, ce] > 0.0
    for ce in (0.5, 0.7, 0.9):
        assert abs(err[FLORES, ce]) < abs(err[LANKARANI_NIKRAVESH, ce])


def test_latch_floor_near_zero_approach_speed():
    sim = simulate_impact(MASS, STIFFNESS, 0.7, 1e-9, LANKARANI_NIKRAVESH)
    assert sim.status == 0 and sim.finite
    assert not np.isnan(sim.history).any()
    assert sim.latched_approach_speed == 1e-4       # the floor, not 1e-9
    assert np.isfinite(sim.peak_force) and 0.0 < sim.peak_force < 1.0
    forces = sim.history[:, H_FN]
    assert np.all(np.isfinite(forces)) and np.all(forces >= 0.0)
    # with δ̇⁽⁻⁾ floored at 1e5·δ̇ the damping term is ~1e-5 of itself: nearly elastic
    assert 0.999 < sim.restitution <= 1.0 + 1e-6


@njit(cache=True)
def _settle(system, coeffs, x, v, acc, a_var, n_base, units, unit, max_level, atol, stats, cache):
    level = 0
    for k in range(n_base):
        level = advance(system, coeffs, x, v, acc, a_var, k * units * unit, units, unit, level, max_level,
                        atol, 1e-12, 12, stats, cache)
        if level < 0:
            return level
    return level


def test_latch_floor_contact_starting_at_rest():
    """Journal already pressed into the bearing with zero normal rate: the
    pre-step rate is exactly 0, and only the floor keeps χ/δ̇⁽⁻⁾ finite."""
    # the unfloored law really divides by zero (numba raises, as Python does)
    with pytest.raises(ZeroDivisionError):
        normal_force(1e-7, 0.0, 0.0, STIFFNESS, 0.5)
    system = journal_system(MASS, STIFFNESS, 0.7, LANKARANI_NIKRAVESH)
    clearance = system.parameters.clearance[0]
    x = np.array([clearance + 1e-7, 0.0])
    v = np.zeros(2)
    acc = initial_acceleration(system, 0.0, x, v)
    assert np.all(np.isfinite(acc))
    a_var = acc.copy()
    stats = np.zeros(N_STATS, dtype=np.int64)
    max_level = 8
    coeffs = coefficient_array(generalized_alpha(0.8))
    level = _settle(system, coeffs, x, v, acc, a_var, 30, 1 << max_level, 1e-4 / (1 << max_level), max_level,
                    np.full(2, 1e-10), stats, make_newton_cache(2))
    assert level >= 0
    rows = system.history.rows[:system.history.count[0]]
    assert np.all(np.isfinite(rows)) and np.all(np.isfinite(x)) and np.all(np.isfinite(v))
    assert system.latches.contact_events[0] == 1 and system.latches.onset_latch[0] == 1e-4
    assert np.all(rows[:, H_FN] >= 0.0) and rows[:, H_FN].max() < 1e3  # K δ0^1.5 ≈ 3.2 N, no blow-up
    assert v[0] < 0.0  # pushed back out of the bearing


def test_friction_on_with_zero_spin_is_radially_neutral():
    off = simulate_impact(MASS, STIFFNESS, 0.9, SPEED, FLORES)
    on = simulate_impact(MASS, STIFFNESS, 0.9, SPEED, FLORES, friction=(0.08, 0.05, 1e-4, 1e-3))
    assert np.all(on.history[:, H_FT] == 0.0)  # no slip, so no friction force
    assert on.restitution == pytest.approx(off.restitution, rel=1e-12)
    # direction does not matter (isotropic bearing) up to integrator accuracy: the
    # error test is a per-coordinate max norm, so a tilted impact takes other steps
    tilted = simulate_impact(MASS, STIFFNESS, 0.9, SPEED, FLORES, direction=(0.6, -0.8))
    assert tilted.restitution == pytest.approx(off.restitution, rel=1e-3)


@njit(cache=True)
def _residual(system, x, v, acc):
    return system_residual(system, 0.0, x, v, acc)


@njit(cache=True)
def _matrix(system, x, v, acc, beta_prime, gamma_prime):
    return system_iteration_matrix(system, 0.0, x, v, acc, beta_prime, gamma_prime)


@pytest.mark.parametrize("friction", [None, (0.08, 0.05, 1e-4, 1e-3)])
@pytest.mark.parametrize("slip", [0.0, 3e-4, 5e-3])
def test_iteration_matrix_matches_finite_differences(friction, slip):
    system = journal_system(MASS, STIFFNESS, 0.7, LANKARANI_NIKRAVESH, friction=friction)
    system.latches.latch[0] = SPEED
    angle = 0.3
    n = np.array([math.cos(angle), math.sin(angle)])
    t = np.array([-n[1], n[0]])
    x = (system.parameters.clearance[0] + 5e-6) * n
    v = 0.05 * n + slip * t
    acc = np.zeros(2)
    k_t = _matrix(system, x, v, acc, 1.0, 0.0) - MASS * np.eye(2)
    c_t = _matrix(system, x, v, acc, 0.0, 1.0) - MASS * np.eye(2)
    k_fd = np.empty((2, 2))
    c_fd = np.empty((2, 2))
    for j in range(2):
        dx = np.zeros(2)
        dx[j] = 1e-12
        k_fd[:, j] = (_residual(system, x + dx, v, acc) - _residual(system, x - dx, v, acc)) / 2e-12
        dv = np.zeros(2)
        dv[j] = 1e-8
        c_fd[:, j] = (_residual(system, x, v + dv, acc) - _residual(system, x, v - dv, acc)) / 2e-8
    assert np.abs(k_t - k_fd).max() < 1e-6 * np.abs(k_fd).max()
    assert np.abs(c_t - c_fd).max() < 1e-6 * np.abs(c_fd).max()
