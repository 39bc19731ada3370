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
    parameters = system.parameters
    n_link = parameters.chain.parent.shape[0]
    kinetic, potential = mechanical_energy(parameters.chain, x[:n_link], v[:n_link], parameters.gravity)
    spring = 0.0
    motor = 0.0
    inductor = 0.0
    for j in range(6):
        r = parameters.rev_index[j]
        m = n_link + j
        e = n_link + 6 + j
        twist = x[m] - x[r]
        spring += 0.5 * parameters.stiffness[j] * twist * twist
        motor += 0.5 * parameters.motor_inertia[j] * v[m] * v[m]
        inductor += 0.5 * parameters.inductance[j] * v[e] * v[e]
        iu = parameters.ecc_index[j, 0]
        if iu >= 0:
            iw = parameters.ecc_index[j, 1]
            radius = (x[iu] * x[iu] + x[iw] * x[iw]) ** 0.5
            pen = radius - parameters.clearance[j]
            if pen > 0.0:
                spring += 0.4 * parameters.contact_stiffness[j] * pen ** 2.5
    return kinetic, potential, spring, motor, inductor
