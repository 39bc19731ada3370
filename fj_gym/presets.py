"""Arm presets: the paper's arm (`paper_arm`), from SPEC §1.1 kinematics and paper Table 1.

A preset sits above the dynamics: its default joint damping comes from the rigid
mass matrix at the home pose.
"""
from __future__ import annotations

import math

import numpy as np

from .dynamics.rigid import rigid_mass_matrix
from .model.arm import N_JOINTS, ArmModel, checked_number, checked_vector
from .model.inertia import repair_inertia

# SPEC §1.1: UR10-like chain, URDF-style joint origins in the parent frame.
UR10_ORIGIN_XYZ = np.array([
    [0.0, 0.0, 0.1273],
    [0.0, 0.220941, 0.0],
    [0.0, -0.1719, 0.612],
    [0.0, 0.0, 0.5723],
    [0.0, 0.1149, 0.0],
    [0.0, 0.0, 0.1157],
])
UR10_ORIGIN_RPY = np.array([
    [0.0, 0.0, 0.0],
    [0.0, math.pi / 2, 0.0],
    [0.0, 0.0, 0.0],
    [0.0, math.pi / 2, 0.0],
    [0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0],
])
UR10_AXIS = np.array([[0, 0, 1], [0, 1, 0], [0, 1, 0], [0, 1, 0], [0, 0, 1], [0, 1, 0]], dtype=float)
UR10_TOOL_XYZ = np.array([0.0, 0.0922, 0.0])

# Paper Table 1, as printed (links 2, 3, 5, 6 are not valid rigid bodies).
TABLE1_MASS = np.array([8.69, 8.65, 6.43, 6.43, 5.96, 5.96])
TABLE1_COM = np.array([
    [0.0018, 0.037, 0.012],
    [0.0018, 0.037, -0.012],
    [0.0028, 0.0028, 0.00003],
    [0.0027, 0.0027, 0.0003],
    [0.0018, 0.0018, 0.0030],
    [0.0018, 0.0018, 0.0030],
])
TABLE1_INERTIA = np.array([
    [[0.086, 0, 0], [0, 0.086, 0], [0, 0, 0.019]],
    [[0.261, 0, 0], [0, 0.296, 0.388], [0, -0.388, 0.236]],
    [[0.67, 0, -0.22], [0, 0.587, 0], [0.22, 0, 0.666]],
    [[0.58, 0, 0], [0, 0.576, 0], [0, 0, 0.578]],
    [[0.132, 0, 0], [0, 0.512, 0], [0, 0, 0.132]],
    [[0.132, 0, 0], [0, 0.512, 0], [0, 0, 0.132]],
])


def paper_inertias() -> tuple[np.ndarray, list[str]]:
    """Table 1 inertias after the documented repair, and the repair log."""
    repaired = np.empty_like(TABLE1_INERTIA)
    log = []
    for j in range(N_JOINTS):
        repaired[j], steps = repair_inertia(TABLE1_INERTIA[j])
        log.extend(f"link {j + 1}: {step}" for step in steps)
    return repaired, log


def paper_arm(clearance_mm=0.25, payload_kg: float = 0.0, damping_ratio: float = 0.03, **overrides) -> ArmModel:
    """The 'paper' preset: SPEC §1.1 kinematics, Table 1 masses and COMs,
    repaired inertias, steel journals (R_B = 20 mm, c_e = 0.9), joint springs
    of 3e4 N·m/rad (harmonic-drive range).

    Args:
        clearance_mm: radial clearance per joint [mm], scalar or 6 values.
        payload_kg: point mass at the tool [kg].
        damping_ratio: sets the spring damping d_j = 2ζ·sqrt(k_j M_jj(0)),
            with M_jj the link-side inertia at the home pose (unless
            `damping` is given in overrides).
        overrides: any other ArmModel field.
    """
    inertia, repair_log = paper_inertias()
    clearance = _checked_clearance_mm(clearance_mm, overrides.get("bearing_radius", 20e-3)) * 1e-3
    payload_kg = checked_number(payload_kg, "payload_kg")
    damping_ratio = checked_number(damping_ratio, "damping_ratio")
    fields = dict(
        origin_xyz=UR10_ORIGIN_XYZ, origin_rpy=UR10_ORIGIN_RPY, axis=UR10_AXIS, tool_xyz=UR10_TOOL_XYZ,
        mass=TABLE1_MASS, com=TABLE1_COM, inertia=inertia, payload_kg=payload_kg, clearance=clearance,
        metadata={"preset": "paper", "source": "paper Table 1 + SPEC §1.1 (UR10-like kinematics)",
                  "inertia_repairs": repair_log},
    )
    if "inertia" in overrides:
        fields["metadata"] = {**fields["metadata"], "inertia_repairs": [], "inertia": "user-supplied"}
    fields.update(overrides)
    arm = ArmModel(**fields)
    if "damping" in overrides:
        return arm
    if not (np.isfinite(damping_ratio) and damping_ratio >= 0):
        raise ValueError(f"damping_ratio: must be finite and >= 0 (got {damping_ratio!r})")
    inertia_home = np.diag(rigid_mass_matrix(arm, np.zeros(N_JOINTS)))
    damping = 2.0 * damping_ratio * np.sqrt(arm.stiffness * inertia_home)
    arm.metadata["damping"] = f"d_j = 2*{damping_ratio}*sqrt(k_j*M_jj(q=0))"
    return arm.replace(damping=damping)


def _checked_clearance_mm(clearance_mm, bearing_radius_m) -> np.ndarray:
    """Per-joint clearance (6,) [mm] from a scalar or 6 numbers, each in [0, R_B); ValueError naming clearance_mm."""
    clearance = checked_vector(clearance_mm, "clearance_mm")
    radius_mm = checked_vector(bearing_radius_m, "bearing_radius") * 1e3
    for j in range(N_JOINTS):
        if not np.isfinite(clearance[j]):
            raise ValueError(f"clearance_mm: joint {j + 1}: clearance must be finite (got {clearance[j]!r})")
        if clearance[j] < 0:
            raise ValueError(f"clearance_mm: joint {j + 1}: clearance must be >= 0 (got {clearance[j]:g} mm)")
        if np.isfinite(radius_mm[j]) and clearance[j] >= radius_mm[j]:
            raise ValueError(f"clearance_mm: joint {j + 1}: clearance ({clearance[j]:g} mm) must be smaller than "
                             f"the bearing radius ({radius_mm[j]:g} mm): the journal radius R_J = R_B - c would "
                             f"be <= 0")
    return clearance


#: Arm presets by name: builder(clearance_mm, payload_kg, **overrides) -> ArmModel. A task file's
#: `[arm] preset` and `fj_gym.task.arm_source.ArmSource` name them.
ARM_PRESETS = {"paper": paper_arm}
