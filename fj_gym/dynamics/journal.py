"""One journal in one bearing: the single-impact validation system (SPEC §1.3, §2).

"One joint, everything else locked or massive": a free journal of mass m [kg]
moves in the plane of a fixed bearing. Coordinates x = e = (e_u, e_w) [m],
the eccentricity of the journal centre; no gravity, no rotation (the relative
spin q̇ is 0, so with friction on the slip is the tangential rate ė·t only).

    m ë = Q_contact(e, ė)

Q_contact comes from the same compiled `clearance_force` as the arm (the
contact law is not re-implemented here), and the approach speed δ̇⁽⁻⁾ is
latched with the arm's logic: `arm_system.approach_speed` is reused as is,
and `system_commit` below repeats `_arm_commit` for one joint (latch =
max(normal rate at the start of the onset step, floor) on the first accepted
step with δ > 0; released when the gap opens again; `pre_rate` is the normal
rate of the last accepted state).

`simulate_impact` starts the journal just inside the clearance, moving
radially outward, integrates one impact with the generic `advance` driver
(dyadic step refinement, local-error control) and measures the restitution,
the contact duration and the peak force. `reference_impact` is the
independent check: a plain-Python force law integrated by scipy's DOP853/Radau
at rtol 1e-11.
"""
from __future__ import annotations

import math
from collections import namedtuple
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..integrators.genalpha import (N_STATS, STAT_FORCED, STAT_NEWTON_ITERATIONS, STAT_REJECTED, STAT_STEPS,
                                   advance, coefficient_array, generalized_alpha, initial_acceleration,
                                   make_newton_cache)
from ..integrators.interface import register_system
from .arm_system import approach_speed
from .contact import FLORES, LANKARANI_NIKRAVESH, clearance_force, hysteresis_factor

LAW_IDS = {"lankarani-nikravesh": LANKARANI_NIKRAVESH, "ln": LANKARANI_NIKRAVESH,
           "flores": FLORES}

# history columns written by system_commit for every accepted step
H_T, H_PEN, H_RATE, H_FN, H_FT, H_EU, H_EW, H_VU, H_VW = range(9)
HISTORY_COLUMNS = ("t", "penetration", "normal_rate", "normal_force", "friction_force", "e_u", "e_w",
                   "v_u", "v_w")

# The journal groups its arrays as the arm does (parameters, latches), so the arm's
# `approach_speed` reads both.
JournalParameters = namedtuple("JournalParameters", [
    "mass",               # (1,) kg
    "clearance",          # (1,) c = R_B − R_J [m]
    "journal_radius",     # (1,) R_J [m]
    "contact_stiffness",  # (1,) K [N/m^1.5]
    "chi",                # (1,) hysteresis factor χ [-]
    "friction",           # (4,) μ_s, μ_d, v_s [m/s], v_d [m/s]
    "approach_floor",     # (1,) floor of the latched approach speed [m/s]
])
JournalLatches = namedtuple("JournalLatches", [
    "latch",           # (1,) latched δ̇⁽⁻⁾ [m/s]; 0 = not in contact
    "pre_rate",        # (1,) normal rate of the last accepted state [m/s]
    "contact_events",  # (1,) int64, number of contact onsets
    "peak_force",      # (1,) largest accepted-step F_N [N]
    "onset_latch",     # (1,) the latch value set at the last contact onset [m/s]
])
JournalHistory = namedtuple("JournalHistory", [
    "rows",   # (capacity, 9) accepted-step record, columns HISTORY_COLUMNS
    "count",  # (1,) int64, accepted steps seen (rows written = min(count, capacity))
])
JournalSystem = namedtuple("JournalSystem", ["parameters", "latches", "history"])


def contact_law_id(law) -> int:
    """0 / 'lankarani-nikravesh' / 'ln' → 0, 1 / 'flores' → 1."""
    if isinstance(law, str):
        key = law.strip().lower()
        if key not in LAW_IDS:
            raise ValueError(f"law must be one of {sorted(LAW_IDS)} or 0/1 (got {law!r})")
        return LAW_IDS[key]
    if law in (LANKARANI_NIKRAVESH, FLORES):
        return int(law)
    raise ValueError(f"law must be 0 (Lankarani–Nikravesh) or 1 (Flores) (got {law!r})")


def journal_system(mass: float, stiffness: float, restitution: float, law=LANKARANI_NIKRAVESH,
                   clearance: float = 0.25e-3, journal_radius: float = 19.75e-3,
                   approach_floor: float = 1e-4, friction=None, history_capacity: int = 200_000) -> JournalSystem:
    """Pack the journal–bearing pair into a JournalSystem.

    friction: None (off: μ_s = μ_d = 0) or (μ_s, μ_d, v_s [m/s], v_d [m/s]).
    """
    for name, value in (("mass", mass), ("stiffness", stiffness), ("clearance", clearance),
                        ("journal_radius", journal_radius), ("approach_floor", approach_floor)):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be finite and > 0 (got {value!r})")
    if not (0.0 < restitution <= 1.0):
        raise ValueError(f"restitution must be in (0, 1] (got {restitution!r})")
    law_id = contact_law_id(law)
    if friction is None:
        friction = (0.0, 0.0, 1e-4, 1e-3)
    friction = np.array(friction, dtype=float)
    if friction.shape != (4,) or not (0 <= friction[1] <= friction[0]) or not (0 < friction[2] < friction[3]):
        raise ValueError("friction: need (mu_s, mu_d, v_s, v_d) with 0 <= mu_d <= mu_s and 0 < v_s < v_d")
    parameters = JournalParameters(
        mass=np.array([float(mass)]), clearance=np.array([float(clearance)]),
        journal_radius=np.array([float(journal_radius)]), contact_stiffness=np.array([float(stiffness)]),
        chi=np.array([hysteresis_factor(float(restitution), law_id)]), friction=friction,
        approach_floor=np.array([float(approach_floor)]))
    latches = JournalLatches(latch=np.zeros(1), pre_rate=np.zeros(1), contact_events=np.zeros(1, dtype=np.int64),
                             peak_force=np.zeros(1), onset_latch=np.zeros(1))
    history = JournalHistory(rows=np.zeros((max(int(history_capacity), 1), len(HISTORY_COLUMNS))),
                             count=np.zeros(1, dtype=np.int64))
    return JournalSystem(parameters=parameters, latches=latches, history=history)


@njit(cache=True)
def journal_contact(system, x, v, jac_pos, jac_vel):
    """clearance_force for the journal: (Q (3,), F_N, F_T, penetration, normal rate, slip).

    Uses the arm's approach_speed (latched value, or the floored pre-step rate
    before the latch is set). jac_pos / jac_vel (3, 3) are filled in.
    """
    parameters = system.parameters
    fr = parameters.friction
    return clearance_force(x[:2], v[:2], 0.0, parameters.clearance[0], parameters.journal_radius[0],
                           parameters.contact_stiffness[0], parameters.chi[0], approach_speed(system, 0),
                           fr[0], fr[1], fr[2], fr[3], jac_pos, jac_vel)


def _journal_residual(system, t, x, v, acc):
    jac_p = np.empty((3, 3))
    jac_v = np.empty((3, 3))
    q_gen, f_n, f_t, pen, rate_n, slip = journal_contact(system, x, v, jac_p, jac_v)
    residual = np.empty(2)
    residual[0] = system.parameters.mass[0] * acc[0] - q_gen[0]
    residual[1] = system.parameters.mass[0] * acc[1] - q_gen[1]
    return residual


def _journal_matrix(system, t, x, v, acc, beta_prime, gamma_prime):
    jac_p = np.empty((3, 3))
    jac_v = np.empty((3, 3))
    journal_contact(system, x, v, jac_p, jac_v)
    matrix = np.zeros((2, 2))
    for a in range(2):
        matrix[a, a] = system.parameters.mass[0]
        for b in range(2):
            # K_t = −∂Q/∂e, C_t = −∂Q/∂ė (clearance_force zeroes them out of contact)
            matrix[a, b] -= beta_prime * jac_p[a, b] + gamma_prime * jac_v[a, b]
    return matrix


def _journal_commit(system, t, x, v, acc):
    jac_p = np.empty((3, 3))
    jac_v = np.empty((3, 3))
    # Same order as _arm_commit: the state is evaluated with the approach
    # speed in force during the step, then the latch is updated.
    q_gen, f_n, f_t, pen, rate_n, slip = journal_contact(system, x, v, jac_p, jac_v)
    latches = system.latches
    if pen > 0.0:
        if latches.latch[0] == 0.0:
            latches.latch[0] = max(latches.pre_rate[0], system.parameters.approach_floor[0])
            latches.contact_events[0] += 1
            latches.onset_latch[0] = latches.latch[0]
        if f_n > latches.peak_force[0]:
            latches.peak_force[0] = f_n
    else:
        latches.latch[0] = 0.0
    latches.pre_rate[0] = rate_n
    history = system.history
    row = history.count[0]
    if row < history.rows.shape[0]:
        h = history.rows
        h[row, 0], h[row, 1], h[row, 2], h[row, 3], h[row, 4] = t, pen, rate_n, f_n, f_t
        h[row, 5], h[row, 6], h[row, 7], h[row, 8] = x[0], x[1], v[0], v[1]
    history.count[0] = row + 1
    return None


@njit(cache=True)
def _run_impact(system, coeffs, x, v, acc, a_var, units_per_base, unit, n_base_max, tail_base_steps,
                max_level, error_atol, newton_tol, max_iter, stats, cache):
    """Advance one base step at a time (same step control as one long call,
    since every chunk is a multiple of every refined span) until the first
    contact has ended and `tail_base_steps` more base steps have passed.

    Returns (base steps taken, status): 0 = done, 1 = window exhausted
    before separation, −1 = integrator failure.
    """
    level = 0
    separated_at = -1
    for k in range(n_base_max):
        level = advance(system, coeffs, x, v, acc, a_var, k * units_per_base * unit, units_per_base, unit,
                        level, max_level, error_atol, newton_tol, max_iter, stats, cache)
        if level < 0:
            return k + 1, -1
        if separated_at < 0 and system.latches.contact_events[0] > 0 and system.latches.latch[0] == 0.0:
            separated_at = k
        if separated_at >= 0 and k - separated_at >= tail_base_steps:
            return k + 1, 0
    return n_base_max, 1


@dataclass
class ImpactResult:
    """One journal–bearing impact measured on the generalized-α integrator.

    restitution: exit / approach normal speed, the exit speed taken in free
    flight after the algorithmic-acceleration tail has decayed (see
    `simulate_impact`). restitution_first_open: the same from the first
    accepted state with the gap open. Times [s], forces [N], speeds [m/s].
    """

    restitution: float
    restitution_first_open: float
    approach_speed: float
    exit_speed: float
    latched_approach_speed: float
    contact_time: float
    t_onset: float
    t_separation: float
    peak_force: float
    max_penetration: float
    steps: int
    rejected_steps: int
    newton_iterations: int
    forced_acceptances: int
    contact_steps: int
    min_step: float
    contact_events: int
    finite: bool
    status: int
    history: np.ndarray


def hertz_scales(mass: float, stiffness: float, approach_speed: float) -> tuple[float, float]:
    """Elastic (c_e = 1) Hertz impact: (max penetration [m], contact time [s]).

    δ_max = (5 m v²/(4K))^(2/5), T ≈ 2.943 δ_max / v.
    """
    speed = max(abs(approach_speed), 1e-300)
    pen = (5.0 * mass * speed * speed / (4.0 * stiffness)) ** 0.4
    return pen, 2.9432 * pen / speed


def _crossing(t0, g0, t1, g1):
    """Linear-interpolated time where g goes through 0 between (t0, g0) and (t1, g1)."""
    if g1 == g0:
        return t1
    return t0 + (t1 - t0) * (-g0) / (g1 - g0)


def simulate_impact(mass: float, stiffness: float, restitution: float, approach_speed: float, law=0,
                    clearance: float = 0.25e-3, journal_radius: float = 19.75e-3, rho_inf: float = 0.8,
                    base_step: float = 1e-4, max_level: int = 8, atol: float | None = None,
                    newton_tol: float | None = None, max_iter: int = 12, approach_floor: float = 1e-4,
                    friction=None, initial_gap: float | None = None, direction=(1.0, 0.0),
                    tail_base_steps: int = 20, window_contact_times: float = 4.0,
                    history_capacity: int | None = None) -> ImpactResult:
    """Integrate one journal–bearing impact with `advance` and measure it.

    Long: the set-up of the single-journal system, the stepping loop and the measurement of
    the impact (onset, peak, separation, restitution) share the loop's state; they are one
    validation experiment, kept in one place so that it reads as one.

    Start: e = (c − gap)·d, ė = approach_speed·d (radially outward along the
    unit direction d), journal in free flight; gap defaults to
    0.37·approach_speed·base_step so the onset falls inside a base step.
    atol [m]: local-error tolerance on e (default 1e-4·δ_max of the elastic
    Hertz impact, so the test is scale-free); newton_tol [m/s] default
    1e-9·approach_speed.

    Exit speed. After separation the exact motion is free flight (no force,
    no gravity), so the exit speed is any free-flight velocity. On the
    generalized-α grid the state at the first accepted step with the gap open
    is not yet that: the acceleration-like variable a (which lags ẍ by about
    (α_f − α_m)h) still carries the last part of the impulse and decays as
    (−α_m/(1−α_m))^k, so v keeps changing for a few steps. We therefore take
    the exit speed from the state `tail_base_steps` base steps after
    separation (the tail is < 1e-6 of itself by then; this is the velocity the
    journal carries across the clearance to the next impact) and report the
    first-open-gap value too (restitution_first_open). Onset and separation
    times are linear interpolations of δ between the bracketing accepted
    steps (the onset side is exact free flight); contact_time is their
    difference; peak_force and max_penetration are over accepted steps.
    """
    if not (math.isfinite(approach_speed) and approach_speed > 0):
        raise ValueError(f"approach_speed must be finite and > 0 (got {approach_speed!r})")
    if not (isinstance(max_level, int) and 0 <= max_level <= 30):
        raise ValueError(f"max_level must be an int in [0, 30] (got {max_level!r})")
    pen_scale, t_hertz = hertz_scales(mass, stiffness, approach_speed)
    if atol is None:
        atol = 1e-4 * pen_scale
    if newton_tol is None:
        newton_tol = 1e-9 * approach_speed
    if initial_gap is None:
        initial_gap = 0.37 * approach_speed * base_step
    if not (0 < initial_gap < clearance):
        raise ValueError(f"initial_gap must be in (0, clearance) (got {initial_gap!r})")
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d)
    t_onset_exact = initial_gap / approach_speed
    n_base_max = int(math.ceil((t_onset_exact + window_contact_times * t_hertz) / base_step)) + tail_base_steps + 2
    if history_capacity is None:
        history_capacity = min(4 * n_base_max + 64 * (1 << max_level) + 1024, 5_000_000)
    system = journal_system(mass, stiffness, restitution, law, clearance, journal_radius, approach_floor,
                            friction, history_capacity)
    x = (clearance - initial_gap) * d
    v = approach_speed * d
    acc = initial_acceleration(system, 0.0, x, v)
    a_var = acc.copy()
    # the first accepted step's "start of step" normal rate
    system.latches.pre_rate[0] = float(v @ d)
    coeffs = coefficient_array(generalized_alpha(rho_inf))
    units_per_base = 1 << max_level
    unit = base_step / units_per_base
    error_atol = np.full(2, float(atol))
    stats = np.zeros(N_STATS, dtype=np.int64)
    n_taken, status = _run_impact(system, coeffs, x, v, acc, a_var, units_per_base, unit, n_base_max,
                                  tail_base_steps, max_level, error_atol, float(newton_tol), int(max_iter), stats,
                                  make_newton_cache(2))
    rows = int(min(system.history.count[0], system.history.rows.shape[0]))
    hist = system.history.rows[:rows].copy()
    finite = bool(np.all(np.isfinite(hist)) and np.all(np.isfinite(x)) and np.all(np.isfinite(v)))
    # prepend the initial state (t = 0, free flight)
    first = np.array([[0.0, -initial_gap, approach_speed, 0.0, 0.0, *((clearance - initial_gap) * d),
                       *(approach_speed * d)]])
    hist = np.vstack([first, hist])
    pen = hist[:, H_PEN]
    t = hist[:, H_T]
    inside = np.flatnonzero(pen > 0.0)
    nan = float("nan")
    if inside.size == 0 or status != 0:
        t_on = t_sep = nan
        first_open_speed = nan
        contact_steps = 0
    else:
        i_on = inside[0]
        t_on = _crossing(t[i_on - 1], pen[i_on - 1], t[i_on], pen[i_on])
        after = np.flatnonzero((np.arange(len(pen)) > i_on) & (pen <= 0.0))
        i_off = after[0] if after.size else len(pen) - 1
        t_sep = _crossing(t[i_off - 1], pen[i_off - 1], t[i_off], pen[i_off])
        first_open_speed = -float(hist[i_off, H_VU:H_VW + 1] @ d)
        contact_steps = int(i_off - i_on)
    steps_dt = np.diff(t)
    exit_speed = -float(v @ d)
    return ImpactResult(
        restitution=exit_speed / approach_speed,
        restitution_first_open=first_open_speed / approach_speed,
        approach_speed=float(approach_speed), exit_speed=exit_speed,
        latched_approach_speed=float(system.latches.onset_latch[0]),
        contact_time=t_sep - t_on, t_onset=t_on, t_separation=t_sep,
        peak_force=float(system.latches.peak_force[0]), max_penetration=float(pen.max()),
        steps=int(stats[STAT_STEPS]), rejected_steps=int(stats[STAT_REJECTED]),
        newton_iterations=int(stats[STAT_NEWTON_ITERATIONS]), forced_acceptances=int(stats[STAT_FORCED]),
        contact_steps=contact_steps,
        min_step=float(steps_dt.min()) if steps_dt.size else nan,
        contact_events=int(system.latches.contact_events[0]), finite=finite, status=int(status), history=hist,
    )


# --------------------------------------------------------------------------- reference
@dataclass
class ReferenceImpact:
    """solve_ivp reference of m δ̈ = −F_N(δ, δ̇). Times [s], forces [N]."""

    restitution: float
    contact_time: float
    peak_force: float
    max_penetration: float
    chi: float
    solver_steps: int


def reference_impact(mass: float, stiffness: float, restitution: float, approach_speed: float, law=0,
                     method: str = "DOP853", rtol: float = 1e-11, approach_floor: float = 1e-4,
                     n_dense: int = 20001) -> ReferenceImpact:
    """Independent 1-DOF reference, plain Python force law:

        F_N = max(0, K δ^1.5 (1 + χ δ̇/δ̇⁽⁻⁾)) for δ > 0, else 0,
        χ = 3(1 − c_e²)/4 (LN) or 8(1 − c_e)/(5 c_e) (Flores),
        δ̇⁽⁻⁾ = max(approach speed, floor),

    from δ = 0, δ̇ = approach speed until the terminal event δ = 0 (falling).
    The absolute tolerances are 1e-13 of the Hertz scales (δ_max, v).
    """
    from scipy.integrate import solve_ivp

    law_id = contact_law_id(law)
    ce = float(restitution)
    chi = 8.0 * (1.0 - ce) / (5.0 * ce) if law_id == FLORES else 0.75 * (1.0 - ce * ce)
    latched = max(float(approach_speed), float(approach_floor))
    m, k = float(mass), float(stiffness)

    def force(pen, rate):
        if pen <= 0.0:
            return 0.0
        return max(0.0, k * pen * math.sqrt(pen) * (1.0 + chi * rate / latched))

    def rhs(_t, y):
        return [y[1], -force(y[0], y[1]) / m]

    def separation(_t, y):
        return y[0]
    separation.terminal = True
    separation.direction = -1

    pen_scale, t_hertz = hertz_scales(m, k, approach_speed)
    sol = solve_ivp(rhs, (0.0, 20.0 * t_hertz), [0.0, float(approach_speed)], method=method, rtol=rtol,
                    atol=[1e-13 * pen_scale, 1e-13 * approach_speed], events=separation, dense_output=True)
    if sol.status != 1 or len(sol.t_events[0]) == 0:
        raise RuntimeError(f"reference impact did not separate: {sol.message}")
    t_sep = float(sol.t_events[0][0])
    exit_rate = float(sol.y_events[0][0][1])
    grid = np.linspace(0.0, t_sep, n_dense)
    y = sol.sol(grid)
    forces = np.array([force(p, r) for p, r in zip(y[0], y[1])])
    return ReferenceImpact(restitution=-exit_rate / approach_speed, contact_time=t_sep,
                           peak_force=float(forces.max()), max_penetration=float(y[0].max()), chi=chi,
                           solver_steps=int(sol.t.size))


register_system(JournalSystem, residual=_journal_residual, iteration_matrix=_journal_matrix,
                commit=_journal_commit)
