"""Fast paths outside the Newton iteration must compute what their plain forms do: the
allocation-free tool point and normal forces recorded at every output row, and the separable
RBF basis and the small SPD solve the controller evaluates every tick."""
from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from fj_gym.control.backstepping import N_BASIS, N_CENTRES, N_CENTRES_PER_AXIS, rbf_features, spd_solve
from fj_gym.dynamics.arm_system import contact_state, make_arm_system, normal_forces_into, tool_position
from fj_gym.dynamics.chain import world_poses
from fj_gym.presets import paper_arm
from fj_gym.sim import seated_state

@pytest.fixture(scope="module")
def arm_state(pose):
    arm = paper_arm()
    system = make_arm_system(arm)
    x, v, _, _ = seated_state(arm, pose, system)
    return arm, system, x, v


@njit(cache=True)
def _normal_forces(system, x, v):
    out = np.full(6, 7.0)
    normal_forces_into(system, x, v, out)
    return out


@pytest.mark.parametrize("seed", range(4))
def test_output_row_helpers_match_the_general_forms(arm_state, seed):
    """The allocation-free tool point and normal forces recorded at every output row equal the
    world-pose composition and the full contact state."""
    arm, _, x, v = arm_state
    system = make_arm_system(arm.with_clearance(np.array([2.5e-4, 0.0, 2.5e-4, 2.5e-4, 0.0, 2.5e-4]))
                             if seed % 2 else arm)
    rng = np.random.default_rng(seed)
    parameters = system.parameters
    n_link = parameters.chain.parent.shape[0]
    x = np.zeros(n_link + 12)
    v = np.zeros(n_link + 12)
    x[parameters.rev_index] = rng.uniform(-2.0, 2.0, 6)
    v[parameters.rev_index] = rng.normal(size=6)
    for j in range(6):
        if parameters.ecc_index[j, 0] >= 0:
            phi = rng.uniform(-np.pi, np.pi)
            radius = parameters.clearance[j] + rng.uniform(-2e-6, 2e-6)
            x[parameters.ecc_index[j]] = radius * np.array([np.cos(phi), np.sin(phi)])
            v[parameters.ecc_index[j]] = rng.normal(scale=1e-3, size=2)
    rotations, origins = world_poses(parameters.chain, x[:n_link])
    tool = origins[parameters.tool_body] + rotations[parameters.tool_body] @ parameters.tool_point
    assert np.allclose(tool_position(system, x), tool, rtol=0, atol=1e-14)
    forces = _normal_forces(system, x, v)
    assert np.array_equal(forces, contact_state(system, x, v)[:, 0])
    assert (forces > 0).any() and (forces[parameters.ecc_index[:, 0] < 0] == 0).all()


@njit(cache=True)
def _features(accel, rate, width):
    out = np.full(N_BASIS, 7.0)
    rbf_features(accel, rate, width, out)
    return out


@pytest.mark.parametrize("width", [0.35, 0.5, 1.0])
def test_separable_rbf_basis_equals_the_grid_gaussian(width):
    centres = np.linspace(-1.0, 1.0, N_CENTRES_PER_AXIS)
    rng = np.random.default_rng(3)
    for accel, rate in rng.uniform(-1.5, 1.5, size=(50, 2)):
        grid = np.array([np.exp(-((accel - ca) ** 2 + (rate - cb) ** 2) / (2 * width ** 2))
                         for ca in centres for cb in centres])
        out = _features(accel, rate, width)
        # the product rounds the exponent differently: ~|exponent| ulp, |exponent| ≤ ~50 here
        assert np.allclose(out[:N_CENTRES], grid, rtol=1e-13, atol=0)
        assert out[N_CENTRES] == 1.0 and out.shape == (N_BASIS,)


@pytest.mark.parametrize("seed", range(5))
def test_spd_solve_matches_numpy(seed):
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(6, 6))
    matrix = a @ a.T + 0.1 * np.eye(6)
    rhs = rng.normal(size=6)
    assert np.allclose(spd_solve(matrix, rhs), np.linalg.solve(matrix, rhs), rtol=1e-10, atol=1e-12)


def test_spd_solve_flags_an_indefinite_matrix_with_nan():
    matrix = np.diag([1.0, -1.0, 1.0, 1.0, 1.0, 1.0])
    assert np.isnan(spd_solve(matrix, np.ones(6))).all()
