"""Modal analysis of the flexible-joint arm linearised at a pose (SPEC §1.4).

The rigid links with ideal joints hang on the joint springs with the motors
held (brakes or a stiff position loop: the usual test condition; with free
rotors the arm has no static equilibrium under gravity). Linearising
M(q)q̈ + g(q) = k(θ₀ − q) about a static pose gives

    M(q₀) ẍ + (k + G) x = 0

with G = ∂g/∂q the gravity stiffness (central differences). The generalized
eigenproblem K φ = ω² M φ gives natural frequencies f = ω/2π [Hz] and mode
shapes φ (normalised to unit largest entry).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import eigh
from scipy.optimize import least_squares

from ..constants import N_JOINTS
from ..dynamics.rigid import rigid_gravity, rigid_mass_matrix

PAPER_TABLE2_HZ = np.array([1.95, 1.95, 8.61, 32.39, 54.77, 81.41])


@dataclass
class ModalResult:
    frequencies_hz: np.ndarray
    mode_shapes: np.ndarray  # columns are modes
    pose: np.ndarray
    boundary: str


def gravity_stiffness(arm, q0, step: float = 1e-6) -> np.ndarray:
    """G = ∂g/∂q at q0 [N·m/rad], symmetrised."""
    q0 = np.asarray(q0, dtype=float)
    g_matrix = np.empty((N_JOINTS, N_JOINTS))
    for k in range(N_JOINTS):
        dq = np.zeros(N_JOINTS)
        dq[k] = step
        g_matrix[:, k] = (rigid_gravity(arm, q0 + dq) - rigid_gravity(arm, q0 - dq)) / (2 * step)
    return 0.5 * (g_matrix + g_matrix.T)


def modal_analysis(arm, q0=None) -> ModalResult:
    """Natural frequencies [Hz] (ascending) and mode shapes at pose q0 [rad], motors locked."""
    q0 = np.zeros(N_JOINTS) if q0 is None else np.asarray(q0, dtype=float)
    if q0.shape != (6,) or not np.all(np.isfinite(q0)):
        raise ValueError(f"q0: expected 6 finite joint angles, got {q0!r}")
    mass = rigid_mass_matrix(arm, q0)
    stiff = np.diag(arm.stiffness) + gravity_stiffness(arm, q0)
    omega_sq, shapes = eigh(stiff, mass)
    if omega_sq.min() <= 0:
        raise ValueError(f"pose is statically unstable on its springs (smallest ω² = {omega_sq.min():.3g})")
    shapes = shapes / np.abs(shapes).max(axis=0)
    return ModalResult(np.sqrt(omega_sq) / (2 * np.pi), shapes, q0, "motors-locked")


def calibrate_stiffness(arm, targets_hz=PAPER_TABLE2_HZ, q0=None, bounds=(1e3, 1e7)):
    """Per-joint stiffness [N·m/rad] whose motors-locked frequencies best match
    targets_hz (least squares in log frequency). Returns (arm copy, result)."""
    targets = np.sort(np.asarray(targets_hz, dtype=float))
    if targets.shape != (6,) or np.any(targets <= 0):
        raise ValueError("targets_hz must be 6 positive frequencies")

    def residual(log_k):
        trial = arm.replace(stiffness=np.exp(log_k))
        return np.log(modal_analysis(trial, q0).frequencies_hz) - np.log(targets)

    fit = least_squares(residual, np.log(arm.stiffness), bounds=(np.log(bounds[0]), np.log(bounds[1])))
    calibrated = arm.replace(stiffness=np.exp(fit.x))
    return calibrated, modal_analysis(calibrated, q0)


def modal_table(arm, q0=None) -> str:
    """Markdown table of our motors-locked modes beside paper Table 2."""
    result = modal_analysis(arm, q0)
    lines = ["| mode | this model [Hz] | paper Table 2 [Hz] | dominant joint |", "|---|---|---|---|"]
    for k, (freq, paper) in enumerate(zip(result.frequencies_hz, PAPER_TABLE2_HZ)):
        joint = int(np.argmax(np.abs(result.mode_shapes[:, k]))) + 1
        lines.append(f"| {k + 1} | {freq:.2f} | {paper:.2f} | {joint} |")
    return "\n".join(lines)
