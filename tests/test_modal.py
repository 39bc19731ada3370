"""Modal analysis of the arm linearised at a pose, motors locked (SPEC §1.4).

Linearising M(q)q̈ + g(q) = k(θ₀ − q) at a static pose gives
M(q₀)ẍ + (diag(k) + G)x = 0 with G = ∂g/∂q = ∂²V/∂q² (V the potential
energy). The checks use physics that does not go through the code under test:

* G is the Hessian of the potential energy, computed here from a plain-numpy
  forward kinematics of the SPEC §1.1 chain;
* without gravity the problem is exactly the pencil (diag(k), M);
* scaling every stiffness by s scales ω² by s up to the gravity term:
  by Weyl's inequality for the pencil, |ω²(s·k) − s·ω²(k)| ≤ (s − 1)·ρ(G, M),
  ρ the largest |eigenvalue| of G relative to M;
* eigenvectors of a symmetric-definite pencil are M-orthogonal.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import eigh

import fj_gym
from independent_rotations import axis_rotation, rpy_rotation
from fj_gym.analysis.modal import PAPER_TABLE2_HZ, calibrate_stiffness, gravity_stiffness, modal_analysis, modal_table
from fj_gym.dynamics.rigid import rigid_mass_matrix
from fj_gym.presets import paper_arm

Q0 = np.array([0.3, -0.5, 0.8, 0.2, 0.5, 0.1])
G = 9.81
FJ_ROOT = Path(fj_gym.__file__).resolve().parent


def _potential(arm, q):
    """V(q) [J] of the rigid ideal-joint arm, plain numpy."""
    rot, pos = np.eye(3), np.zeros(3)
    energy = 0.0
    for j in range(6):
        pos = pos + rot @ arm.origin_xyz[j]
        rot = rot @ rpy_rotation(*arm.origin_rpy[j]) @ axis_rotation(arm.axis[j], q[j])
        energy += arm.mass[j] * G * (pos + rot @ arm.com[j])[2]
    return energy + arm.payload_kg * G * (pos + rot @ arm.tool_xyz)[2]


def _potential_hessian(arm, q, h=1e-4):
    hess = np.empty((6, 6))
    eye = np.eye(6) * h
    for a in range(6):
        for b in range(6):
            hess[a, b] = (_potential(arm, q + eye[a] + eye[b]) - _potential(arm, q + eye[a] - eye[b])
                          - _potential(arm, q - eye[a] + eye[b]) + _potential(arm, q - eye[a] - eye[b])) / (4 * h * h)
    return hess


def _raises(match, call):
    with pytest.raises(ValueError, match=match) as excinfo:
        call()
    origin = Path(str(excinfo.traceback[-1].path)).resolve()
    assert FJ_ROOT in origin.parents, f"ValueError raised outside fj_gym (in {origin}): {excinfo.value}"


@pytest.fixture(scope="module")
def arm():
    return paper_arm()


@pytest.fixture(scope="module")
def modes(arm):
    return modal_analysis(arm, Q0)


def test_frequencies_positive_ascending(modes):
    f = modes.frequencies_hz
    assert f.shape == (6,)
    assert modes.mode_shapes.shape == (6, 6)
    assert np.all(np.isfinite(f)) and np.all(f > 0)
    assert np.all(np.diff(f) > 0)
    np.testing.assert_array_equal(modes.pose, Q0)
    # shapes are normalised to a unit largest entry
    np.testing.assert_allclose(np.abs(modes.mode_shapes).max(axis=0), 1.0, rtol=1e-12)


def test_gravity_stiffness_is_potential_hessian(arm):
    for payload in (0.0, 4.0):
        trial = arm.replace(payload_kg=payload)
        g_matrix = gravity_stiffness(trial, Q0)
        hess = _potential_hessian(trial, Q0)
        scale = np.abs(hess).max()
        assert scale > 10.0  # gravity stiffness is not trivially zero at this pose
        np.testing.assert_allclose(g_matrix, hess, rtol=0, atol=1e-5 * scale)
    # joint 1 has a vertical axis: rotating it changes no height, so its row and column vanish
    np.testing.assert_allclose(gravity_stiffness(arm, Q0)[0], 0.0, atol=1e-6)


def test_modes_solve_the_linearised_problem(arm, modes):
    mass = rigid_mass_matrix(arm, Q0)
    stiff = np.diag(arm.stiffness) + _potential_hessian(arm, Q0)
    omega_sq = (2 * np.pi * modes.frequencies_hz) ** 2
    for k in range(6):
        phi = modes.mode_shapes[:, k]
        residual = stiff @ phi - omega_sq[k] * mass @ phi
        assert np.linalg.norm(residual) <= 1e-6 * np.linalg.norm(stiff @ phi), k


def test_mode_shapes_are_mass_orthogonal(arm, modes):
    mass = rigid_mass_matrix(arm, Q0)
    gram = modes.mode_shapes.T @ mass @ modes.mode_shapes
    norms = np.sqrt(np.diag(gram))
    normalised = gram / np.outer(norms, norms)
    off = normalised - np.diag(np.diag(normalised))
    assert np.abs(off).max() < 1e-9
    # and K-orthogonal too
    stiff = np.diag(arm.stiffness) + gravity_stiffness(arm, Q0)
    gram_k = modes.mode_shapes.T @ stiff @ modes.mode_shapes
    norms_k = np.sqrt(np.diag(gram_k))
    off_k = gram_k / np.outer(norms_k, norms_k) - np.eye(6)
    assert np.abs(off_k).max() < 1e-9


def test_without_gravity_modes_are_pencil_of_k_and_m(arm):
    weightless = arm.replace(gravity=[0.0, 0.0, 0.0])
    result = modal_analysis(weightless, Q0)
    mass = rigid_mass_matrix(weightless, Q0)
    omega_sq, shapes = eigh(np.diag(weightless.stiffness), mass)
    np.testing.assert_allclose(result.frequencies_hz, np.sqrt(omega_sq) / (2 * np.pi), rtol=1e-12)
    # same shapes up to the normalisation sign/scale
    for k in range(6):
        ours = result.mode_shapes[:, k]
        ref = shapes[:, k] / shapes[np.argmax(np.abs(shapes[:, k])), k]
        ours = ours / ours[np.argmax(np.abs(ours))]
        np.testing.assert_allclose(ours, ref, atol=1e-9)
    # with gravity the spectrum is different (G is not negligible at the lowest modes)
    with_gravity = modal_analysis(arm, Q0).frequencies_hz
    assert not np.allclose(with_gravity, result.frequencies_hz, rtol=1e-6)


@pytest.mark.parametrize("scale", [4.0, 0.25])
def test_stiffness_scaling(arm, modes, scale):
    scaled = modal_analysis(arm.replace(stiffness=arm.stiffness * scale), Q0)
    ratio = scaled.frequencies_hz / modes.frequencies_hz
    mass = rigid_mass_matrix(arm, Q0)
    rho = np.abs(eigh(gravity_stiffness(arm, Q0), mass, eigvals_only=True)).max()
    omega_sq = (2 * np.pi * modes.frequencies_hz) ** 2
    # Weyl: ω²(s k + G) = s ω²(k + G) + ε, |ε| ≤ |s − 1| ρ
    bound = abs(scale - 1.0) * rho / (scale * omega_sq)
    low = np.sqrt(np.maximum(scale * (1 - bound), 0.0))
    high = np.sqrt(scale * (1 + bound))
    assert np.all(ratio >= low * (1 - 1e-9)) and np.all(ratio <= high * (1 + 1e-9)), (ratio, low, high)
    # the brief's coarse form of the same statement for the top modes
    expected = np.sqrt(scale)
    assert np.all(np.abs(ratio[2:] / expected - 1) < 0.05)


def test_soft_springs_make_the_pose_unstable(arm):
    # Gravity stiffness has a negative eigenvalue (~ -50 N·m/rad at Q0): springs
    # of 1 N·m/rad cannot hold the arm, so there is no vibration mode to report.
    assert np.linalg.eigvalsh(gravity_stiffness(arm, Q0)).min() < -1.0
    _raises("unstable", lambda: modal_analysis(arm.replace(stiffness=np.full(6, 1.0)), Q0))


@pytest.mark.parametrize("q0", [np.zeros(5), np.zeros((6, 1)), np.array([0, 0, np.nan, 0, 0, 0.0]),
                                np.array([0, np.inf, 0, 0, 0, 0.0])])
def test_bad_pose_raises(arm, q0):
    _raises("q0", lambda: modal_analysis(arm, q0))
    _raises("q0", lambda: modal_table(arm, q0))


def test_calibrate_reaches_paper_table2(arm):
    """Paper Table 2 has a repeated pair (1.95, 1.95 Hz). Six per-joint springs
    cannot make a generic coupled pencil exactly degenerate (modes of a
    symmetric pencil avoid crossing), so the least-squares fit splits the pair
    slightly: measured −0.36 % / +0.36 % at Q0 (−0.22 % / +0.22 % at the home
    pose), the other four modes to < 1e-4. The test asserts 1 % for all six,
    1e-3 for modes 3–6, and that the pair stays split symmetrically."""
    original = arm.stiffness.copy()
    for pose in (Q0, None):
        calibrated, result = calibrate_stiffness(arm, PAPER_TABLE2_HZ, pose)
        rel = result.frequencies_hz / PAPER_TABLE2_HZ - 1
        assert np.all(np.abs(rel) < 0.01), rel
        assert np.all(np.abs(rel[2:]) < 1e-3), rel
        assert abs(rel[0] + rel[1]) < 1e-3  # the split pair straddles 1.95 Hz
        assert np.all((calibrated.stiffness >= 1e3) & (calibrated.stiffness <= 1e7))
        # the reported result is the calibrated arm's own analysis
        again = modal_analysis(calibrated, pose)
        np.testing.assert_allclose(result.frequencies_hz, again.frequencies_hz, rtol=1e-12)
    np.testing.assert_array_equal(arm.stiffness, original)  # input arm untouched


def test_calibrate_hits_reachable_targets(arm):
    """Targets generated by a known stiffness vector (within ±33 % of the start)
    are met to 1e-6. Only the frequencies are compared: the spectrum does not
    determine the six springs uniquely (here the fit lands on a different
    stiffness vector with the same six frequencies)."""
    truth = arm.replace(stiffness=np.array([2e4, 3e4, 4e4, 2.5e4, 3.5e4, 3e4]))
    targets = modal_analysis(truth, Q0).frequencies_hz
    calibrated, result = calibrate_stiffness(arm, targets, Q0)
    np.testing.assert_allclose(result.frequencies_hz, targets, rtol=1e-6)
    # a uniform +10 % from the start: the fit lands on exactly those springs
    truth = arm.replace(stiffness=arm.stiffness * 1.1)
    calibrated, result = calibrate_stiffness(arm, modal_analysis(truth, Q0).frequencies_hz, Q0)
    np.testing.assert_allclose(calibrated.stiffness, truth.stiffness, rtol=1e-6)


@pytest.mark.parametrize("targets", [np.ones(5), np.array([1, 2, 3, 4, 5, -6.0]), np.zeros(6)])
def test_calibrate_rejects_bad_targets(arm, targets):
    _raises("targets_hz", lambda: calibrate_stiffness(arm, targets, Q0))


def test_modal_table(arm, modes):
    table = modal_table(arm, Q0)
    lines = table.strip().splitlines()
    assert "paper" in lines[0].lower()
    rows = [line for line in lines[2:] if line.startswith("|")]
    assert len(rows) == 6
    for k, row in enumerate(rows):
        cells = [cell.strip() for cell in row.strip("|").split("|")]
        assert int(cells[0]) == k + 1
        assert float(cells[1]) == pytest.approx(modes.frequencies_hz[k], abs=0.006)
        assert float(cells[2]) == pytest.approx(PAPER_TABLE2_HZ[k], abs=1e-9)
        dominant = int(np.argmax(np.abs(modes.mode_shapes[:, k]))) + 1
        assert int(cells[3]) == dominant
    np.testing.assert_array_equal(PAPER_TABLE2_HZ, [1.95, 1.95, 8.61, 32.39, 54.77, 81.41])
