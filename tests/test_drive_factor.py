"""The drive-condensed Newton factor (linalg.drive_factor / drive_solve).

It is a speed device with a bit-identity claim, so it is checked against the
general lu_factor / lu_solve (themselves checked against textbook loops and
numpy in test_linalg.py): same factor of the link block, same solutions, bit
for bit, on the arm's own matrices and on random matrices of the same
pattern; it must decline, never answer wrongly, whenever lu_factor would
order or pivot differently; the arm's matrix must have the pattern it
promises; and a whole closed-loop episode must come out the same with it and
without it.
"""
from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from fj_gym.dynamics.arm_system import TORQUE_INPUT, drive_links, make_arm_system
from fj_gym.integrators import make_newton_cache
from fj_gym.integrators.genalpha import factor_newton, solve_newton
from fj_gym.integrators.interface import system_iteration_matrix
from fj_gym.integrators.linalg import drive_factor, lu_factor, lu_solve
from fj_gym.sim import seated_state
from fj_gym.sim.closed_loop import pid_gain_matrix, run_episodes, trajectory
from fj_gym.task.episode import start_episode
from fj_gym.task.scenario import make_scenario

N_LINK, P = 18, 6
LINKS = np.array([2, 5, 8, 11, 14, 17], dtype=np.int64)


@njit(cache=True)
def _matrix_copy(system, x, v, beta_prime, gamma_prime):
    return system_iteration_matrix(system, 0.0, x, v, np.zeros_like(x), beta_prime, gamma_prime).copy()


def _general(matrix, rhs):
    n = matrix.shape[0]
    lu, pivots, order, profile, work, _, _ = make_newton_cache(n)
    assert lu_factor(matrix, lu, pivots, order, profile)
    out = np.empty(n)
    lu_solve(lu, pivots, order, rhs, out, profile, np.empty(n))
    return lu, out


def _drive(matrix, rhs, links):
    """(applied, link-block factor, solution) through factor_newton / solve_newton."""
    n = matrix.shape[0]
    lu, pivots, order, profile, work, info, drive = make_newton_cache(n, links)
    assert factor_newton(matrix, lu, pivots, order, profile, drive)
    out = np.empty(n)
    solve_newton(lu, pivots, order, profile, drive, rhs, out, work[1])
    n_link = n - 2 * links.shape[0]
    return bool(drive[2][0] == 1), lu[:n_link, :n_link].copy(), out


def assert_bit_identical(matrix, rhs, links=LINKS, expect_drive=True):
    general_lu, general_out = _general(matrix, rhs)
    applied, block, out = _drive(matrix, rhs, links)
    assert applied == expect_drive
    assert out.tobytes() == general_out.tobytes()  # bit for bit, the sign of zeros included
    if applied:
        n_link = matrix.shape[0] - 2 * links.shape[0]
        assert np.array_equal(block, general_lu[-n_link:, -n_link:])  # lu_factor eliminates the drive rows first


def random_drive_matrix(rng, n_link=N_LINK, links=LINKS, link_density=1.0):
    p = links.shape[0]
    n = n_link + 2 * p
    matrix = np.zeros((n, n))
    block = rng.normal(size=(n_link, n_link)) * (rng.random((n_link, n_link)) < link_density)
    matrix[:n_link, :n_link] = block + 5.0 * np.eye(n_link)
    for j, r in enumerate(links):
        m, e = n_link + j, n_link + p + j
        matrix[e, e] = rng.uniform(1.0, 2.0)
        matrix[e, m] = rng.uniform(-1.0, 1.0)
        matrix[m, m] = rng.uniform(2.0, 3.0)
        matrix[m, e] = rng.uniform(-0.9, 0.9) * matrix[e, e]
        matrix[m, r] = rng.uniform(-1.0, 1.0)
        matrix[r, m] = rng.uniform(-1.0, 1.0)
    return matrix


@pytest.fixture(scope="module")
def arm_states():
    """(system, x, v) of the paper arm: seated at rest, and mid-run under bad and good PID gains."""
    scenario = make_scenario("paper")
    states = []
    for gains, ticks in (((10.0, 23.0, 25.0), 0), ((-19.0, -29.0, 29.0), 400), ((10.0, 23.0, 25.0), 900)):
        episode = start_episode(scenario)
        if ticks:
            run_episodes([episode], pid_gain_matrix(gains)[None], np.array([True]), tick_end=ticks)
        states.append((episode.system, episode.state.x.copy(), episode.state.v.copy()))
    return states


# ------------------------------------------------------------- the arm
def test_the_arm_matrix_has_the_promised_drive_pattern(arm_states):
    for system, x, v in arm_states:
        links = drive_links(system)
        assert np.array_equal(links, LINKS)
        n = x.shape[0]
        allowed = np.zeros((n, n), dtype=bool)
        allowed[:N_LINK, :N_LINK] = True
        for j, r in enumerate(links):
            m, e = N_LINK + j, N_LINK + P + j
            allowed[m, [r, m, e]] = True
            allowed[e, [m, e]] = True
            allowed[r, m] = True
        for beta_prime, gamma_prime in ((1e-9, 1e-5), (2.5e-10, 5e-6), (0.0, 0.0)):
            matrix = _matrix_copy(system, x, v, beta_prime, gamma_prime)
            assert not (matrix[~allowed] != 0.0).any()


def test_bit_identical_to_lu_factor_on_the_arm(arm_states):
    rng = np.random.default_rng(3)
    for system, x, v in arm_states:
        for beta_prime, gamma_prime in ((1e-9, 1e-5), (2.5e-10, 5e-6), (1.6e-8, 4e-5)):
            matrix = _matrix_copy(system, x, v, beta_prime, gamma_prime)
            for _ in range(3):
                assert_bit_identical(matrix, rng.normal(size=matrix.shape[0]) * 10.0 ** rng.uniform(-6, 3))


def test_declines_where_lu_factor_would_order_differently(arm_states):
    """β′ = γ′ = 0 (the mass matrix) has no drive coupling, and the torque-input arm has no current
    coupling: drive rows with fewer entries, which lu_factor orders otherwise. Both fall back."""
    system, x, v = arm_states[1]
    assert_bit_identical(_matrix_copy(system, x, v, 0.0, 0.0), np.ones(x.shape[0]), expect_drive=False)
    scenario = make_scenario("paper")
    torque_system = make_arm_system(scenario.arm(), TORQUE_INPUT)
    xt, vt, _, _ = seated_state(scenario.arm(), scenario.q0, torque_system)
    assert_bit_identical(_matrix_copy(torque_system, xt, vt, 1e-9, 1e-5), np.ones(xt.shape[0]), expect_drive=False)


# --------------------------------------------------- random matrices
@pytest.mark.parametrize("seed", range(9))
def test_bit_identical_on_random_matrices_of_the_pattern(seed):
    rng = np.random.default_rng(seed)
    matrix = random_drive_matrix(rng, link_density=[1.0, 0.5, 0.2][seed % 3])
    dense_enough = bool(((matrix[:N_LINK] != 0).sum(axis=1) >= 4).all())  # else it must decline
    assert_bit_identical(matrix, rng.normal(size=matrix.shape[0]), expect_drive=dense_enough)


def test_a_link_block_that_needs_pivoting():
    rng = np.random.default_rng(11)
    matrix = random_drive_matrix(rng)
    matrix[:N_LINK, :N_LINK] = rng.normal(size=(N_LINK, N_LINK))  # no dominant diagonal
    general_lu, _ = _general(matrix, np.ones(matrix.shape[0]))
    lu, pivots, order, profile, work, info, drive = make_newton_cache(matrix.shape[0], LINKS)
    assert factor_newton(matrix, lu, pivots, order, profile, drive) and drive[2][0] == 1
    assert (pivots[:N_LINK] != np.arange(N_LINK)).any()  # the dense part did swap rows
    assert_bit_identical(matrix, rng.normal(size=matrix.shape[0]))


@pytest.mark.parametrize("case", ["motor pivot", "link pivot", "sparse link row", "zero drive entry",
                                  "nan", "inf"])
def test_declines_rather_than_differ(case):
    rng = np.random.default_rng(5)
    matrix = random_drive_matrix(rng)
    m, e, r = N_LINK + 2, N_LINK + P + 2, LINKS[2]
    if case == "motor pivot":
        matrix[m, e] = 3.0 * matrix[e, e]  # lu_factor pivots on the motor row
    elif case == "link pivot":
        matrix[r, m] = 10.0 * matrix[m, m]  # ... on the link row
    elif case == "sparse link row":
        row = 4 if 4 not in LINKS else 3
        matrix[row, :N_LINK] = 0.0
        matrix[row, row], matrix[row, 0] = 2.0, 0.5  # 2 entries: ordered among the drive rows
    elif case == "zero drive entry":
        matrix[e, m] = 0.0
    else:
        matrix[7, 9] = np.nan if case == "nan" else np.inf
    n = matrix.shape[0]
    lu, pivots, order, profile, work, info, drive = make_newton_cache(n, LINKS)
    assert not drive_factor(matrix, LINKS, lu, pivots, order, profile, drive[1])
    if case in ("nan", "inf"):
        return  # lu_factor's own handling of non-finite entries applies
    assert_bit_identical(matrix, rng.normal(size=n), expect_drive=False)


def test_storage_left_by_either_path_changes_nothing():
    rng = np.random.default_rng(9)
    matrix = random_drive_matrix(rng)
    rhs = rng.normal(size=matrix.shape[0])
    fresh = _drive(matrix, rhs, LINKS)
    n = matrix.shape[0]
    cache = make_newton_cache(n, LINKS)
    lu, pivots, order, profile, work, info, drive = cache
    for other in (rng.normal(size=(n, n)), random_drive_matrix(rng), matrix):
        factor_newton(other, lu, pivots, order, profile, drive)
    out = np.empty(n)
    solve_newton(lu, pivots, order, profile, drive, rhs, out, work[1])
    assert drive[2][0] == 1 and out.tobytes() == fresh[2].tobytes()


# ------------------------------------------------------- whole episode
def test_a_closed_loop_episode_is_the_same_with_and_without_it():
    scenario = make_scenario("short")
    episodes = [start_episode(scenario) for _ in range(2)]
    general = episodes[1]
    n = general.state.x.shape[0]
    general.state = general.state._replace(newton_cache=make_newton_cache(n))
    assert episodes[0].state.newton_cache[6][0].shape[0] == P and general.state.newton_cache[6][0].shape[0] == 0
    pid = np.stack([pid_gain_matrix((-19.0, -29.0, 29.0))] * 2)  # contact-rich: many refactorisations
    run_episodes(episodes, pid, np.array([True, True]))
    assert np.array_equal(episodes[0].state.stats, general.state.stats)
    a, b = trajectory(episodes[0]), trajectory(general)
    for name in ("q", "q_dot", "voltage", "current", "normal_force", "spring_torque"):
        assert getattr(a, name).tobytes() == getattr(b, name).tobytes(), name
