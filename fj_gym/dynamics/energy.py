"""Energy bookkeeping of the plant [J]: the conserved quantity of the energy test."""
from __future__ import annotations

from numba import njit

from .chain import mechanical_energy


@njit(cache=True)
def plant_energy(system, x, v):
    """(link kinetic, gravity potential, spring potential, motor kinetic, inductor) [J].

    Gravity potential is zero at base height. Contact potential
    (2/5)Kδ^2.5 is included in the spring term for joints in contact.
    """
    n_link = system.chain.parent.shape[0]
    kinetic, potential = mechanical_energy(system.chain, x[:n_link], v[:n_link], system.gravity)
    spring = 0.0
    motor = 0.0
    inductor = 0.0
    for j in range(6):
        r = system.rev_index[j]
        m = n_link + j
        e = n_link + 6 + j
        twist = x[m] - x[r]
        spring += 0.5 * system.stiffness[j] * twist * twist
        motor += 0.5 * system.motor_inertia[j] * v[m] * v[m]
        inductor += 0.5 * system.inductance[j] * v[e] * v[e]
        iu = system.ecc_index[j, 0]
        if iu >= 0:
            iw = system.ecc_index[j, 1]
            radius = (x[iu] * x[iu] + x[iw] * x[iw]) ** 0.5
            pen = radius - system.clearance[j]
            if pen > 0.0:
                spring += 0.4 * system.contact_stiffness[j] * pen ** 2.5
    return kinetic, potential, spring, motor, inductor
