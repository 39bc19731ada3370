"""The Newton matrix's LU (fj_gym.integrators.linalg) and the arm's matrix buffer.

lu_factor/lu_solve are checked three ways: against numpy.linalg.solve, bit
for bit against the plain textbook loops with the same ordering and pivoting
(the speed devices may only skip exact zeros), and for determinism whatever
the factor storage held before. The arm's iteration matrix lives in a
per-system buffer: a call must leave nothing of the previous one behind.
"""
from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from fj_gym.dynamics.arm_system import TORQUE_INPUT, make_arm_system
from fj_gym.integrators import make_newton_cache
from fj_gym.integrators.interface import system_iteration_matrix
from fj_gym.integrators.linalg import lu_factor, lu_solve, make_profile
from fj_gym.sim import StepControl, seated_state
from fj_gym.task.episode import start_episode
from fj_gym.task.scenario import make_scenario


# ----------------------------------------------------------------- helpers
def reference_lu(matrix):
    """Plain dense loops: rows sorted by nonzero count (stable), partial pivoting, no skipping."""
    n = matrix.shape[0]
    counts = (matrix != 0.0).sum(axis=1)
    if (counts == 0).any():
        return None
    order = np.argsort(counts, kind="stable")
    lu = matrix[np.ix_(order, order)].copy()
    pivots = np.zeros(n, dtype=np.int64)
    for k in range(n):
        best = k + int(np.argmax(np.abs(lu[k:, k])))  # first of the largest, as `>` in lu_factor
        if lu[best, k] == 0.0 or not np.isfinite(lu[best, k]):
            return None
        pivots[k] = best
        lu[[k, best]] = lu[[best, k]]
        inv = 1.0 / lu[k, k]
        for i in range(k + 1, n):
            factor = lu[i, k] * inv
            lu[i, k] = factor
            for j in range(k + 1, n):
                lu[i, j] -= factor * lu[k, j]
    return lu, pivots, order


def reference_solve(lu, pivots, order, rhs):
    n = lu.shape[0]
    vec = rhs[order].copy()
    for k in range(n):
        vec[[k, pivots[k]]] = vec[[pivots[k], k]]
    for i in range(n):
        acc = vec[i]
        for j in range(i):
            acc -= lu[i, j] * vec[j]
        vec[i] = acc
    for i in range(n - 1, -1, -1):
        acc = vec[i]
        for j in range(i + 1, n):
            acc -= lu[i, j] * vec[j]
        vec[i] = acc / lu[i, i]
    out = np.empty(n)
    out[order] = vec
    return out


def factor_and_solve(matrix, rhs, cache=None, profiled=True):
    """lu_factor + lu_solve as the integrator calls them; cache: a make_newton_cache tuple to reuse."""
    n = matrix.shape[0]
    lu, pivots, order, profile, work, _, _ = make_newton_cache(n) if cache is None else cache
    out = np.full(n, np.nan)
    if profiled:
        ok = lu_factor(matrix, lu, pivots, order, profile)
        if ok:
            lu_solve(lu, pivots, order, rhs, out, profile, work[1])
    else:
        ok = lu_factor(matrix, lu, pivots, order)
        if ok:
            lu_solve(lu, pivots, order, rhs, out)
    return ok, lu.copy(), pivots.copy(), order.copy(), profile[:, :3].copy(), out


def assert_matches_reference_and_numpy(matrix, rhs):
    ok, lu, pivots, order, _, out = factor_and_solve(matrix, rhs)
    assert ok
    ref_lu, ref_pivots, ref_order = reference_lu(matrix)
    assert np.array_equal(order, ref_order) and np.array_equal(pivots, ref_pivots)
    assert np.array_equal(lu, ref_lu)  # bit for bit (up to the sign of exact zeros)
    assert np.array_equal(out, reference_solve(ref_lu, ref_pivots, ref_order, rhs))
    expected = np.linalg.solve(matrix, rhs)
    scale = np.linalg.cond(matrix) * np.finfo(float).eps * np.abs(expected).max()
    assert np.abs(out - expected).max() <= 100.0 * scale
    # the unprofiled path is the same factor and solution
    plain = factor_and_solve(matrix, rhs, profiled=False)
    assert np.array_equal(plain[1], lu) and np.array_equal(plain[5], out)
    return pivots


@njit(cache=True)
def _iteration_matrix(system, x, v, beta_prime, gamma_prime):
    # returned as is: the system's own buffer, rewritten by its next call
    return system_iteration_matrix(system, 0.0, x, v, np.zeros_like(x), beta_prime, gamma_prime)


def _newton_scales():
    step = StepControl()
    alpha_m, alpha_f, beta, gamma = step.coefficient_array()
    h = step.base_step
    scale = (1.0 - alpha_f) / (1.0 - alpha_m)
    return h * h * beta * scale, h * gamma * scale


@pytest.fixture(scope="module")
def paper_episode():
    episode = start_episode(make_scenario("paper"))
    return episode.system, episode.state.x.copy(), episode.state.v.copy()


# ------------------------------------------------------- random matrices
@pytest.mark.parametrize("n", [1, 2, 3, 5, 8, 17, 30])
@pytest.mark.parametrize("seed", range(3))
def test_dense_random_matrices(n, seed):
    rng = np.random.default_rng(1000 * n + seed)
    matrix = rng.normal(size=(n, n))
    assert_matches_reference_and_numpy(matrix, rng.normal(size=n))


@pytest.mark.parametrize("seed", range(8))
def test_sparse_random_matrices(seed):
    """Rows of very different fill, so the ordering and the row profiles matter."""
    rng = np.random.default_rng(seed)
    n = 12 + 3 * seed
    density = rng.uniform(0.05, 0.3, size=(n, 1))
    matrix = rng.normal(size=(n, n)) * (rng.random((n, n)) < density) + rng.uniform(0.5, 2.0) * np.eye(n)
    assert_matches_reference_and_numpy(matrix, rng.normal(size=n))


def test_a_matrix_that_needs_pivoting():
    # The diagonal is tiny or zero after the ordering: without row swaps the
    # factor would be inaccurate (1e-20) or break down (0).
    matrix = np.array([[1e-20, 1.0, 0.0, 2.0],
                       [1.0, 1.0, 0.0, 1.0],
                       [0.0, 3.0, 0.0, 1.0],
                       [2.0, 1.0, 1.0, 1.0]])
    pivots = assert_matches_reference_and_numpy(matrix, np.array([1.0, -2.0, 0.5, 3.0]))
    assert np.any(pivots != np.arange(4))


@pytest.mark.parametrize("case", ["zero row", "zero column", "dependent rows", "all ones", "infinite"])
def test_singular_or_nonfinite_matrices_return_false(case):
    matrix = np.array([[4.0, 2.0, 1.0], [2.0, 1.0, 0.5], [1.0, 1.0, 1.0]])  # row 0 = 2 · row 1, exactly
    if case == "zero row":
        matrix = np.eye(4)
        matrix[2, :] = 0.0
    elif case == "zero column":
        matrix = np.arange(1.0, 10.0).reshape(3, 3) ** 2
        matrix[:, 1] = 0.0
    elif case == "all ones":
        matrix = np.ones((3, 3))
    elif case == "infinite":
        matrix = np.eye(3)
        matrix[1, 1] = np.inf
    for profiled in (True, False):
        assert not factor_and_solve(matrix, np.ones(matrix.shape[0]), profiled=profiled)[0]


def test_results_do_not_depend_on_what_the_storage_held():
    """Same input, same bits: fresh storage, or storage left by other (or failed) factorisations."""
    rng = np.random.default_rng(7)
    matrix = rng.normal(size=(10, 10)) * (rng.random((10, 10)) < 0.4) + np.eye(10)
    rhs = rng.normal(size=10)
    fresh = factor_and_solve(matrix, rhs)
    cache = make_newton_cache(10)
    for other in (rng.normal(size=(10, 10)), np.zeros((10, 10)), matrix):
        factor_and_solve(other, rhs, cache)
        again = factor_and_solve(matrix, rhs, cache)
        for a, b in zip(fresh, again):
            assert np.array_equal(a, b)


# ---------------------------------------------------------- the arm matrix
@pytest.mark.parametrize("mode", ["voltage", "torque", "mass matrix"])
def test_arm_iteration_matrix(paper_episode, mode):
    system, x, v = paper_episode
    beta_prime, gamma_prime = _newton_scales()
    if mode == "torque":
        arm = make_scenario("paper").arm()
        system = make_arm_system(arm, TORQUE_INPUT)
        x, v, _, _ = seated_state(arm, make_scenario("paper").q0, system)
    elif mode == "mass matrix":
        beta_prime = gamma_prime = 0.0
    matrix = _iteration_matrix(system, x, v, beta_prime, gamma_prime).copy()
    n_link = system.parameters.chain.parent.shape[0]
    assert matrix.shape == (n_link + 12, n_link + 12)
    # the drive rows are the sparse ones that go first (static condensation)
    assert (matrix[n_link:] != 0).sum(axis=1).max() <= 3
    rhs = np.random.default_rng(3).normal(size=matrix.shape[0]) * np.abs(np.diag(matrix))
    ok, _, _, order, profile, _ = factor_and_solve(matrix, rhs)
    assert ok and set(order[:12]) == set(range(n_link, n_link + 12))
    assert np.all(profile[12:, 2] == matrix.shape[0])  # the link block is dense
    assert_matches_reference_and_numpy(matrix, rhs)


def test_arm_matrix_buffer_keeps_nothing_from_the_previous_call(paper_episode):
    """The buffer is rewritten whole: after calls at other states (contact, other mode of the
    mass matrix) the matrix equals a fresh system's, and a kept copy is not changed."""
    system, x, v = paper_episode
    beta_prime, gamma_prime = _newton_scales()
    fresh_system = start_episode(make_scenario("paper")).system
    x_free = x.copy()
    n_link = system.parameters.chain.parent.shape[0]
    x_free[:n_link][system.parameters.rev_index] += 0.01  # beyond the mass-matrix reuse drift
    for iu, iw in system.parameters.ecc_index:
        if iu >= 0:
            x_free[iu] = x_free[iw] = 0.0  # journals centred: no contact terms
    expected = _iteration_matrix(fresh_system, x_free, v, beta_prime, gamma_prime).copy()
    seated = _iteration_matrix(system, x, v, beta_prime, gamma_prime)
    kept = seated.copy()
    assert not np.array_equal(kept, expected)
    _iteration_matrix(system, x, v, 0.0, 0.0)
    again = _iteration_matrix(system, x_free, v, beta_prime, gamma_prime)
    assert np.shares_memory(seated, again)  # one buffer per system
    assert np.array_equal(again, expected)
    assert not np.shares_memory(kept, again) and not np.array_equal(kept, again)
