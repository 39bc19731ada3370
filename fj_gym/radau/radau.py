"""The plant integrated by scipy's Radau IIA (order 5) with contact events.

An independent check on the generalized-α integrator: same equations of
motion, different integrator, tight tolerances. Contact onsets and
separations are located as events, so the Lankarani–Nikravesh approach speed
is latched at the exact onset.
"""
from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from numba import njit

from ..integrators.interface import system_iteration_matrix, system_residual
from ..sim.initial import seated_state
from ..dynamics.arm_system import VOLTAGE_INPUT, make_arm_system


@njit(cache=True)
def acceleration(system, t, x, v):
    """ẍ = M⁻¹F(t, x, v) from the system's residual at ẍ = 0 and its mass matrix."""
    zero = np.zeros(x.shape[0])
    residual = system_residual(system, t, x, v, zero)
    mass = system_iteration_matrix(system, t, x, v, zero, 0.0, 0.0)
    return -np.linalg.solve(mass, residual)


@njit(cache=True)
def first_order_jacobian(system, t, x, v):
    """∂[v, ẍ]/∂[x, v] from the system's tangents: ẍ_x = −M⁻¹K_t, ẍ_v = −M⁻¹C_t.

    S(β′, γ′) = M + γ′C_t + β′K_t gives M, C_t and K_t from three calls.
    Rigid-body tangents are omitted as in the integrator; Radau only needs
    the Jacobian for its Newton iteration, not for accuracy.
    """
    n = x.shape[0]
    zero = np.zeros(n)
    # A system may return its own matrix buffer (valid until its next call): keep a copy.
    mass = system_iteration_matrix(system, t, x, v, zero, 0.0, 0.0).copy()
    stiffness = system_iteration_matrix(system, t, x, v, zero, 1.0, 0.0) - mass
    damping = system_iteration_matrix(system, t, x, v, zero, 0.0, 1.0) - mass
    jac = np.zeros((2 * n, 2 * n))
    for i in range(n):
        jac[i, n + i] = 1.0
    jac[n:, :n] = -np.linalg.solve(mass, stiffness)
    jac[n:, n:] = -np.linalg.solve(mass, damping)
    return jac


def simulate_radau(arm, duration, voltage=None, q0=None, rtol=1e-9, atol=1e-12, max_step=np.inf,
                   step_function=None):
    """Integrate the plant with constant (or tick-wise, via step_function(t)) voltage.

    Returns (t (k,), x (k, n), v (k, n)) at the solver's own output points
    concatenated over contact phases, and a dense-output callable x_at(t).
    """
    system = make_arm_system(arm, VOLTAGE_INPUT)
    x0, v0, hold_voltage, _ = seated_state(arm, q0, system)
    system.inputs.command[:] = hold_voltage if voltage is None else voltage
    n = x0.shape[0]
    clear_joints = [j for j in range(6) if system.parameters.ecc_index[j, 0] >= 0]

    def rhs(t, y):
        if step_function is not None:
            system.inputs.command[:] = step_function(t)
        x, v = y[:n], y[n:]
        return np.concatenate([v, acceleration(system, t, x, v)])

    def jacobian(t, y):
        return first_order_jacobian(system, t, y[:n], y[n:])

    def make_event(j):
        iu, iw = system.parameters.ecc_index[j]

        def event(t, y):
            return np.hypot(y[iu], y[iw]) - system.parameters.clearance[j]
        event.terminal = True
        return event

    events = [make_event(j) for j in clear_joints]
    y = np.concatenate([x0, v0])
    t = 0.0
    segments = []
    while t < duration:
        # Only the crossing that changes a joint's contact state counts:
        # onset (upward) for an open joint, separation (downward) in contact.
        for k, j in enumerate(clear_joints):
            events[k].direction = -1.0 if system.latches.latch[j] > 0 else 1.0
        sol = solve_ivp(rhs, (t, duration), y, method="Radau", rtol=rtol, atol=atol, events=events, jac=jacobian,
                        dense_output=True, max_step=max_step)
        if sol.status < 0:
            raise RuntimeError(f"Radau failed at t={sol.t[-1]}: {sol.message}")
        segments.append(sol)
        t = float(sol.t[-1])
        y = sol.y[:, -1].copy()
        if sol.status == 1:
            # Find which joint crossed and flip its contact latch.
            x, v = y[:n], y[n:]
            for k, j in enumerate(clear_joints):
                if sol.t_events[k].size:
                    iu, iw = system.parameters.ecc_index[j]
                    radius = np.hypot(x[iu], x[iw])
                    rate = (x[iu] * v[iu] + x[iw] * v[iw]) / radius
                    if system.latches.latch[j] > 0:
                        system.latches.latch[j] = 0.0
                    else:
                        system.latches.latch[j] = max(rate, system.parameters.approach_floor[0])

    def x_at(times):
        times = np.atleast_1d(times)
        out = np.empty((times.size, 2 * n))
        for i, tq in enumerate(times):
            for sol in segments:
                if sol.t[0] <= tq <= sol.t[-1]:
                    out[i] = sol.sol(tq)
                    break
            else:
                out[i] = segments[-1].sol(tq)
        return out
    return system, x_at
