"""Initial states: the arm at rest at a pose, journals seated in their bearings."""
from __future__ import annotations

import numpy as np

from ..dynamics.arm_system import contact_state, make_arm_system
from ..dynamics.chain import rnea

_ZERO3 = np.zeros(3)


def seated_state(arm, q0=None, system=None, iterations: int = 4):
    """Static equilibrium at pose q0 [rad] with every journal resting on its bearing.

    The gravity load on each eccentricity pair, g_e (the force the bearing must
    supply), seats the journal at e = (c + (|g_e|/K)^(2/3))·n with n = −g_e/|g_e|
    (Hertz static penetration); a few fixed-point passes account for the
    small geometry change. Motors are pre-deflected so the springs carry the
    gravity torque, θ = q + g_q/k, and the currents carry it too, i = g_q/K_T.

    Returns (x, v, holding voltage [V], holding torque [N·m]).
    """
    q0 = np.zeros(6) if q0 is None else np.asarray(q0, dtype=float)
    if q0.shape != (6,) or not np.all(np.isfinite(q0)):
        raise ValueError(f"q0: expected 6 finite joint angles, got {q0!r}")
    if system is None:
        system = make_arm_system(arm)
    parameters, latches = system.parameters, system.latches
    n_link = parameters.chain.parent.shape[0]
    x = np.zeros(n_link + 12)
    v = np.zeros(n_link + 12)
    x[parameters.rev_index] = q0
    zero = np.zeros(n_link)
    for _ in range(iterations):
        load = rnea(parameters.chain, x[:n_link], zero, zero, parameters.gravity, -1, _ZERO3, _ZERO3)
        for j in range(6):
            iu, iw = parameters.ecc_index[j]
            if iu < 0:
                continue
            g_e = np.array([load[iu], load[iw]])
            magnitude = np.linalg.norm(g_e)
            # Round-off loads (joint 1's vertical axis carries ~1e-16 N) leave the journal centred.
            if magnitude <= 1e-9:
                continue
            depth = (magnitude / parameters.contact_stiffness[j]) ** (2.0 / 3.0)
            x[[iu, iw]] = -(parameters.clearance[j] + depth) * g_e / magnitude
    load = rnea(parameters.chain, x[:n_link], zero, zero, parameters.gravity, -1, _ZERO3, _ZERO3)
    gravity_torque = load[parameters.rev_index]
    x[n_link:n_link + 6] = q0 + gravity_torque / parameters.stiffness
    current = gravity_torque / parameters.torque_constant
    v[n_link + 6:] = current
    # Seated journals are in contact from t = 0; no approach speed is known,
    # so the latch starts at its floor.
    initial_contact = contact_state(system, x, v)
    for j in range(6):
        iu, iw = parameters.ecc_index[j]
        if iu >= 0 and np.hypot(x[iu], x[iw]) > parameters.clearance[j]:
            latches.latch[j] = parameters.approach_floor[0]
            latches.peak_force[j] = max(latches.peak_force[j], initial_contact[j, 0])
    return x, v, parameters.resistance * current, gravity_torque
