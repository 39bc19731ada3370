"""Adaptive backstepping (inverse) control with barrier Lyapunov functions and
RBF networks, plus the discrete PID torque loop (paper §3.2 and §4, SPEC §3).

Derivation (the paper's eqs 15–40 have sign and index slips; this is ours).
Nominal drive-side model: motor and link lumped through a stiff spring,

    M_n(q) q̈ + h_n(q, q̇) = K_T i − D,    M_n = M₀(q) + J,  h_n = C₀q̇ + G₀ + b q̇
    L di/dt = U − R i − K_e q̇ − P

where D collects everything the nominal model leaves out (flexibility,
clearance, friction, mass error) and P the motor-side unknowns, including
K_e(θ̇ − q̇). Both are defined by these equations, so they hold exactly.

Step 1. z₁ = q − x_d, V₁ = ½ ln(b₁²/D₁), D₁ = b₁² − z₁ᵀz₁.
    a₁ = −c₁z₁ + ẋ_d, z₂ = q̇ − a₁  ⇒  V̇₁ = (−c₁‖z₁‖² + z₁ᵀz₂)/D₁.
Step 2. V₂ = V₁ + ½ ln(b₂²/D₂), D₂ = b₂² − z₂ᵀz₂, s₂ = M_n⁻¹z₂/D₂.
    The link-side unknown is estimated at the acceleration level,
    d := M_n⁻¹D (what D does to q̈), and enters scaled by M_n:
    K_T a₂ = h_n + M_n(ȧ₁ − c₂z₂ − (D₂/D₁)z₁ + d̂) + u_PID
    ⇒ V̇₂ = −c₁‖z₁‖²/D₁ − c₂‖z₂‖²/D₂ + s₂ᵀ(M_n d̂ − D + u_PID) + s₂ᵀK_T z₃
         = −c₁‖z₁‖²/D₁ − c₂‖z₂‖²/D₂ + (z₂/D₂)ᵀ(d̂ − d) + s₂ᵀu_PID + s₂ᵀK_T z₃
    (the z₁ᵀz₂/D₁ cross term cancels; s₂ᵀM_n = z₂ᵀ/D₂ as M_n = M_nᵀ).
    ȧ₁ = −c₁(q̇ − ẋ_d) + ẍ_d, analytic.
Step 3. z₃ = i − a₂, V₃ = V₂ + ½ z₃ᵀL z₃,
    U = R i + K_e q̇ + L ȧ₂ − K_T s₂ − c₃z₃ + P̂
    ⇒ V̇₃ = −c₁‖z₁‖²/D₁ − c₂‖z₂‖²/D₂ − c₃‖z₃‖² + (z₂/D₂)ᵀ(d̂ − d) + s₂ᵀu_PID
           + z₃ᵀ(P̂ − P).
    The spec's "−K_T z₂" is −K_T s₂ here: the BLF scales z₂. ȧ₂ comes from a
    first-order command filter (dynamic surface control), time constant τ_f,
    not from finite differences.
Adaptation. d̂_j = Ŵ₁,jᵀφ(X_j), P̂_j = Ŵ₂,jᵀφ(X_j), one network per joint
    (block-diagonal W), X_j = (ẍ_d,j/a_ref, q̇_j/v_ref): the reference
    acceleration and the measured rate, where the inertia- and friction-type
    unknowns live. φ is the 5×5 Gaussian grid plus a constant (bias) unit,
    which carries the slowly varying part (gravity-type errors) that no
    single Gaussian spans. Ideal weights W₁, W₂ and residuals ε₁, ε₂ are
    defined on the operating set by d_j = W₁,jᵀφ + ε₁,j, P_j = W₂,jᵀφ + ε₂,j.
    With W̃ = W − Ŵ (so d̂ − d = −W̃₁ᵀφ − ε₁) and V = V₃ + ½ΣW̃ᵀΓ⁻¹W̃
    (Γ constant, so d/dt ½W̃ᵀΓ⁻¹W̃ = −W̃ᵀΓ⁻¹Ŵ̇), the laws
        Ŵ̇₁,j = −Γ₁(φ z₂,j/D₂ + σ₁Ŵ₁,j),   Ŵ̇₂,j = −Γ₂(φ z₃,j + σ₂Ŵ₂,j)
    cancel the W̃ terms and leave σ W̃ᵀŴ ≤ −σ/2‖W̃‖² + σ/2‖W‖² and the
    residual terms −(z₂/D₂)ᵀε₁ − z₃ᵀε₂, so V̇ < 0 outside a ball set by
    σ‖W‖² and the approximation errors (uniform ultimate boundedness); V is
    non-increasing up to that bound. With u_PID the same holds while s₂ᵀu_PID
    is dominated; the PID is the tuned part.
    Why the acceleration level: the torque-level law Ŵ̇ = −Γφ s₂ learns at a
    rate ∝ M_n⁻² (the error s₂ a torque mismatch produces carries one M_n⁻¹,
    and s₂ itself another), so one Γ is too slow on the shoulder and too fast
    (unstable) on the wrist; with d̂ the rate is the same on every joint.
    The leak Γσ [1/s] must stay well below the adaptation rate, or the
    network only adds damping and never learns.
    The laws are integrated by explicit Euler at the control period.
Barriers. The bounds b₁, b₂ hold while D₁, D₂ > 0; a tick with
    ‖z₁‖ ≥ b₁ or ‖z₂‖ ≥ b₂ is a barrier violation (counted); D is then
    floored at 1e-3 b² so the law stays finite.
PID. Per joint, on a torque error e [N·m] sampled at the control period T_s:
        scaled (default): u = κ_P Kp e + κ_I Ki T_s Σe + κ_D Kd (e_k − e_{k−1})/T_s
        raw (the paper's form): u = κ (Kp e + Ki Σe + Kd (e_k − e_{k−1}))
    [N·m], conditional-integration anti-windup and an output limit. The κ's of
    the scaled form come from `scripts/pid_scales.py` (each term alone reaches
    its stability limit at a fixed factor beyond the box edge). The error is
    e = τ_pre − τ_s (`pid_reference="pre"`, the paper's) or e = τ_d − τ_s
    (`"demand"`), with τ_d = M₀(q)(ȧ₁ − c₂z₂ − (D₂/D₁)z₁ + d̂) + C₀q̇ + G₀ the
    link-side torque the backstepping law asks of the spring: an inner torque
    loop as in torque-controlled joints. u enters the torque demand K_T a₂, i.e.
    the current reference: the torque error is corrected through the fast
    current loop within a few electrical time constants, instead of through
    the slow position/velocity loops.
The controller reads only q, q̇, i, τ_s and the nominal model.
"""
from __future__ import annotations

from collections import namedtuple
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..dynamics.chain import mass_matrix_into, rnea_into

N_CENTRES_PER_AXIS = 5
N_CENTRES = N_CENTRES_PER_AXIS ** 2
N_BASIS = N_CENTRES + 1   # the Gaussian grid and a constant (bias) unit
# Rows of controller_step's per-tick scratch array (one per-joint vector each).
(ROW_Z1, ROW_Z2, ROW_A1_DOT, ROW_INNER, ROW_BIAS, ROW_ZEROS, ROW_A2, ROW_Z3, ROW_U_PID, ROW_D_HAT, ROW_P_HAT,
 ROW_A2_DOT) = range(12)
N_SCRATCH_ROWS = 12
PID_FORMS = ("raw", "scaled")          # index = the value the compiled step reads
PID_REFERENCES = ("pre", "demand")


@dataclass(frozen=True)
class ControllerGains:
    """Backstepping, adaptation and PID-scaling settings (SI units).

    c1 [1/s], c2 [1/s], c3 [V/A]; b1 [rad] and b2 [rad/s] barrier bounds on ‖z₁‖, ‖z₂‖;
    gamma1, gamma2 adaptation gains (network 1 estimates the acceleration-level
    unknown d = M_n⁻¹D [rad/s²], network 2 the motor-side P [V]); sigma1, sigma2
    σ-modification (the weight leak rate is gamma·sigma [1/s]);
    rbf_width (in scaled input units), v_ref [rad/s] and a_ref [rad/s²] input scales;
    filter_tau [s] command-filter time constant; pid_limit [N·m] output limit per joint;
    adapt: False freezes the networks.
    PID: pid_form "scaled" (κ_P Kp e + κ_I Ki T_s Σe + κ_D Kd Δe/T_s with kappa_p [-],
    kappa_i [1/s·s = -], kappa_d [-]) or "raw" (pid_scale κ [-] times Kp e + Ki Σe + Kd Δe);
    pid_reference "pre" (e = τ_pre − τ_s) or "demand" (e = τ_d − τ_s, the backstepping's
    link-side torque demand).
    """

    c1: float = 8.0
    c2: float = 10.0
    c3: float = 1.0
    b1: float = 0.2
    b2: float = 2.0
    gamma1: float = 2000.0
    gamma2: float = 20.0
    sigma1: float = 1e-3
    sigma2: float = 0.05
    rbf_width: float = 0.5
    v_ref: float = 1.0
    a_ref: float = 5.0
    filter_tau: float = 0.004
    pid_scale: float = 0.005
    pid_limit: float = 60.0
    adapt: bool = True
    pid_form: str = "scaled"
    pid_reference: str = "demand"
    # From `python scripts/pid_scales.py` (fj_gym.analysis.pid_scales.derive_pid_scales, reference
    # "demand", factor 2, on `paper`): each term alone is unstable at twice the box edge.
    kappa_p: float = 0.0783
    kappa_i: float = 3.36
    kappa_d: float = 0.000293

    def __post_init__(self):
        for name in ("c1", "c2", "c3", "b1", "b2", "rbf_width", "v_ref", "a_ref", "filter_tau", "pid_limit"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"ControllerGains.{name} must be finite and > 0 (got {value!r})")
        if self.pid_form not in PID_FORMS:
            raise ValueError(f"ControllerGains.pid_form must be one of {PID_FORMS} (got {self.pid_form!r})")
        if self.pid_reference not in PID_REFERENCES:
            raise ValueError(f"ControllerGains.pid_reference must be one of {PID_REFERENCES} "
                             f"(got {self.pid_reference!r})")
        for name in ("gamma1", "gamma2", "sigma1", "sigma2", "pid_scale", "kappa_p", "kappa_i", "kappa_d"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"ControllerGains.{name} must be finite and >= 0 (got {value!r})")

    def array(self) -> np.ndarray:
        """The flat float64 array the compiled controller reads, in `GAIN_LAYOUT` order (adapt as 1/0,
        pid_form and pid_reference as their index in `PID_FORMS` and `PID_REFERENCES`)."""
        coded = {"adapt": 1.0 if self.adapt else 0.0, "pid_form": float(PID_FORMS.index(self.pid_form)),
                 "pid_reference": float(PID_REFERENCES.index(self.pid_reference))}
        return np.array([coded[name] if name in coded else float(getattr(self, name)) for name in GAIN_LAYOUT])


#: Unit of each ControllerGains field ("-": dimensionless, "": not a quantity); task files and
#: docs/task-file.md state them.
CONTROLLER_UNITS = {"c1": "1/s", "c2": "1/s", "c3": "V/A", "b1": "rad", "b2": "rad/s", "gamma1": "-",
                    "gamma2": "-", "sigma1": "-", "sigma2": "-", "rbf_width": "-", "v_ref": "rad/s",
                    "a_ref": "rad/s²", "filter_tau": "s", "pid_scale": "-", "pid_limit": "N·m", "adapt": "",
                    "pid_form": "", "pid_reference": "", "kappa_p": "-", "kappa_i": "-", "kappa_d": "-"}

#: Fields of `ControllerGains.array`, in order; the compiled controller reads them by these indices.
GAIN_LAYOUT = ("c1", "c2", "c3", "b1", "b2", "gamma1", "gamma2", "sigma1", "sigma2", "rbf_width", "v_ref",
               "filter_tau", "pid_scale", "pid_limit", "adapt", "a_ref", "pid_form", "pid_reference",
               "kappa_p", "kappa_i", "kappa_d")
(GAIN_C1, GAIN_C2, GAIN_C3, GAIN_B1, GAIN_B2, GAIN_GAMMA1, GAIN_GAMMA2, GAIN_SIGMA1, GAIN_SIGMA2, GAIN_RBF_WIDTH,
 GAIN_V_REF, GAIN_FILTER_TAU, GAIN_PID_SCALE, GAIN_PID_LIMIT, GAIN_ADAPT, GAIN_A_REF, GAIN_PID_FORM,
 GAIN_PID_REFERENCE, GAIN_KAPPA_P, GAIN_KAPPA_I, GAIN_KAPPA_D) = range(len(GAIN_LAYOUT))


NominalModel = namedtuple("NominalModel", ["chain", "workspace", "gravity", "motor_inertia", "motor_viscous",
                                           "torque_constant", "back_emf", "resistance", "inductance",
                                           "voltage_limit", "rev_index"])

# Controller state layout (one float array, so it travels with the plant state):
# W1 (6·26) | W2 (6·26) | a2_filtered (6) | pid_sum (6) | pid_prev_error (6) | flags (4)
W1_AT = 0
W2_AT = 6 * N_BASIS
FILTER_AT = 12 * N_BASIS
SUM_AT = FILTER_AT + 6
PREV_AT = SUM_AT + 6
FLAGS_AT = PREV_AT + 6   # [initialised, barrier violations, last V, spare]
STATE_SIZE = FLAGS_AT + 4


def make_nominal_model(nominal_arm) -> NominalModel:
    """The controller's model: the clearance-free rigid arm and the drive constants."""
    from ..dynamics.build import build_chain
    from ..dynamics.chain import make_workspace

    layout = build_chain(nominal_arm, ideal=True)
    return NominalModel(layout.chain, make_workspace(6), nominal_arm.gravity.copy(),
                        nominal_arm.reflected_rotor_inertia, nominal_arm.motor_viscous.copy(),
                        nominal_arm.joint_torque_constant, nominal_arm.back_emf_constant,
                        nominal_arm.resistance.copy(), nominal_arm.inductance.copy(),
                        nominal_arm.voltage_limit.copy(), layout.rev_index)


def initial_controller_state() -> np.ndarray:
    return np.zeros(STATE_SIZE)



# The diagnostics a control tick writes, by column: ‖z₁‖ [rad], ‖z₂‖ [rad/s], ‖z₃‖ [A], the
# Lyapunov function V [-], the RBF weight norms ‖Ŵ₁‖ and ‖Ŵ₂‖, and the barrier-breach flag.
DIAG_Z1, DIAG_Z2, DIAG_Z3, DIAG_LYAPUNOV, DIAG_W1, DIAG_W2, DIAG_BARRIER = range(7)
N_DIAGNOSTICS = 7

@njit(cache=True)
def rbf_features(accel_scaled, rate_scaled, width, out):
    """Gaussian basis on a 5x5 grid over [−1, 1]² of (ẍ_d/a_ref, q̇/v_ref), then the bias unit 1
    (out has N_BASIS entries)."""
    inv = 1.0 / (2.0 * width * width)
    # The grid Gaussian is separable, exp(−(da² + db²)/2s²) = exp(−da²/2s²)·exp(−db²/2s²):
    # 2·5 exponentials per call instead of 25 (the controller runs every tick).
    along_b = out[N_CENTRES - N_CENTRES_PER_AXIS:N_CENTRES]  # scratch: the last row is written last
    for b in range(N_CENTRES_PER_AXIS):
        db = rate_scaled - (-1.0 + 2.0 * b / (N_CENTRES_PER_AXIS - 1))
        along_b[b] = np.exp(-db * db * inv)
    for a in range(N_CENTRES_PER_AXIS):
        da = accel_scaled - (-1.0 + 2.0 * a / (N_CENTRES_PER_AXIS - 1))
        along_a = np.exp(-da * da * inv)
        for b in range(N_CENTRES_PER_AXIS):
            out[a * N_CENTRES_PER_AXIS + b] = along_a * along_b[b]
    out[N_CENTRES] = 1.0


@njit(cache=True)
def spd_solve(matrix, rhs):
    """x with matrix·x = rhs for a small symmetric positive-definite matrix (Cholesky, in place on
    a copy). The drive-side mass matrix is SPD; this avoids a LAPACK call every control tick. NaN
    if the matrix is not positive definite."""
    n = rhs.shape[0]
    factor = matrix.copy()
    x = rhs.copy()
    for j in range(n):
        pivot = factor[j, j]
        for k in range(j):
            pivot -= factor[j, k] * factor[j, k]
        if not pivot > 0.0:
            x[:] = np.nan
            return x
        pivot = np.sqrt(pivot)
        factor[j, j] = pivot
        for i in range(j + 1, n):
            value = factor[i, j]
            for k in range(j):
                value -= factor[i, k] * factor[j, k]
            factor[i, j] = value / pivot
    for i in range(n):  # L y = rhs
        value = x[i]
        for k in range(i):
            value -= factor[i, k] * x[k]
        x[i] = value / factor[i, i]
    for i in range(n - 1, -1, -1):  # Lᵀ x = y
        value = x[i]
        for k in range(i + 1, n):
            value -= factor[k, i] * x[k]
        x[i] = value / factor[i, i]
    return x


@njit(cache=True, inline="always")  # a call per joint and tick costs 1.6 µs of the 4.4 µs tick; inlined, none
def pid_output(scaled_form, kappa, kappa_p, kappa_i, kappa_d, u_max, dt, kp, ki, kd, error, error_sum,
               previous_error):
    """One tick of the discrete PID with conditional-integration anti-windup.

    scaled_form: u = κ_P Kp e + κ_I Ki T_s Σe + κ_D Kd (e − e_prev)/T_s; else the paper's raw
    u = κ (Kp e + Ki Σe + Kd (e − e_prev)). Σe includes this tick's error. If |u| > u_max [N·m]
    the output is clipped and the sum is not advanced. Returns (u [N·m], the new Σe [N·m]).
    """
    trial_sum = error_sum + error
    if scaled_form:
        unsat = kappa_p * kp * error + kappa_i * ki * dt * trial_sum + kappa_d * kd * (error - previous_error) / dt
    else:
        unsat = kappa * (kp * error + ki * trial_sum + kd * (error - previous_error))
    if abs(unsat) <= u_max:
        return unsat, trial_sum
    return (u_max if unsat > 0 else -u_max), error_sum


@njit(cache=True)
def controller_step(nominal, gains, pid_gains, state, dt, q, qd, current, tau_s, xd, xd_dot, xd_ddot,
                    tau_pre, pid_on, voltage, diagnostics):
    """One control tick. Writes the voltage command (6,) [V] and diagnostics
    (z1 norm, z2 norm, z3 norm, V, ‖Ŵ1‖, ‖Ŵ2‖, barrier flag) and updates `state`.

    Long: one compiled tick, the backstepping's three steps in order; split into compiled calls
    it paid per joint and tick (a called `pid_output` cost 1.6 µs a tick, docs/performance.md#history)."""
    c1, c2, c3, b1, b2 = gains[GAIN_C1], gains[GAIN_C2], gains[GAIN_C3], gains[GAIN_B1], gains[GAIN_B2]
    gamma1, gamma2 = gains[GAIN_GAMMA1], gains[GAIN_GAMMA2]
    sigma1, sigma2 = gains[GAIN_SIGMA1], gains[GAIN_SIGMA2]
    width, v_ref, a_ref = gains[GAIN_RBF_WIDTH], gains[GAIN_V_REF], gains[GAIN_A_REF]
    tau_f, kappa, u_max, adapt = gains[GAIN_FILTER_TAU], gains[GAIN_PID_SCALE], gains[GAIN_PID_LIMIT], gains[GAIN_ADAPT]
    scaled_form, reference_demand = gains[GAIN_PID_FORM] > 0.5, gains[GAIN_PID_REFERENCE] > 0.5
    kappa_p, kappa_i, kappa_d = gains[GAIN_KAPPA_P], gains[GAIN_KAPPA_I], gains[GAIN_KAPPA_D]
    # Per-joint vectors live in the rows of one scratch array: a tick allocates six arrays, not
    # about thirty temporaries (each array expression made one), with the same arithmetic.
    rows = np.empty((N_SCRATCH_ROWS, 6))
    z1, z2, a1_dot, inner = rows[ROW_Z1], rows[ROW_Z2], rows[ROW_A1_DOT], rows[ROW_INNER]
    bias, zeros, a2, z3, u_pid = rows[ROW_BIAS], rows[ROW_ZEROS], rows[ROW_A2], rows[ROW_Z3], rows[ROW_U_PID]
    d_hat, p_hat, a2_dot = rows[ROW_D_HAT], rows[ROW_P_HAT], rows[ROW_A2_DOT]
    n1 = 0.0
    n2 = 0.0
    for j in range(6):
        z1[j] = q[j] - xd[j]
        z2[j] = qd[j] - (-c1 * z1[j] + xd_dot[j])
        a1_dot[j] = -c1 * (qd[j] - xd_dot[j]) + xd_ddot[j]
        n1 += z1[j] * z1[j]
        n2 += z2[j] * z2[j]
        zeros[j] = 0.0
    barrier = 0.0
    d1 = b1 * b1 - n1
    d2 = b2 * b2 - n2
    if d1 <= 1e-3 * b1 * b1:
        d1 = 1e-3 * b1 * b1
        barrier = 1.0
    if d2 <= 1e-3 * b2 * b2:
        d2 = 1e-3 * b2 * b2
        barrier = 1.0
    # Nominal drive-side model at the measured state.
    mass = np.zeros((6, 6))
    mass_matrix_into(nominal.chain, nominal.workspace, q, mass)
    zero3 = zeros[:3]
    rnea_into(nominal.chain, nominal.workspace, q, qd, zeros, nominal.gravity, -1, zero3, zero3, bias)
    for j in range(6):
        mass[j, j] += nominal.motor_inertia[j]
        bias[j] += nominal.motor_viscous[j] * qd[j]
    s2 = spd_solve(mass, z2)
    features = np.empty((6, N_BASIS))
    ratio = d2 / d1
    for j in range(6):
        s2[j] = s2[j] / d2
        phi = features[j]
        rbf_features(xd_ddot[j] / a_ref, qd[j] / v_ref, width, phi)
        d_hat[j] = 0.0  # acceleration-level estimate of M_n⁻¹D [rad/s²]
        p_hat[j] = 0.0
        for k in range(N_BASIS):
            d_hat[j] += state[W1_AT + j * N_BASIS + k] * phi[k]
            p_hat[j] += state[W2_AT + j * N_BASIS + k] * phi[k]
        inner[j] = a1_dot[j] - c2 * z2[j] - ratio * z1[j] + d_hat[j]
    torque_demand = mass @ inner
    # PID torque loop, conditional integration (anti-windup).
    for j in range(6):
        torque_demand[j] = bias[j] + torque_demand[j]
        u_pid[j] = 0.0
    if pid_on:
        for j in range(6):
            if reference_demand:
                # The link-side part of the demand: what the spring must carry (no motor J, b terms).
                link_demand = torque_demand[j] - nominal.motor_inertia[j] * inner[j] - nominal.motor_viscous[j] * qd[j]
                error = link_demand - tau_s[j]
            else:
                error = tau_pre[j] - tau_s[j]
            if state[FLAGS_AT] == 0.0:
                state[PREV_AT + j] = error
            u_pid[j], state[SUM_AT + j] = pid_output(
                scaled_form, kappa, kappa_p, kappa_i, kappa_d, u_max, dt, pid_gains[j, 0], pid_gains[j, 1],
                pid_gains[j, 2], error, state[SUM_AT + j], state[PREV_AT + j])
            state[PREV_AT + j] = error
    for j in range(6):
        a2[j] = (torque_demand[j] + u_pid[j]) / nominal.torque_constant[j]
    if state[FLAGS_AT] == 0.0:
        state[FILTER_AT:FILTER_AT + 6] = a2
        state[FLAGS_AT] = 1.0
    n3 = 0.0
    for j in range(6):
        a2_dot[j] = (a2[j] - state[FILTER_AT + j]) / tau_f
        z3[j] = current[j] - a2[j]
        n3 += z3[j] * z3[j]
        u = (nominal.resistance[j] * current[j] + nominal.back_emf[j] * qd[j] + nominal.inductance[j] * a2_dot[j]
             - nominal.torque_constant[j] * s2[j] - c3 * z3[j] + p_hat[j])
        limit = nominal.voltage_limit[j]
        # A non-finite command is passed through, not clipped: the runner
        # must see it and end the episode as diverged.
        voltage[j] = min(max(u, -limit), limit) if np.isfinite(u) else np.nan
    # Command filter and adaptation (explicit Euler over one tick).
    for j in range(6):
        state[FILTER_AT + j] += dt * a2_dot[j]
    if adapt > 0.0:
        for j in range(6):
            e1 = z2[j] / d2   # M_n s₂ = z₂/D₂: the error the d̂ network sees (see the derivation)
            for k in range(N_BASIS):
                i1 = W1_AT + j * N_BASIS + k
                i2 = W2_AT + j * N_BASIS + k
                state[i1] -= dt * gamma1 * (features[j, k] * e1 + sigma1 * state[i1])
                state[i2] -= dt * gamma2 * (features[j, k] * z3[j] + sigma2 * state[i2])
    state[FLAGS_AT + 1] += barrier
    lyapunov = 0.5 * np.log(b1 * b1 / d1) + 0.5 * np.log(b2 * b2 / d2)
    for j in range(6):
        lyapunov += 0.5 * nominal.inductance[j] * z3[j] * z3[j]
    w1 = 0.0
    w2 = 0.0
    for k in range(6 * N_BASIS):
        w1 += state[W1_AT + k] ** 2
        w2 += state[W2_AT + k] ** 2
    diagnostics[DIAG_Z1] = np.sqrt(n1)
    diagnostics[DIAG_Z2] = np.sqrt(n2)
    diagnostics[DIAG_Z3] = np.sqrt(n3)
    diagnostics[DIAG_LYAPUNOV] = lyapunov
    diagnostics[DIAG_W1] = np.sqrt(w1)
    diagnostics[DIAG_W2] = np.sqrt(w2)
    diagnostics[DIAG_BARRIER] = barrier
