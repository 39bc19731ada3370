"""Journal–bearing contact: Lankarani–Nikravesh / Flores normal force and the
MSC-ADAMS stick–slip friction, with analytic derivatives (numba).
"""
from __future__ import annotations

import numpy as np
from numba import njit

LANKARANI_NIKRAVESH = 0
FLORES = 1


@njit(cache=True)
def hysteresis_factor(restitution, law):
    """χ in F_N = Kδ^1.5 (1 + χ δ̇/δ̇⁽⁻⁾): LN 3(1−c_e²)/4, Flores 8(1−c_e)/(5c_e)."""
    if law == FLORES:
        return 8.0 * (1.0 - restitution) / (5.0 * restitution)
    return 0.75 * (1.0 - restitution * restitution)


@njit(cache=True)
def cubic_step(x, x0, h0, x1, h1):
    """ADAMS STEP: h0 + (h1 − h0) s²(3 − 2s), s = (x − x0)/(x1 − x0) clipped to [0, 1].

    Returns (value, d value / dx).
    """
    s = (x - x0) / (x1 - x0)
    if s <= 0.0:
        return h0, 0.0
    if s >= 1.0:
        return h1, 0.0
    value = h0 + (h1 - h0) * s * s * (3.0 - 2.0 * s)
    slope = (h1 - h0) * 6.0 * s * (1.0 - s) / (x1 - x0)
    return value, slope


@njit(cache=True)
def friction_coefficient(slip, mu_static, mu_dynamic, v_static, v_dynamic):
    """Stick–slip coefficient μ(v) (SPEC §1.3, paper eq 7 corrected) and dμ/dv.

    Odd in v, continuous, |μ| ≤ μ_s, μ = μ_d·sign(v) for |v| > v_d.
    """
    speed = abs(slip)
    if speed > v_dynamic:
        return (mu_dynamic if slip > 0 else -mu_dynamic), 0.0
    if speed >= v_static:
        value, slope = cubic_step(speed, v_static, mu_static, v_dynamic, mu_dynamic)
        if slip > 0:
            return value, slope
        return -value, slope  # d/dv of −f(−v) is f'(|v|)
    return cubic_step(slip, -v_static, -mu_static, v_static, mu_static)


@njit(cache=True)
def normal_force(penetration, penetration_rate, approach_speed, stiffness, chi):
    """F_N = Kδ^1.5 (1 + χ δ̇/δ̇⁽⁻⁾), clipped at 0 [N]; returns (F_N, ∂F/∂δ, ∂F/∂δ̇)."""
    if penetration <= 0.0:
        return 0.0, 0.0, 0.0
    root = np.sqrt(penetration)
    elastic = stiffness * penetration * root
    damping_ratio = chi / approach_speed
    factor = 1.0 + damping_ratio * penetration_rate
    if factor <= 0.0:
        return 0.0, 0.0, 0.0
    return elastic * factor, 1.5 * stiffness * root * factor, elastic * damping_ratio


@njit(cache=True)
def clearance_force(ecc, ecc_rate, rel_rate, clearance, journal_radius, stiffness, chi,
                    approach_speed, mu_static, mu_dynamic, v_static, v_dynamic, jac_pos, jac_vel,
                    with_jacobian=True):
    """Generalized contact forces on (e_u, e_w, q) of one joint, and their Jacobians.

    ecc (2,) [m], ecc_rate (2,) [m/s], rel_rate: joint angular rate q̇ [rad/s].
    Returns (Q (3,), F_N [N], F_T [N], penetration [m], normal rate [m/s], slip [m/s]).
    jac_pos (3,3) = ∂Q/∂(e_u, e_w, q) and jac_vel (3,3) = ∂Q/∂(ė_u, ė_w, q̇) are filled in
    (left untouched when with_jacobian is False, as in residual evaluations).
    """
    q_u, q_w, q_q, f_n, f_t, penetration, rate_n, slip = clearance_terms(
        ecc[0], ecc[1], ecc_rate[0], ecc_rate[1], rel_rate, clearance, journal_radius, stiffness, chi,
        approach_speed, mu_static, mu_dynamic, v_static, v_dynamic, jac_pos, jac_vel, with_jacobian)
    q_gen = np.empty(3)
    q_gen[0], q_gen[1], q_gen[2] = q_u, q_w, q_q
    return q_gen, f_n, f_t, penetration, rate_n, slip


@njit(cache=True)
def clearance_terms(e_u, e_w, e_u_rate, e_w_rate, rel_rate, clearance, journal_radius, stiffness, chi,
                    approach_speed, mu_static, mu_dynamic, v_static, v_dynamic, jac_pos, jac_vel, with_jacobian):
    """`clearance_force` on scalars, allocating nothing (the residual's inner loop).

    Returns (Q_u, Q_w, Q_q, F_N, F_T, penetration, normal rate, slip).
    """
    if with_jacobian:
        jac_pos[:, :] = 0.0
        jac_vel[:, :] = 0.0
    radius = np.sqrt(e_u * e_u + e_w * e_w)
    penetration = radius - clearance
    if radius == 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0, penetration, 0.0, 0.0
    nu, nw = e_u / radius, e_w / radius
    tu, tw = -nw, nu                       # t = axis × n
    rate_n = e_u_rate * nu + e_w_rate * nw
    rate_t = e_u_rate * tu + e_w_rate * tw
    slip = rate_t + journal_radius * rel_rate
    if penetration <= 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0, penetration, rate_n, slip
    f_n, df_dpen, df_drate = normal_force(penetration, rate_n, approach_speed, stiffness, chi)
    if f_n == 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0, penetration, rate_n, slip
    mu, dmu = friction_coefficient(slip, mu_static, mu_dynamic, v_static, v_dynamic)
    f_t = -mu * f_n
    # Q_e = −F_N (n + μ t), Q_q = −R_J μ F_N
    du = nu + mu * tu
    dw = nw + mu * tw
    q_u = -f_n * du
    q_w = -f_n * dw
    q_q = journal_radius * f_t
    if not with_jacobian:
        return q_u, q_w, q_q, f_n, f_t, penetration, rate_n, slip
    # Derivatives of the geometric quantities w.r.t. e (∂n/∂e = t tᵀ/r, ∂t/∂e = −n tᵀ/r).
    inv_r = 1.0 / radius
    dfn_de_u = df_dpen * nu + df_drate * rate_t * tu * inv_r
    dfn_de_w = df_dpen * nw + df_drate * rate_t * tw * inv_r
    dslip_de_u = -rate_n * tu * inv_r
    dslip_de_w = -rate_n * tw * inv_r
    dmu_de_u = dmu * dslip_de_u
    dmu_de_w = dmu * dslip_de_w
    # ∂(n + μt)/∂e_k = (t − μ n) t_k / r + t ∂μ/∂e_k
    for k in range(2):
        t_k = tu if k == 0 else tw
        dfn = dfn_de_u if k == 0 else dfn_de_w
        dmu_k = dmu_de_u if k == 0 else dmu_de_w
        ddu = (tu - mu * nu) * t_k * inv_r + tu * dmu_k
        ddw = (tw - mu * nw) * t_k * inv_r + tw * dmu_k
        jac_pos[0, k] = -dfn * du - f_n * ddu
        jac_pos[1, k] = -dfn * dw - f_n * ddw
        jac_pos[2, k] = -journal_radius * (dmu_k * f_n + mu * dfn)
    # Velocity derivatives: δ̇ depends on ė via n; slip on ė via t and on q̇ via R_J.
    for k in range(3):
        if k < 2:
            n_k = nu if k == 0 else nw
            t_k = tu if k == 0 else tw
            dfn = df_drate * n_k
            dmu_k = dmu * t_k
        else:
            dfn = 0.0
            dmu_k = dmu * journal_radius
        jac_vel[0, k] = -dfn * du - f_n * tu * dmu_k
        jac_vel[1, k] = -dfn * dw - f_n * tw * dmu_k
        jac_vel[2, k] = -journal_radius * (dmu_k * f_n + mu * dfn)
    return q_u, q_w, q_q, f_n, f_t, penetration, rate_n, slip
