"""Generalized-α time integration (Chung & Hulbert 1993) in the Arnold & Brüls
(2007) form for nonlinear multibody systems, SPEC §2.

State per step: position x, velocity v, acceleration ẍ and the
acceleration-like variable a, with

    (1 − α_m) a_{n+1} + α_m a_n = (1 − α_f) ẍ_{n+1} + α_f ẍ_n
    x_{n+1} = x_n + h v_n + h²(½ − β) a_n + h² β a_{n+1}
    v_{n+1} = v_n + h(1 − γ) a_n + h γ a_{n+1}

and the equations of motion enforced exactly at t_{n+1}. Each step is a
Newton iteration on ẍ_{n+1} with matrix S = M + γ′C_t + β′K_t,
β′ = h²β(1−α_f)/(1−α_m), γ′ = hγ(1−α_f)/(1−α_m). The matrix is factorised
once per step and refreshed if the iteration stalls (modified Newton).

First-order equations (motor currents) are integrated by the same rule: a
current is the velocity of a charge coordinate whose position nothing reads,
so `v_{n+1} = v_n + h(1−γ)a_n + hγa_{n+1}` is the first-order generalized-α
rule and needs no separate scheme.
"""
from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from .interface import borrowed, system_commit, system_iteration_matrix, system_residual
from .linalg import N_DRIVE_FACTORS, drive_factor, drive_solve, lu_factor, lu_solve, make_profile

Coefficients = namedtuple("Coefficients", ["alpha_m", "alpha_f", "beta", "gamma", "name"])
#: Newton storage kept by the caller across steps (`make_newton_cache`).
NewtonCache = namedtuple("NewtonCache", ["lu", "pivots", "order", "profile", "work", "info", "drive"])
#: The drive-pattern factor's part of it: link coordinate per joint, factors (p, 6), kind (1,).
DriveStorage = namedtuple("DriveStorage", ["links", "factors", "kind"])
# NewtonCache.info fields and NewtonCache.work rows.
INFO_BETA, INFO_GAMMA, INFO_LAST_STEP, INFO_ETA, INFO_ETA_STOPS, INFO_FACTORIZATIONS = range(6)
WORK_DELTA, WORK_SOLVE, WORK_LAST_ACC = range(3)
# Fields of the int64 statistics `advance` accumulates: accepted steps, rejected steps, Newton
# iterations, steps accepted at the finest level with the error over tolerance, finest steps whose
# Newton iteration failed and that `rescue_step` finished.
STAT_STEPS, STAT_REJECTED, STAT_NEWTON_ITERATIONS, STAT_FORCED, STAT_RESCUED = range(5)
N_STATS = 5
# The failure path (`rescue_step`): a finest step whose Newton iteration fails is retried from its
# committed state with RESCUE_NEWTON_FACTOR times the iterations on a fresh factor, then halved up
# to RESCUE_LEVELS more times. It runs only where `advance` used to give up, so every run that
# finished before keeps its bits.
RESCUE_LEVELS = 6
RESCUE_NEWTON_FACTOR = 3


def generalized_alpha(rho_inf: float = 0.8) -> Coefficients:
    """Chung–Hulbert parameters from the high-frequency spectral radius ρ∞ ∈ [0, 1]."""
    rho = float(rho_inf)
    if not (0.0 <= rho <= 1.0) or not math.isfinite(rho):
        raise ValueError(f"rho_inf must be in [0, 1] (got {rho_inf!r})")
    alpha_m = (2.0 * rho - 1.0) / (rho + 1.0)
    alpha_f = rho / (rho + 1.0)
    gamma = 0.5 + alpha_f - alpha_m
    beta = 0.25 * (gamma + 0.5) ** 2
    return Coefficients(alpha_m, alpha_f, beta, gamma, f"generalized-alpha(rho_inf={rho:g})")


def newmark(beta: float = 0.25, gamma: float = 0.5) -> Coefficients:
    """Newmark: α_m = α_f = 0 (default: average acceleration, β = ¼, γ = ½)."""
    if not (beta > 0 and gamma >= 0.5):
        raise ValueError("newmark: need beta > 0 and gamma >= 1/2")
    return Coefficients(0.0, 0.0, float(beta), float(gamma), f"newmark(beta={beta:g},gamma={gamma:g})")


def hht(rho_inf: float = 0.8) -> Coefficients:
    """Hilber–Hughes–Taylor: α_m = 0, α_f = (1 − ρ∞)/(1 + ρ∞) ∈ [0, ⅓], ρ∞ ∈ [½, 1]."""
    rho = float(rho_inf)
    if not (0.5 <= rho <= 1.0):
        raise ValueError(f"hht: rho_inf must be in [1/2, 1] (got {rho_inf!r})")
    alpha_f = (1.0 - rho) / (1.0 + rho)
    gamma = 0.5 + alpha_f
    beta = 0.25 * (1.0 + alpha_f) ** 2
    return Coefficients(0.0, alpha_f, beta, gamma, f"hht(rho_inf={rho:g})")


def paper_printed_alpha(rho_inf: float) -> Coefficients:
    """The paper's eq 13 as printed (α_f = 1/(ρ+1)): kept only to show it is unstable."""
    rho = float(rho_inf)
    alpha_m = (2.0 * rho - 1.0) / (rho + 1.0)
    alpha_f = 1.0 / (rho + 1.0)
    gamma = 0.5 + alpha_f - alpha_m
    beta = 0.25 * (1.0 + alpha_f - alpha_m) ** 2
    return Coefficients(alpha_m, alpha_f, beta, gamma, f"paper-eq13(rho={rho:g})")


METHODS = {"generalized-alpha": generalized_alpha, "newmark": newmark, "hht": hht}


def make_coefficients(method: str = "generalized-alpha", **kwargs) -> Coefficients:
    """Integrator coefficients selectable by name: 'generalized-alpha', 'newmark', 'hht'."""
    if method not in METHODS:
        raise ValueError(f"integrator method must be one of {sorted(METHODS)} (got {method!r})")
    return METHODS[method](**kwargs)


def coefficient_array(coeffs: Coefficients) -> np.ndarray:
    return np.array([coeffs.alpha_m, coeffs.alpha_f, coeffs.beta, coeffs.gamma])


# A factor kept from an earlier step (same β′, γ′) is refreshed as soon as a
# Newton correction fails to shrink by this factor against the previous one.
STALE_CONTRACTION = 0.1
# One-correction stopping on a kept factor (see genalpha_step): Hairer & Wanner's floor of the
# estimate, the largest η it accepts (θ = STALE_CONTRACTION) and how many steps may stop on one
# measured η before a second correction measures it again. Without that bound a factor kept
# through a long smooth swing is never checked: the free-swing energy drift of
# tests/test_energy_arm.py grows from 1e-7 to 6e-3 of the kinetic energy.
UNIT_ROUNDOFF = 2.220446049250313e-16
MAX_ETA = STALE_CONTRACTION / (1.0 - STALE_CONTRACTION)
ETA_REUSES = 8


@njit(cache=True)
def make_newton_cache(n, drive_links=None):
    """Newton storage kept by the caller across steps: a `NewtonCache` of
    lu (n, n), pivots (n,), order (n,), profile (n, 4), work (3, n), info (6,), drive.

    info[INFO_BETA], info[INFO_GAMMA] are the (β′, γ′) the factor was made for,
    so that a later step of the same size starts from it instead of
    refactorising; `advance` keeps the previous accepted ẍ in work[WORK_LAST_ACC]
    and that step's size in info[INFO_LAST_STEP] for the predictor;
    info[INFO_ETA] is η = θ/(1 − θ) for the contraction θ last measured on the
    factor held (the ratio of its first two successive undamped corrections in
    a step) and info[INFO_ETA_STOPS] the steps that have stopped on it since
    (see genalpha_step). NaN: none yet. info[INFO_FACTORIZATIONS] counts the
    factorisations made (a profiling figure). work[WORK_DELTA] holds the Newton
    correction, work[WORK_SOLVE] the solver's scratch.

    drive_links (int64 (p,), optional): the link coordinate of each joint of a
    system whose matrix has the drive pattern of `linalg.drive_factor` (its last
    2p rows are motor and current rows); its factor then eliminates them in
    closed form, bit-identically. drive is a `DriveStorage`; kind[0] = 1 while
    the factor held is a drive_factor one.
    """
    info = np.empty(6)
    info[:] = np.nan
    info[INFO_FACTORIZATIONS] = 0.0
    if drive_links is None:
        links = np.zeros(0, dtype=np.int64)
    else:
        links = np.empty(len(drive_links), dtype=np.int64)
        for j in range(len(drive_links)):
            links[j] = drive_links[j]
    drive = DriveStorage(links, np.zeros((links.shape[0], N_DRIVE_FACTORS)), np.zeros(1, dtype=np.int64))
    return NewtonCache(np.zeros((n, n)), np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64), make_profile(n),
                       np.zeros((3, n)), info, drive)


@njit(cache=True)
def factor_newton(matrix, lu, pivots, order, profile, drive):
    """Factor the iteration matrix into a make_newton_cache's storage (drive form when declared
    and applicable, else lu_factor). Returns False if it is singular."""
    links, factors, kind = drive
    if links.shape[0] > 0 and drive_factor(matrix, links, lu, pivots, order, profile, factors):
        kind[0] = 1
        return True
    kind[0] = 0
    return lu_factor(matrix, lu, pivots, order, profile)


@njit(cache=True)
def solve_newton(lu, pivots, order, profile, drive, rhs, out, work):
    """out ← matrix⁻¹·rhs with the factor factor_newton left in the same storage."""
    links, factors, kind = drive
    if kind[0] == 1:
        drive_solve(links, lu, pivots, order, factors, rhs, out, work)
    else:
        lu_solve(lu, pivots, order, rhs, out, profile, work)


# Inlined into `advance`: a compiled call passing the system costs ~0.2 µs (each of its arrays
# travels separately), once per step. Bit-identical to the called form.
@njit(cache=True, inline="always")
def genalpha_step(system, coeffs, t_new, h, x, v, acc, a_var, newton_tol, max_iter,
                  x_new, v_new, acc_new, a_new, cache=None):
    """One generalized-α step from t_new − h to t_new. Writes the *_new arrays.

    Returns (converged, iterations). Convergence: the last Newton correction
    of the velocities, γ′|Δẍ|, is below newton_tol [SI velocity units].

    Modified Newton: the iteration matrix is factorised at the predictor and
    refreshed every third correction. With a `cache` (make_newton_cache) the
    factor is kept across calls: a step whose β′, γ′ match the cached factor
    starts from it, and refactorises at the current iterate (re-solving the
    same residual) as soon as a correction shrinks by less than
    STALE_CONTRACTION, so a kept factor never slows convergence below that
    rate.

    Stopping: after a correction δ_k the remaining error is about
    η·|δ_k|, η = θ/(1 − θ) for a contraction θ, so |δ_k| ≤ newton_tol bounds
    it for k ≥ 1 (θ ≤ STALE_CONTRACTION there), and at k = 0 on a fresh
    factor (full Newton from the predictor). The first correction on a kept
    factor has no contraction of its own yet: it uses the η last measured on
    that factor, as max(η, u)^0.8 (Hairer & Wanner, Solving ODEs II, IV.8,
    eq. 8.11; u the unit roundoff), and stops when that times |δ_0| is
    ≤ newton_tol. At most ETA_REUSES steps stop so on one measurement; a step
    without a measured θ, past that count, or whose max(η, u)^0.8 exceeds
    MAX_ETA (the η of θ = STALE_CONTRACTION) takes a second correction, which
    measures θ afresh.

    Predictor: ẍ_n, or, when the cache holds the previous accepted step
    (`advance` records it), the linear extrapolation
    ẍ_n + (h/h_prev)(ẍ_n − ẍ_{n−1}). The predictor is only Newton's starting
    point; the converged step satisfies the same tolerance either way.

    Long: the Newton loop with its factor reuse, stopping rules and damping is one iteration
    whose branches share the iterate and the contraction history; it is inlined into `advance`
    (a compiled call passing the system costs ~0.2 µs per step), so splitting it would only
    add calls on the hottest path.
    """
    alpha_m, alpha_f, beta, gamma = coeffs[0], coeffs[1], coeffs[2], coeffs[3]
    n = x.shape[0]
    # The caller holds every argument for the whole call (see `borrowed`).
    system = borrowed(system)
    x, v, acc, a_var = borrowed(x), borrowed(v), borrowed(acc), borrowed(a_var)
    x_new, v_new, acc_new, a_new = borrowed(x_new), borrowed(v_new), borrowed(acc_new), borrowed(a_new)
    scale = (1.0 - alpha_f) / (1.0 - alpha_m)
    beta_prime = h * h * beta * scale
    gamma_prime = h * gamma * scale
    if cache is None:
        lu, pivots, order, profile, work, info, drive = make_newton_cache(n)
    else:
        lu, pivots, order, profile, work, info, drive = borrowed(cache)
    delta = work[WORK_DELTA]
    stale = info[INFO_BETA] == beta_prime and info[INFO_GAMMA] == gamma_prime
    factored_at = 0
    if np.isfinite(info[INFO_LAST_STEP]):
        ratio = h / info[INFO_LAST_STEP]
        previous_acc = work[WORK_LAST_ACC]
        for i in range(n):
            acc_new[i] = acc[i] + ratio * (acc[i] - previous_acc[i])
    else:
        acc_new[:] = acc
    damping = 1.0
    previous = np.inf
    for iteration in range(max_iter):
        for i in range(n):
            a_new[i] = ((1.0 - alpha_f) * acc_new[i] + alpha_f * acc[i] - alpha_m * a_var[i]) / (1.0 - alpha_m)
            x_new[i] = x[i] + h * v[i] + h * h * ((0.5 - beta) * a_var[i] + beta * a_new[i])
            v_new[i] = v[i] + h * ((1.0 - gamma) * a_var[i] + gamma * a_new[i])
        residual = system_residual(system, t_new, x_new, v_new, acc_new)
        # Refactor at the current iterate every third correction: contact that
        # starts inside the step is absent from the predictor's matrix.
        refresh = (iteration == 0 and not stale) or iteration - factored_at >= 3
        while True:
            if refresh:
                matrix = system_iteration_matrix(system, t_new, x_new, v_new, acc_new, beta_prime, gamma_prime)
                info[INFO_FACTORIZATIONS] += 1.0
                if not factor_newton(matrix, lu, pivots, order, profile, drive):
                    info[:INFO_FACTORIZATIONS] = np.nan
                    return False, iteration + 1
                info[INFO_BETA], info[INFO_GAMMA] = beta_prime, gamma_prime
                info[INFO_ETA] = np.nan
                factored_at = iteration
                stale = False
            solve_newton(lu, pivots, order, profile, drive, residual, delta, work[WORK_SOLVE])
            worst = 0.0
            finite = True
            for i in range(n):
                change = abs(delta[i]) * gamma_prime
                if change > worst:
                    worst = change
                elif not np.isfinite(change):
                    finite = False
            if stale and (not finite or not np.isfinite(worst) or worst > STALE_CONTRACTION * previous):
                refresh = True  # the kept factor is too far off: refactor here, same residual
                continue
            break
        if not finite or not np.isfinite(worst):
            return False, iteration + 1
        if iteration == factored_at + 1 and damping == 1.0 and previous > 0.0:
            contraction = worst / previous  # this factor's θ (both corrections undamped)
            info[INFO_ETA] = np.inf
            info[INFO_ETA_STOPS] = 0.0
            if contraction < 1.0:
                info[INFO_ETA] = contraction / (1.0 - contraction)
        # Stick–slip friction falls from μ_s to μ_d (negative slope), where
        # plain Newton can settle into a 2-cycle; halve the step when the
        # correction stops shrinking (natural monotonicity, Deuflhard), and
        # double it back once corrections shrink at least twofold again (a
        # step damped to 1/16 would otherwise crawl for the rest of the
        # iteration).
        if worst > 0.9 * previous and damping > 0.0625:
            damping *= 0.5
        elif damping < 1.0 and worst < 0.5 * previous:
            damping = min(1.0, 2.0 * damping)
        previous = worst
        for i in range(n):
            acc_new[i] -= damping * delta[i]
        converged = worst <= newton_tol
        if stale and iteration == 0:
            eta = info[INFO_ETA]  # NaN (no estimate) stays NaN and does not converge
            if eta < UNIT_ROUNDOFF:
                eta = UNIT_ROUNDOFF
            eta = eta ** 0.8
            converged = eta <= MAX_ETA and eta * worst <= newton_tol and info[INFO_ETA_STOPS] < ETA_REUSES
            if converged:
                info[INFO_ETA_STOPS] += 1
        if converged:
            for i in range(n):
                a_new[i] = ((1.0 - alpha_f) * acc_new[i] + alpha_f * acc[i] - alpha_m * a_var[i]) / (1.0 - alpha_m)
                x_new[i] = x[i] + h * v[i] + h * h * ((0.5 - beta) * a_var[i] + beta * a_new[i])
                v_new[i] = v[i] + h * ((1.0 - gamma) * a_var[i] + gamma * a_new[i])
            return True, iteration + 1
    return False, max_iter


@njit(cache=True)
def advance(system, coeffs, state_x, state_v, state_acc, state_a, t_start, n_units, unit,
            level, max_level, error_atol, newton_tol, max_iter, stats, cache):
    """Integrate from t_start over n_units·unit seconds with dyadic step control.

    The step is h = unit·2^(max_level − level): level 0 is the base step and
    each level halves it, so every step lands on the base grid and on the
    control ticks. The local error estimate for Newmark-type schemes
    (Zienkiewicz & Xie 1991), e_i = h²|β − ⅙||ẍ_{n+1} − ẍ_n|, is weighted by
    error_atol (inf = not controlled). A step with max e_i/atol_i > 1, or whose
    Newton iteration fails, is retried at half the step; at max_level it is
    accepted anyway (counted in stats[STAT_FORCED]) unless Newton failed (returns -1).

    stats (int64[N_STATS]) accumulates accepted steps (stats[STAT_STEPS]), rejected steps
    (STAT_REJECTED), Newton iterations (STAT_NEWTON_ITERATIONS) and error-forced acceptances
    (STAT_FORCED). Returns the new level, or −1 on failure (non-convergence at the finest
    step or a non-finite state, after `rescue_step` failed too).
    cache: a make_newton_cache() tuple kept by the caller across calls (it
    carries the Newton factor and the predictor's history from step to step).
    """
    beta = coeffs[2]
    lte_factor = abs(beta - 1.0 / 6.0)
    n = state_x.shape[0]
    system = borrowed(system)  # held by the caller throughout (see `borrowed`)
    cache = borrowed(cache)
    x_new = np.empty(n)
    v_new = np.empty(n)
    acc_new = np.empty(n)
    a_new = np.empty(n)
    k = 0
    while k < n_units:
        span = 1 << (max_level - level)
        # Never step past the end; the end is on the base grid, so this only
        # triggers if the caller passes a partial window.
        while span > n_units - k:
            level += 1
            span = 1 << (max_level - level)
        h = span * unit
        t_new = t_start + (k + span) * unit
        ok, iterations = genalpha_step(system, coeffs, t_new, h, state_x, state_v, state_acc, state_a,
                                       newton_tol, max_iter, x_new, v_new, acc_new, a_new, cache)
        stats[STAT_NEWTON_ITERATIONS] += iterations
        error = 0.0
        if ok:
            factor = h * h * lte_factor
            for i in range(n):
                e = factor * abs(acc_new[i] - state_acc[i]) / error_atol[i]
                if e > error:
                    error = e
        if (not ok or error > 1.0) and level < max_level:
            stats[STAT_REJECTED] += 1
            level += 1
            continue
        if not ok:
            if not rescue_step(system, coeffs, t_new - h, t_new, h, state_x, state_v, state_acc, state_a,
                               newton_tol, max_iter, stats, cache):
                return -1
            stats[STAT_RESCUED] += 1
            k += span
            continue
        if error > 1.0:
            stats[STAT_FORCED] += 1
        system_commit(system, t_new, x_new, v_new, acc_new)
        cache.work[WORK_LAST_ACC][:] = state_acc  # history for the predictor of the next step
        cache.info[INFO_LAST_STEP] = h
        state_x[:] = x_new
        state_v[:] = v_new
        state_acc[:] = acc_new
        state_a[:] = a_new
        stats[STAT_STEPS] += 1
        k += span
        # Coarsen when the error is well below tolerance and the new step
        # would start on its own grid (LTE ∝ h³: doubling multiplies it by 8).
        if level > 0 and error < 0.0625 and (k % (2 * span)) == 0:
            level -= 1
    return level


# The failure path calls the step rather than inlining a second copy of it.
_called_genalpha_step = njit(cache=True)(genalpha_step.py_func)


@njit(cache=True)
def rescue_step(system, coeffs, t_start, t_end, h, x, v, acc, a_var, newton_tol, max_iter, stats, cache):
    """Failure path of `advance`: integrate [t_start, t_end] (one step h) whose Newton iteration failed.

    From the committed state, the step is retried on a fresh factor with RESCUE_NEWTON_FACTOR × max_iter
    iterations; a sub-step that still fails is halved, down to h / 2^RESCUE_LEVELS, and each
    converged sub-step is committed (contact latches) before the next, so nothing is undone. A
    sub-step that converges lets the next one double again on its own grid. The local-error test
    is not applied below the finest step (the step was accepted there anyway). Updates x, v, acc,
    a_var and stats in place; returns False (the state is then that of the last committed
    sub-step) if a sub-step fails at the deepest level.
    """
    n = x.shape[0]
    x_new = np.empty(n)
    v_new = np.empty(n)
    acc_new = np.empty(n)
    a_new = np.empty(n)
    iterations = RESCUE_NEWTON_FACTOR * max_iter
    sub_units = 1 << RESCUE_LEVELS
    sub_unit = h / sub_units
    level = 0
    k = 0
    while k < sub_units:
        span = 1 << (RESCUE_LEVELS - level)
        step = span * sub_unit
        t_new = t_end if k + span == sub_units else t_start + (k + span) * sub_unit
        cache.info[INFO_BETA] = np.nan  # a fresh factor at the first iterate
        ok, used = _called_genalpha_step(system, coeffs, t_new, step, x, v, acc, a_var, newton_tol, iterations,
                                         x_new, v_new, acc_new, a_new, cache)
        stats[STAT_NEWTON_ITERATIONS] += used
        if not ok:
            if level == RESCUE_LEVELS:
                return False
            stats[STAT_REJECTED] += 1
            level += 1
            continue
        system_commit(system, t_new, x_new, v_new, acc_new)
        cache.work[WORK_LAST_ACC][:] = acc
        cache.info[INFO_LAST_STEP] = step
        x[:] = x_new
        v[:] = v_new
        acc[:] = acc_new
        a_var[:] = a_new
        stats[STAT_STEPS] += 1
        k += span
        if level > 0 and (k % (2 * span)) == 0:
            level -= 1
    return True


@njit(cache=True)
def initial_acceleration(system, t, x, v):
    """Consistent ẍ₀ from M ẍ₀ = F(t, x, v) (the matrix at β′ = γ′ = 0 is M)."""
    n = x.shape[0]
    zero = np.zeros(n)
    residual = system_residual(system, t, x, v, zero)
    matrix = system_iteration_matrix(system, t, x, v, zero, 0.0, 0.0)
    lu, pivots, order, profile, work, info, drive = make_newton_cache(n)
    acc = np.empty(n)
    if not lu_factor(matrix, lu, pivots, order, profile):
        acc[:] = np.nan
        return acc
    lu_solve(lu, pivots, order, residual, acc, profile, work[WORK_SOLVE])
    return -acc
