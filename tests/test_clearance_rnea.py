"""The composite-joint recursion (`clearance_rnea_into`) against the generic
chain RNEA (`rnea_into`, itself validated against Pinocchio) on the same chain.

States cover every link coordinate: joint angles, rates and accelerations of
arm-like size, eccentricities of ~1e-4 m with rates and accelerations of
contact-like size, and a tool force that is not small next to the inertial
terms, so that each part of the recursion shows in τ.
"""
from __future__ import annotations

import numpy as np
import pytest

from fj_gym.dynamics.arm_system import _generalized_forces, impact_force, make_arm_system
from fj_gym.dynamics.build import build_chain
from fj_gym.dynamics.chain import make_workspace, rnea
from fj_gym.dynamics.clearance_rnea import clearance_rnea, clearance_rnea_into, eccentricity_directions
from fj_gym.integrators.interface import system_residual
from fj_gym.presets import paper_arm

N_STATES = 100
RTOL = 1e-12
TOOL_FORCE_N = 200.0

CHAINS = {
    "clearance-everywhere": lambda: build_chain(paper_arm()),
    "mixed": lambda: build_chain(paper_arm().with_clearance([2.5e-4, 0.0, 1e-4, 0.0, 0.0, 2.5e-4])),
    "mixed-ideal-base": lambda: build_chain(paper_arm().with_clearance([0.0, 2.5e-4, 0.0, 2.5e-4, 2.5e-4, 0.0])),
    "all-ideal": lambda: build_chain(paper_arm(), ideal=True),
}


def _state(rng, layout):
    """Random (q, q̇, q̈) over every chain coordinate."""
    n = layout.chain.parent.shape[0]
    q = rng.uniform(-np.pi, np.pi, n)
    qd = rng.uniform(-3.0, 3.0, n)
    qdd = rng.uniform(-20.0, 20.0, n)
    ecc = layout.ecc_index[layout.ecc_index >= 0]
    q[ecc] = rng.normal(0.0, 1e-4, ecc.size)     # [m]
    qd[ecc] = rng.normal(0.0, 0.05, ecc.size)    # [m/s]
    qdd[ecc] = rng.normal(0.0, 50.0, ecc.size)   # [m/s²]
    return q, qd, qdd


def _fused(layout, q, qd, qdd, gravity, force):
    directions = eccentricity_directions(layout.chain, layout.rev_index, layout.ecc_index)
    return clearance_rnea(layout.chain, layout.rev_index, layout.ecc_index, directions, q, qd, qdd, gravity,
                          layout.tool_body, layout.tool_point, force)


@pytest.mark.parametrize("with_tool_force", [False, True], ids=["no-tool-force", "tool-force"])
@pytest.mark.parametrize("name", list(CHAINS))
def test_matches_chain_rnea(name, with_tool_force):
    layout = CHAINS[name]()
    gravity = paper_arm().gravity
    rng = np.random.default_rng(sum(map(ord, name)) + with_tool_force)
    worst = 0.0
    for _ in range(N_STATES):
        q, qd, qdd = _state(rng, layout)
        force = rng.normal(0.0, TOOL_FORCE_N, 3) if with_tool_force else np.zeros(3)
        ref = rnea(layout.chain, q, qd, qdd, gravity, layout.tool_body, layout.tool_point, force)
        ours = _fused(layout, q, qd, qdd, gravity, force)
        worst = max(worst, np.abs(ours - ref).max() / np.linalg.norm(ref))
    assert worst <= RTOL, f"{name}: relative error {worst:.3e} > {RTOL:g}"


@pytest.mark.parametrize("name", list(CHAINS))
def test_state_terms_are_exercised(name):
    """Each input moves τ far above the tolerance, so the comparison can fail."""
    layout = CHAINS[name]()
    gravity = paper_arm().gravity
    q, qd, qdd = _state(np.random.default_rng(7), layout)
    force = np.array([150.0, -80.0, 120.0])
    ref = rnea(layout.chain, q, qd, qdd, gravity, layout.tool_body, layout.tool_point, force)
    scale = np.linalg.norm(ref)
    ecc = layout.ecc_index[layout.ecc_index >= 0]
    variants = {
        "velocity": (q, np.zeros_like(qd), qdd, force),
        "acceleration": (q, qd, np.zeros_like(qdd), force),
        "tool force": (q, qd, qdd, np.zeros(3)),
    }
    if ecc.size:
        for label, arr in (("eccentricity", q), ("eccentricity rate", qd), ("eccentricity accel", qdd)):
            changed = arr.copy()
            changed[ecc] = 0.0
            variants[label] = tuple(changed if a is arr else a for a in (q, qd, qdd)) + (force,)
    for label, (q2, qd2, qdd2, f2) in variants.items():
        other = rnea(layout.chain, q2, qd2, qdd2, gravity, layout.tool_body, layout.tool_point, f2)
        assert np.abs(other - ref).max() / scale > 1e3 * RTOL, f"{name}: {label} barely changes τ"


def test_into_overwrites_and_reuses_workspace():
    """The in-place form fills every coordinate of a dirty output, reusing one workspace."""
    layout = CHAINS["mixed"]()
    n = layout.chain.parent.shape[0]
    directions = eccentricity_directions(layout.chain, layout.rev_index, layout.ecc_index)
    ws = make_workspace(n)
    tau = np.full(n, np.nan)
    rng = np.random.default_rng(3)
    gravity = paper_arm().gravity
    for _ in range(3):
        q, qd, qdd = _state(rng, layout)
        force = rng.normal(0.0, TOOL_FORCE_N, 3)
        ref = rnea(layout.chain, q, qd, qdd, gravity, layout.tool_body, layout.tool_point, force)
        clearance_rnea_into(layout.chain, layout.rev_index, layout.ecc_index, directions, ws, q, qd, qdd, gravity,
                            layout.tool_body, layout.tool_point, force, tau)
        assert np.abs(tau - ref).max() <= RTOL * np.linalg.norm(ref)


def test_arm_residual_uses_equivalent_dynamics():
    """The integrator residual's link rows are still rnea_into − F, tool impact included."""
    arm = paper_arm().with_clearance([2.5e-4, 2.5e-4, 0.0, 2.5e-4, 0.0, 2.5e-4])
    system = make_arm_system(arm, impact=(0.0, 0.02, 300.0, (0.3, -1.0, 0.5)))
    layout = build_chain(arm)
    n_link = system.parameters.chain.parent.shape[0]
    rng = np.random.default_rng(11)
    for t in (0.005, 0.05):  # during and after the impact
        q, qd, qdd = _state(rng, layout)
        x = np.concatenate([q, rng.normal(0.0, 0.1, 12)])
        v = np.concatenate([qd, rng.normal(0.0, 1.0, 12)])
        acc = np.concatenate([qdd, rng.normal(0.0, 10.0, 12)])
        residual = system_residual(system, t, x, v, acc)[:n_link].copy()
        applied = _generalized_forces(system, t, x, v, False, np.zeros((3, 3)), 0.0, 0.0)[:n_link].copy()
        impact = impact_force(system, t).copy()
        assert (np.linalg.norm(impact) > 100.0) == (t < 0.02)
        parameters = system.parameters
        generic = rnea(parameters.chain, q, qd, qdd, parameters.gravity, parameters.tool_body, parameters.tool_point,
                       impact)
        expected = generic - applied
        assert np.abs(residual - expected).max() <= RTOL * np.linalg.norm(generic)


def test_rejects_chains_of_another_layout():
    layout = CHAINS["mixed"]()
    # Put a fixed offset on a w body: no longer the build_chain layout.
    pos_fix = layout.chain.pos_fix.copy()
    pos_fix[layout.ecc_index[0, 1]] = [0.0, 0.0, 0.1]
    chain = layout.chain._replace(pos_fix=pos_fix)
    with pytest.raises(ValueError, match="identity fixed transform"):
        eccentricity_directions(chain, layout.rev_index, layout.ecc_index)
    with pytest.raises(ValueError, match="cover"):
        eccentricity_directions(layout.chain, layout.rev_index[:5], layout.ecc_index[:5])


def test_tool_force_on_an_eccentricity_body_is_refused():
    layout = CHAINS["clearance-everywhere"]()
    q, qd, qdd = _state(np.random.default_rng(5), layout)
    directions = eccentricity_directions(layout.chain, layout.rev_index, layout.ecc_index)
    with pytest.raises(ValueError, match="tool_body"):
        clearance_rnea(layout.chain, layout.rev_index, layout.ecc_index, directions, q, qd, qdd,
                       paper_arm().gravity, int(layout.ecc_index[5, 0]), layout.tool_point, np.ones(3))
