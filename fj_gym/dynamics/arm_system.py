"""The full plant as an integrable system: link chain with clearance, joint
springs, motors and motor electrics (SPEC §1.3–1.5).

Coordinates x = [q_link (n_link), θ (6), charge (6)], velocities
v = [q̇_link, θ̇, i]. Nothing reads the charge, so its velocity i is simply
the motor current integrated by the same generalized-α rule.

    M_L(q) q̈ + h(q, q̇) = S_revᵀ τ_s + Q_contact + J_toolᵀ F_impact(t)
    J θ̈ + b θ̇ + τ_s = K_T i                      (voltage mode)
    L di/dt + R i + K_e θ̇ + P = U
    τ_s = k(θ − q_rev) + d(θ̇ − q̇_rev)

In torque mode the motor torque K_T i is replaced by the commanded torque and
the current is frozen (L di/dt = 0).
"""
from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from ..integrators.interface import register_system
from .build import CONTACT_LAW_IDS, build_chain
from .chain import make_workspace, mass_matrix_into, transforms_into
from .clearance_rnea import clearance_rnea_into, eccentricity_directions
from .contact import clearance_force, clearance_terms, hysteresis_factor, normal_force

VOLTAGE_INPUT = 0
TORQUE_INPUT = 1

ArmParameters = namedtuple("ArmParameters", [
    "chain", "rev_index", "ecc_index", "ecc_directions", "tool_body", "tool_point", "gravity",
    "stiffness", "damping", "motor_inertia", "motor_viscous", "torque_constant", "back_emf", "resistance",
    "inductance",
    "clearance", "journal_radius", "contact_stiffness", "chi", "friction", "approach_floor",
])
ArmParameters.__doc__ = """The plant's constants (n_link link coordinates; per-joint arrays have 6 rows).

Geometry:
    chain           Chain (dynamics.chain) of the n_link link bodies
    rev_index       (6,) int64, link coordinate of each joint's angle q_j
    ecc_index       (6, 2) int64, link coordinates of each joint's eccentricity (e_u, e_w); −1 = ideal joint
    ecc_directions  (6, 2, 3) eccentricity directions (R0·u, R0·w) in parent-link axes, derived from the
                    chain (clearance_rnea.eccentricity_directions); zeros for an ideal joint
    tool_body       int64, body carrying the tool point
    tool_point      (3,) tool point in the tool body's frame [m]
    gravity         (3,) gravitational acceleration in base coordinates [m/s²]
Joint springs and motors (link side of the gear):
    stiffness       (6,) spring stiffness k [N·m/rad]
    damping         (6,) spring damping d [N·m·s/rad]
    motor_inertia   (6,) reflected rotor inertia J [kg·m²]
    motor_viscous   (6,) motor viscous friction b [N·m·s/rad]
    torque_constant (6,) joint torque constant K_T [N·m/A]
    back_emf        (6,) back-EMF constant K_e [V·s/rad]
    resistance      (6,) armature resistance R [Ω]
    inductance      (6,) armature inductance L [H]
Clearance contact:
    clearance       (6,) radial clearance c = R_B − R_J [m]; 0 = ideal joint
    journal_radius  (6,) journal radius R_J [m]
    contact_stiffness (6,) Hertz stiffness K [N/m^1.5]
    chi             (6,) hysteresis factor χ [-]
    friction        (4,) μ_s [-], μ_d [-], v_s [m/s], v_d [m/s]
    approach_floor  (1,) floor of the latched approach speed [m/s]
"""

ArmInputs = namedtuple("ArmInputs", ["mode", "command", "motor_disturbance", "impact"])
ArmInputs.__doc__ = """What drives the plant; the caller writes command (and motor_disturbance) between steps.

    mode              (1,) int64, VOLTAGE_INPUT or TORQUE_INPUT
    command           (6,) motor voltage U [V] (voltage mode) or motor torque [N·m] (torque mode)
    motor_disturbance (6,) voltage disturbance P [V] subtracted in the electrical equation (voltage mode)
    impact            (7,) half-sine tool force: t_start [s], duration [s], peak [N], unit direction (3,)
                      in base coordinates, 1.0 when set (0.0: no impact); see checked_impact
"""

ContactLatches = namedtuple("ContactLatches", [
    "latch", "pre_rate", "contact_events", "peak_force", "event_log", "event_count",
])
ContactLatches.__doc__ = """Contact state carried between accepted steps (written by the commit).

    latch           (6,) latched approach speed δ̇⁽⁻⁾ [m/s]; 0 = joint not in contact
    pre_rate        (6,) normal rate of the last accepted state [m/s]
    contact_events  (6,) int64, contact onsets per joint
    peak_force      (6,) largest accepted-step normal force F_N [N]
    event_log       (EVENT_LOG_CAPACITY, 3) onsets: time [s], joint index, latched approach speed [m/s]
    event_count     (1,) int64, onsets seen (rows written = min(event_count, EVENT_LOG_CAPACITY))
"""

ArmScratch = namedtuple("ArmScratch", [
    "workspace", "link_forces", "residual_forces", "matrix_forces", "contact_jacobians", "impact_force",
    "iteration_matrix", "cached_mass", "cached_mass_at", "cached_mass_valid",
])
ArmScratch.__doc__ = """Buffers that let residual and matrix evaluations allocate nothing (n = n_link + 12).

Only valid until the next call that writes them; nothing in them is state.

    workspace          chain workspace (dynamics.chain.make_workspace) of the n_link bodies
    link_forces        (n_link,) rigid-body generalized forces of the clearance RNEA [N, N·m]
    residual_forces    (n,) applied forces on the residual path [N, N·m, V]
    matrix_forces      (n,) the same on the matrix path (the integrator still holds the residual)
    contact_jacobians  (2, 3, 3) one joint's ∂Q/∂(e_u, e_w, q) and ∂Q/∂(ė_u, ė_w, q̇)
    impact_force       (3,) tool force in base coordinates [N]
    iteration_matrix   (n, n) S = M + γ′C_t + β′K_t
    cached_mass        (n_link, n_link) link mass matrix kept for reuse (MASS_REUSE_DRIFT_RAD)
    cached_mass_at     (n_link,) link coordinates it was computed at [m, rad]
    cached_mass_valid  (1,) 1.0 once cached_mass holds a matrix
"""

ArmSystem = namedtuple("ArmSystem", ["parameters", "inputs", "latches", "scratch"])
ArmSystem.__doc__ = """The plant as an integrable system (see integrators.interface): ArmParameters,
ArmInputs, ContactLatches and ArmScratch, all plain arrays (make_arm_system)."""

# The Newton matrix reuses the link mass matrix until a joint angle has moved
# this far [rad]: modified Newton only needs an approximate matrix, and the
# CRBA is a fifth of a step's cost. Exact M whenever β′ = γ′ = 0 (mass-matrix use).
MASS_REUSE_DRIFT_RAD = 1e-3

EVENT_LOG_CAPACITY = 4096


def checked_impact(impact) -> list:
    """Validate (t_start [s], duration [s], peak [N], direction (3,)) → the packed row."""
    try:
        t_start, duration, peak, direction = impact
    except (TypeError, ValueError):
        raise ValueError("impact must be (t_start [s], duration [s], peak [N], direction (3,))") from None
    for name, value in (("t_start", t_start), ("duration", duration), ("peak", peak)):
        if not np.isfinite(value):
            raise ValueError(f"impact {name} must be finite (got {value!r})")
    if t_start < 0 or duration <= 0:
        raise ValueError(f"impact needs t_start >= 0 and duration > 0 (got {t_start!r}, {duration!r})")
    direction = np.asarray(direction, dtype=float)
    norm = np.linalg.norm(direction) if direction.shape == (3,) else np.nan
    if not (np.isfinite(norm) and norm > 0):
        raise ValueError(f"impact direction must be a finite nonzero 3-vector (got {direction!r})")
    return [float(t_start), float(duration), float(peak), *(direction / norm), 1.0]


def make_arm_system(arm, input_mode: int = VOLTAGE_INPUT, impact=None) -> ArmSystem:
    """Pack an ArmModel into an ArmSystem of plain arrays.

    impact: None or (t_start [s], duration [s], peak [N], direction (3,)).
    """
    layout = build_chain(arm)
    law = CONTACT_LAW_IDS[arm.contact_law]
    chi = np.array([hysteresis_factor(ce, law) for ce in arm.restitution])
    impact_array = np.zeros(7)
    if impact is not None:
        impact_array[:] = checked_impact(impact)
    n_link = len(layout.chain.parent)
    n = n_link + 12
    parameters = ArmParameters(
        chain=layout.chain, rev_index=layout.rev_index, ecc_index=layout.ecc_index,
        # Also checks the chain layout the composite-joint RNEA assumes.
        ecc_directions=eccentricity_directions(layout.chain, layout.rev_index, layout.ecc_index),
        tool_body=np.int64(layout.tool_body), tool_point=layout.tool_point, gravity=arm.gravity.copy(),
        stiffness=arm.stiffness.copy(), damping=arm.damping.copy(),
        motor_inertia=arm.reflected_rotor_inertia, motor_viscous=arm.motor_viscous.copy(),
        torque_constant=arm.joint_torque_constant, back_emf=arm.back_emf_constant,
        resistance=arm.resistance.copy(), inductance=arm.inductance.copy(),
        clearance=arm.clearance.copy(), journal_radius=arm.journal_radius, contact_stiffness=arm.contact_stiffness,
        chi=chi, friction=np.array([arm.mu_static, arm.mu_dynamic, arm.v_static, arm.v_dynamic]),
        approach_floor=np.array([arm.approach_speed_floor]),
    )
    inputs = ArmInputs(mode=np.array([input_mode], dtype=np.int64), command=np.zeros(6),
                       motor_disturbance=np.zeros(6), impact=impact_array)
    latches = ContactLatches(latch=np.zeros(6), pre_rate=np.zeros(6), contact_events=np.zeros(6, dtype=np.int64),
                             peak_force=np.zeros(6), event_log=np.zeros((EVENT_LOG_CAPACITY, 3)),
                             event_count=np.zeros(1, dtype=np.int64))
    scratch = ArmScratch(
        workspace=make_workspace(n_link), link_forces=np.zeros(n_link), residual_forces=np.zeros(n),
        matrix_forces=np.zeros(n), contact_jacobians=np.zeros((2, 3, 3)), impact_force=np.zeros(3),
        iteration_matrix=np.zeros((n, n)), cached_mass=np.zeros((n_link, n_link)), cached_mass_at=np.zeros(n_link),
        cached_mass_valid=np.zeros(1),
    )
    return ArmSystem(parameters=parameters, inputs=inputs, latches=latches, scratch=scratch)


def n_link_coordinates(system) -> int:
    return int(system.parameters.chain.parent.shape[0])


def drive_links(system) -> np.ndarray:
    """The link coordinate r_j of each joint, for make_newton_cache(n, drive_links): the iteration
    matrix (`_arm_matrix`) writes a motor row n_l + j only at (m, r_j), (m, m), (m, e), a current
    row n_l + 6 + j only at (e, m), (e, e), and nothing else in their columns but (r_j, m), which is
    the pattern linalg.drive_factor condenses (tests/test_drive_factor.py checks it)."""
    return np.asarray(system.parameters.rev_index, dtype=np.int64).copy()


@njit(cache=True)
def impact_force(system, t):
    """Half-sine tool force [N] in base coordinates at time t [s] (a view of a system buffer)."""
    return half_sine_force(system.inputs.impact, t, system.scratch.impact_force)


@njit(cache=True)
def half_sine_force(imp, t, out):
    """The packed impact row `imp` (see checked_impact) at time t [s], written into out (3,) [N].

    Takes arrays rather than the system: the residual calls it at every Newton iteration, and a
    call taking the system passes each of its ~60 arrays separately."""
    out[:] = 0.0
    if imp[6] > 0.0 and imp[0] <= t <= imp[0] + imp[1]:
        magnitude = imp[2] * np.sin(np.pi * (t - imp[0]) / imp[1])
        out[0] = magnitude * imp[3]
        out[1] = magnitude * imp[4]
        out[2] = magnitude * imp[5]
    return out


@njit(cache=True)
def latched_or_pre_rate(latch, pre_rate, floor):
    """δ̇⁽⁻⁾ [m/s] from one joint's latch, pre-step normal rate and floor (see approach_speed).
    A function of scalars, so the inlined residual and matrix hold no conditional expression."""
    if latch > 0.0:
        return latch
    return max(pre_rate, floor)


@njit(cache=True)
def approach_speed(system, j):
    """Latched δ̇⁽⁻⁾ [m/s]; before the latch is set, the pre-step normal rate.

    Any system with latches.latch, latches.pre_rate and parameters.approach_floor (the arm, the journal)."""
    latches = system.latches
    return latched_or_pre_rate(latches.latch[j], latches.pre_rate[j], system.parameters.approach_floor[0])


@njit(cache=True)
def spring_torque(system, x, v):
    """τ_s = k(θ − q) + d(θ̇ − q̇) [N·m] per joint."""
    parameters = system.parameters
    n_link = parameters.chain.parent.shape[0]
    tau = np.empty(6)
    for j in range(6):
        r = parameters.rev_index[j]
        tau[j] = parameters.stiffness[j] * (x[n_link + j] - x[r]) + parameters.damping[j] * (v[n_link + j] - v[r])
    return tau


@njit(cache=True)
def _joint_contact(system, j, x, v, jac_p, jac_v, ecc, ecc_rate, with_jacobian):
    """clearance_force for joint j (which has clearance) at state (x, v)."""
    parameters = system.parameters
    iu, iw = parameters.ecc_index[j, 0], parameters.ecc_index[j, 1]
    ecc[0], ecc[1] = x[iu], x[iw]
    ecc_rate[0], ecc_rate[1] = v[iu], v[iw]
    fr = parameters.friction
    return clearance_force(ecc, ecc_rate, v[parameters.rev_index[j]], parameters.clearance[j],
                           parameters.journal_radius[j], parameters.contact_stiffness[j], parameters.chi[j],
                           approach_speed(system, j), fr[0], fr[1], fr[2], fr[3], jac_p, jac_v, with_jacobian)


@njit(cache=True)
def tool_position(system, x):
    """Tool point in base coordinates [m] at state x.

    Walks from the tool body to the base, p ← R_b p + p_b, so it needs neither
    world rotations nor temporaries (it runs at every output row); the body
    transforms go into the system's workspace, which every dynamics call
    rewrites before reading.
    """
    parameters = system.parameters
    chain = parameters.chain
    rot, pos = system.scratch.workspace[0], system.scratch.workspace[1]
    transforms_into(chain, x[:chain.parent.shape[0]], rot, pos)
    px, py, pz = parameters.tool_point[0], parameters.tool_point[1], parameters.tool_point[2]
    b = parameters.tool_body
    while b >= 0:
        r = rot[b]
        px, py, pz = (r[0, 0] * px + r[0, 1] * py + r[0, 2] * pz + pos[b, 0],
                      r[1, 0] * px + r[1, 1] * py + r[1, 2] * pz + pos[b, 1],
                      r[2, 0] * px + r[2, 1] * py + r[2, 2] * pz + pos[b, 2])
        b = chain.parent[b]
    out = np.empty(3)
    out[0], out[1], out[2] = px, py, pz
    return out


@njit(cache=True)
def normal_forces_into(system, x, v, out):
    """Contact normal force F_N [N] of each joint into out (6,) (0 for ideal joints); the same
    contact law and approach speed as the residual, so equal to contact_state(...)[:, 0]."""
    parameters = system.parameters
    jac_p = system.scratch.contact_jacobians[0]
    jac_v = system.scratch.contact_jacobians[1]
    fr = parameters.friction
    latch, pre_rate, floor = system.latches.latch, system.latches.pre_rate, parameters.approach_floor[0]
    for j in range(6):
        out[j] = 0.0
        iu = parameters.ecc_index[j, 0]
        if iu < 0:
            continue
        iw = parameters.ecc_index[j, 1]
        approach = latched_or_pre_rate(latch[j], pre_rate[j], floor)  # = approach_speed(system, j)
        terms = clearance_terms(x[iu], x[iw], v[iu], v[iw], v[parameters.rev_index[j]], parameters.clearance[j],
                                parameters.journal_radius[j], parameters.contact_stiffness[j], parameters.chi[j],
                                approach, fr[0], fr[1], fr[2], fr[3], jac_p, jac_v, False)
        out[j] = terms[3]


@njit(cache=True)
def contact_state(system, x, v):
    """Per joint: normal force [N], friction force [N], penetration [m], normal rate [m/s]."""
    out = np.zeros((6, 4))
    jac = np.empty((2, 3, 3))
    ecc = np.empty((2, 2))
    for j in range(6):
        if system.parameters.ecc_index[j, 0] < 0:
            continue
        q_gen, f_n, f_t, pen, rate_n, slip = _joint_contact(system, j, x, v, jac[0], jac[1], ecc[0], ecc[1], False)
        out[j, 0], out[j, 1], out[j, 2], out[j, 3] = f_n, f_t, pen, rate_n
    return out


@njit(cache=True)
def _generalized_forces(system, t, x, v, want_jacobian, matrix, beta_prime, gamma_prime):
    """Applied generalized forces F(t, x, v) except the rigid-body terms.

    With want_jacobian, adds β′K_t + γ′C_t of these forces (K_t = −∂F/∂x,
    C_t = −∂F/∂v) into `matrix`. The rigid-body terms' own tangents are
    omitted (modified Newton): they are small next to the spring, contact and
    motor terms at these step sizes.
    """
    parameters = system.parameters
    inputs = system.inputs
    scratch = system.scratch
    n_link = parameters.chain.parent.shape[0]
    # The matrix path has its own buffer: the integrator still holds the residual.
    # (An assignment and a plain if, not a conditional expression: numba's IR inliner mishandles
    # the latter's merge, and the matrix path is inlined into the Newton loop.)
    force = scratch.residual_forces
    if want_jacobian:
        force = scratch.matrix_forces
    force[:] = 0.0
    voltage_mode = inputs.mode[0] == VOLTAGE_INPUT
    for j in range(6):
        r = parameters.rev_index[j]
        m = n_link + j
        e = n_link + 6 + j
        kk, dd = parameters.stiffness[j], parameters.damping[j]
        tau_s = kk * (x[m] - x[r]) + dd * (v[m] - v[r])
        force[r] += tau_s
        if voltage_mode:
            force[m] += parameters.torque_constant[j] * v[e] - parameters.motor_viscous[j] * v[m] - tau_s
            force[e] = (inputs.command[j] - inputs.motor_disturbance[j] - parameters.resistance[j] * v[e]
                        - parameters.back_emf[j] * v[m])
        else:
            force[m] += inputs.command[j] - parameters.motor_viscous[j] * v[m] - tau_s
        if want_jacobian:
            stiff = beta_prime * kk + gamma_prime * dd
            matrix[r, r] += stiff
            matrix[r, m] -= stiff
            matrix[m, r] -= stiff
            matrix[m, m] += stiff + gamma_prime * parameters.motor_viscous[j]
            if voltage_mode:
                matrix[m, e] -= gamma_prime * parameters.torque_constant[j]
                matrix[e, e] += gamma_prime * parameters.resistance[j]
                matrix[e, m] += gamma_prime * parameters.back_emf[j]
    # Contact: the joint loop reads the system's arrays directly and calls the
    # scalar contact law (no per-joint arrays or calls that take the system).
    jac_p = scratch.contact_jacobians[0]
    jac_v = scratch.contact_jacobians[1]
    ecc_index = parameters.ecc_index
    latch, pre_rate, floor = system.latches.latch, system.latches.pre_rate, parameters.approach_floor[0]
    fr = parameters.friction
    for j in range(6):
        iu = ecc_index[j, 0]
        if iu < 0:
            continue
        iw = ecc_index[j, 1]
        r = parameters.rev_index[j]
        approach = latched_or_pre_rate(latch[j], pre_rate[j], floor)  # = approach_speed(system, j)
        q_u, q_w, q_q, f_n, f_t, pen, rate_n, slip = clearance_terms(
            x[iu], x[iw], v[iu], v[iw], v[r], parameters.clearance[j], parameters.journal_radius[j],
            parameters.contact_stiffness[j], parameters.chi[j], approach, fr[0], fr[1], fr[2], fr[3], jac_p, jac_v,
            want_jacobian)
        if f_n == 0.0:
            continue
        force[iu] += q_u
        force[iw] += q_w
        force[r] += q_q
        if want_jacobian:
            coordinates = (iu, iw, r)
            for a in range(3):
                ia = coordinates[a]
                for b in range(3):
                    ib = coordinates[b]
                    matrix[ia, ib] -= beta_prime * jac_p[a, b] + gamma_prime * jac_v[a, b]
    return force


# Inlined copies of _generalized_forces for the residual and matrix paths: a
# compiled call that takes the system gets every field of its ~60 arrays as a
# separate argument (over 400); inlining takes ~0.1–0.2 µs off each call.
_residual_forces = njit(inline="always", cache=True)(getattr(_generalized_forces, "py_func", _generalized_forces))
_matrix_forces = njit(inline="always", cache=True)(getattr(_generalized_forces, "py_func", _generalized_forces))


def _arm_residual(system, t, x, v, acc):
    parameters = system.parameters
    scratch = system.scratch
    n_link = parameters.chain.parent.shape[0]
    unused = scratch.contact_jacobians[0]  # no matrix on the residual path
    residual = _residual_forces(system, t, x, v, False, unused, 0.0, 0.0)
    for i in range(residual.shape[0]):
        residual[i] = -residual[i]
    inertial = scratch.link_forces
    # One composite body per joint: the same τ as rnea_into on the chain, at about a third of the cost.
    clearance_rnea_into(parameters.chain, parameters.rev_index, parameters.ecc_index, parameters.ecc_directions,
                        scratch.workspace, x[:n_link], v[:n_link], acc[:n_link], parameters.gravity,
                        parameters.tool_body, parameters.tool_point,
                        half_sine_force(system.inputs.impact, t, scratch.impact_force), inertial)
    for i in range(n_link):
        residual[i] += inertial[i]
    voltage_mode = system.inputs.mode[0] == VOLTAGE_INPUT
    for j in range(6):
        m = n_link + j
        e = n_link + 6 + j
        residual[m] += parameters.motor_inertia[j] * acc[m]
        if voltage_mode:
            residual[e] += parameters.inductance[j] * acc[e]
        else:
            residual[e] = parameters.inductance[j] * acc[e]
    return residual


@njit(cache=True)
def _link_mass_block(chain, workspace, cached, key, valid, rev_index, x, n_link, no_beta, no_gamma, matrix):
    """Zero `matrix` and write the link mass matrix into its link block: exact when β′ = γ′ = 0
    (no_beta and no_gamma: mass-matrix use), otherwise the cached one, refreshed once a joint
    has moved MASS_REUSE_DRIFT_RAD from where it was computed (key: the link coordinates it was
    computed at; valid[0]: 1.0 once computed)."""
    matrix[:] = 0.0  # the CRBA writes only the link block's structural nonzeros
    if no_beta and no_gamma:
        mass_matrix_into(chain, workspace, x[:n_link], matrix)
        return
    fresh = valid[0] == 0.0
    if not fresh:
        for j in range(6):
            r = rev_index[j]
            if abs(x[r] - key[r]) > MASS_REUSE_DRIFT_RAD:
                fresh = True
                break
    if fresh:
        mass_matrix_into(chain, workspace, x[:n_link], cached)
        key[:] = x[:n_link]
        valid[0] = 1.0
    for i in range(n_link):
        for j in range(n_link):
            matrix[i, j] = cached[i, j]


def _arm_matrix(system, t, x, v, acc, beta_prime, gamma_prime):
    """S = M + γ′C_t + β′K_t in the system's matrix buffer (no allocation).

    The result is only valid until the next call on the same system: callers
    factorise it at once (lu_factor copies it) or copy it.
    """
    parameters = system.parameters
    scratch = system.scratch
    n_link = parameters.chain.parent.shape[0]
    matrix = scratch.iteration_matrix
    _link_mass_block(parameters.chain, scratch.workspace, scratch.cached_mass, scratch.cached_mass_at,
                     scratch.cached_mass_valid, parameters.rev_index, x, n_link, beta_prime == 0.0,
                     gamma_prime == 0.0, matrix)
    _matrix_forces(system, t, x, v, True, matrix, beta_prime, gamma_prime)
    for j in range(6):
        matrix[n_link + j, n_link + j] += parameters.motor_inertia[j]
        matrix[n_link + 6 + j, n_link + 6 + j] += parameters.inductance[j]
    if system.inputs.mode[0] != VOLTAGE_INPUT:
        for j in range(6):
            e = n_link + 6 + j
            matrix[e, :] = 0.0
            matrix[e, e] = parameters.inductance[j]
    return matrix


def _arm_commit(system, t, x, v, acc):
    parameters = system.parameters
    latches = system.latches
    for j in range(6):
        iu = parameters.ecc_index[j, 0]
        if iu < 0:
            continue
        iw = parameters.ecc_index[j, 1]
        radius = np.sqrt(x[iu] * x[iu] + x[iw] * x[iw])
        penetration = radius - parameters.clearance[j]
        rate_n = (x[iu] * v[iu] + x[iw] * v[iw]) / radius if radius > 0.0 else 0.0
        if penetration > 0.0:
            if latches.latch[j] == 0.0:
                latches.latch[j] = max(latches.pre_rate[j], parameters.approach_floor[0])
                latches.contact_events[j] += 1
                # Onset log: (time [s], joint index, latched approach speed [m/s]).
                k = latches.event_count[0]
                if k < latches.event_log.shape[0]:
                    latches.event_log[k, 0] = t
                    latches.event_log[k, 1] = j
                    latches.event_log[k, 2] = latches.latch[j]
                latches.event_count[0] = k + 1
            f_n = normal_force(penetration, rate_n, latches.latch[j], parameters.contact_stiffness[j],
                               parameters.chi[j])[0]
            if f_n > latches.peak_force[j]:
                latches.peak_force[j] = f_n
        else:
            latches.latch[j] = 0.0
        latches.pre_rate[j] = rate_n
    return None


register_system(ArmSystem, residual=_arm_residual, iteration_matrix=_arm_matrix,
                commit=_arm_commit)
