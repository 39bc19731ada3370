"""Per-component cost of one integration step (the profile behind `fj-perf --profile`)."""
from __future__ import annotations

import time

import numpy as np
from numba import njit

from ..constants import N_JOINTS, PAPER_GAINS
from ..control.backstepping import controller_step
from ..dynamics.arm_system import drive_links
from ..integrators.genalpha import WORK_SOLVE, factor_newton, make_newton_cache, solve_newton
from ..integrators.interface import borrowed, system_commit, system_iteration_matrix, system_residual


@njit(cache=True)
def _time_residual(system, x, v, acc, repeats):
    system = borrowed(system)  # as the integrator passes it
    total = 0.0
    for _ in range(repeats):
        total += system_residual(system, 0.0, x, v, acc)[0]
    return total


@njit(cache=True)
def _time_matrix(system, x, v, acc, repeats):
    system = borrowed(system)  # as the integrator passes it
    total = 0.0
    for _ in range(repeats):
        total += system_iteration_matrix(system, 0.0, x, v, acc, 1e-8, 1e-4)[0, 0]
    return total


@njit(cache=True)
def _time_factor(matrix, links, repeats):
    lu, pivots, order, profile, work, info, drive = make_newton_cache(matrix.shape[0], links)
    for _ in range(repeats):
        factor_newton(matrix, lu, pivots, order, profile, drive)
    return lu[0, 0]


@njit(cache=True)
def _time_solve(matrix, links, repeats):
    n = matrix.shape[0]
    lu, pivots, order, profile, work, info, drive = make_newton_cache(n, links)
    factor_newton(matrix, lu, pivots, order, profile, drive)
    rhs = np.ones(n)
    out = np.empty(n)
    for _ in range(repeats):
        solve_newton(lu, pivots, order, profile, drive, rhs, out, work[WORK_SOLVE])
    return out[0]


@njit(cache=True)
def _time_commit(system, x, v, acc, repeats):
    system = borrowed(system)  # as the integrator passes it
    for _ in range(repeats):
        system_commit(system, 0.0, x, v, acc)
    return system.latches.latch[0]


@njit(cache=True)
def _matrix(system, x, v, acc):
    # A copy: the system's own matrix buffer is rewritten by every later call.
    return system_iteration_matrix(system, 0.0, x, v, acc, 1e-8, 1e-4).copy()


def profile_components(system, x, v, repeats: int = 20000) -> dict:
    """Microseconds per call of each piece of a Newton step, at state (x, v)."""
    acc = np.zeros_like(x)
    matrix = _matrix(system, x, v, acc)
    links = drive_links(system)  # as the closed loop's Newton cache declares them
    timings = {}
    for name, func, args in [
        ("residual (RNEA + forces)", _time_residual, (system, x, v, acc)),
        ("iteration matrix (tangents; CRBA reused while q moves < 1 mrad)", _time_matrix, (system, x, v, acc)),
        ("LU factor (drive rows condensed)", _time_factor, (matrix, links)),
        ("LU factor, general (lu_factor, same matrix)", _time_factor, (matrix, links[:0])),
        ("LU solve", _time_solve, (matrix, links)),
        ("commit (contact latches)", _time_commit, (system, x, v, acc)),
    ]:
        func(*args, 10)
        started = time.perf_counter()
        func(*args, repeats)
        timings[name] = 1e6 * (time.perf_counter() - started) / repeats
    return timings


def controller_microseconds(repeats: int = 5000) -> float:
    """µs per call of one backstepping + PID control tick at a typical state."""
    from ..control.backstepping import ControllerGains, initial_controller_state, make_nominal_model
    from ..task.scenario import make_scenario, reference

    scenario = make_scenario("paper")
    ref = reference(scenario)
    nominal = make_nominal_model(scenario.nominal_arm())
    gains = ControllerGains().array()
    pid = np.tile(np.array(PAPER_GAINS), (N_JOINTS, 1))
    k = len(ref.t) // 3
    args = (nominal, gains, pid, initial_controller_state(), 1e-3, ref.x_d[k] + 1e-3, ref.xd_dot[k], np.ones(N_JOINTS),
            ref.tau_pre[k] * 0.99, ref.x_d[k], ref.xd_dot[k], ref.xd_ddot[k], ref.tau_pre[k], True)
    _time_controller(*args, 10)
    started = time.perf_counter()
    _time_controller(*args, repeats)
    return 1e6 * (time.perf_counter() - started) / repeats


@njit(cache=True)
def _time_controller(nominal, gains, pid, state, dt, q, qd, current, tau_s, xd, xd_dot, xd_ddot, tau_pre, pid_on,
                     repeats):
    voltage = np.zeros(N_JOINTS)
    diagnostics = np.zeros(7)
    for _ in range(repeats):
        controller_step(nominal, gains, pid, state, dt, q, qd, current, tau_s, xd, xd_dot, xd_ddot, tau_pre,
                        pid_on, voltage, diagnostics)
    return voltage[0]
