"""The arm model: kinematics, inertias, joint clearance, flexibility, motors.

All quantities are SI. Joint-level quantities (stiffness, motor constants) are
expressed on the link side of the gear.
"""
from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from ..constants import N_JOINTS
from .inertia import inertia_violations

CONTACT_LAWS = ("lankarani-nikravesh", "flores")

def checked_number(value, name: str) -> float:
    """float(value), or a ValueError naming `name` (booleans, strings, None and other non-numbers)."""
    if isinstance(value, (bool, np.bool_, str, bytes)) or value is None:
        raise ValueError(f"{name}: expected a number, got {value!r}")
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a number, got {value!r}") from None


def checked_vector(value, name: str, length: int = N_JOINTS) -> np.ndarray:
    """A float copy of shape (length,) from a scalar or `length` numbers; ValueError naming `name`."""
    try:
        raw = np.asarray(value)
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a scalar or {length} numbers, got {value!r}") from None
    if raw.dtype.kind not in "iuf":  # booleans, strings and objects are not numbers here
        raise ValueError(f"{name}: expected a scalar or {length} numbers, got {value!r}")
    if array.ndim == 0:
        array = np.full(length, float(array))
    if array.shape != (length,):
        raise ValueError(f"{name}: expected a scalar or {length} values, got shape {array.shape}")
    return array.copy()


def contact_stiffness(bearing_radius: float, journal_radius: float,
                      young_modulus: float, poisson: float) -> float:
    """Hertz-type stiffness of internal cylindrical contact [N/m^1.5], SPEC §1.3.

    K = 4/(3(σ_B+σ_J)) · sqrt(R_B R_J/(R_B − R_J)), σ = (1 − ν²)/E, same material.
    """
    sigma = (1.0 - poisson ** 2) / young_modulus
    return 4.0 / (3.0 * 2.0 * sigma) * math.sqrt(bearing_radius * journal_radius / (bearing_radius - journal_radius))


@dataclass
class ArmModel:
    """6-DOF flexible-joint arm with radial clearance in every revolute joint.

    Per-joint arrays have length 6 and follow the chain order (base to tool).

    Attributes (units):
        origin_xyz, origin_rpy: joint origins in the parent link frame [m], [rad].
        axis: joint rotation axis in its own frame (unit vectors).
        tool_xyz: tool point in link-6 frame [m].
        mass [kg], com [m] (link frame), inertia [kg·m²] about the COM in link axes.
        payload_kg: point mass at the tool point [kg].
        clearance: radial clearance c = R_B − R_J [m]; 0 means an ideal joint.
        bearing_radius: R_B [m]. young_modulus [Pa], poisson [-] (journal and bearing).
        restitution: c_e [-]. contact_law: 'lankarani-nikravesh' or 'flores'.
        approach_speed_floor: floor for the latched approach speed [m/s].
        mu_static, mu_dynamic [-]; v_static, v_dynamic [m/s]: stick–slip friction.
        stiffness [N·m/rad], damping [N·m·s/rad]: the joint spring-damper.
        gear_ratio [-], rotor_inertia [kg·m²] (motor side), motor_viscous [N·m·s/rad] (link side),
        torque_constant [N·m/A] (motor side), resistance [Ω], inductance [H],
        voltage_limit [V], current_limit [A].
        gravity: base-frame gravity [m/s²].
        metadata: provenance and repairs applied to the data.
    """

    origin_xyz: np.ndarray
    origin_rpy: np.ndarray
    axis: np.ndarray
    tool_xyz: np.ndarray
    mass: np.ndarray
    com: np.ndarray
    inertia: np.ndarray
    payload_kg: float = 0.0
    clearance: np.ndarray = field(default_factory=lambda: np.full(N_JOINTS, 0.25e-3))
    bearing_radius: np.ndarray = field(default_factory=lambda: np.full(N_JOINTS, 20e-3))
    young_modulus: np.ndarray = field(default_factory=lambda: np.full(N_JOINTS, 207e9))
    poisson: np.ndarray = field(default_factory=lambda: np.full(N_JOINTS, 0.3))
    restitution: np.ndarray = field(default_factory=lambda: np.full(N_JOINTS, 0.9))
    contact_law: str = "lankarani-nikravesh"
    approach_speed_floor: float = 1e-4
    mu_static: float = 0.08
    mu_dynamic: float = 0.05
    v_static: float = 1e-4
    v_dynamic: float = 1e-3
    stiffness: np.ndarray = field(default_factory=lambda: np.full(N_JOINTS, 3e4))
    damping: np.ndarray = field(default_factory=lambda: np.full(N_JOINTS, 10.0))
    gear_ratio: np.ndarray = field(default_factory=lambda: np.full(N_JOINTS, 100.0))
    rotor_inertia: np.ndarray = field(default_factory=lambda: np.full(N_JOINTS, 5e-5))
    motor_viscous: np.ndarray = field(default_factory=lambda: np.full(N_JOINTS, 1.0))
    torque_constant: np.ndarray = field(default_factory=lambda: np.full(N_JOINTS, 0.1))
    resistance: np.ndarray = field(default_factory=lambda: np.full(N_JOINTS, 0.5))
    inductance: np.ndarray = field(default_factory=lambda: np.full(N_JOINTS, 1e-3))
    voltage_limit: np.ndarray = field(default_factory=lambda: np.full(N_JOINTS, 48.0))
    current_limit: np.ndarray = field(default_factory=lambda: np.full(N_JOINTS, 40.0))
    gravity: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, -9.81]))
    metadata: dict = field(default_factory=dict)

    def __post_init__(self):
        self.origin_xyz = np.array(self.origin_xyz, dtype=float)
        self.origin_rpy = np.array(self.origin_rpy, dtype=float)
        self.axis = np.array(self.axis, dtype=float)
        self.tool_xyz = np.array(self.tool_xyz, dtype=float)
        self.mass = np.array(self.mass, dtype=float)
        self.com = np.array(self.com, dtype=float)
        self.inertia = np.array(self.inertia, dtype=float)
        self.gravity = np.array(self.gravity, dtype=float)
        for name in ("payload_kg", "approach_speed_floor", "mu_static", "mu_dynamic", "v_static", "v_dynamic"):
            setattr(self, name, checked_number(getattr(self, name), name))
        for name in ("clearance", "bearing_radius", "young_modulus", "poisson", "restitution",
                     "stiffness", "damping", "gear_ratio", "rotor_inertia", "motor_viscous",
                     "torque_constant", "resistance", "inductance", "voltage_limit", "current_limit"):
            setattr(self, name, checked_vector(getattr(self, name), name))
        self.check()

    # ------------------------------------------------------------------ checks
    def check(self) -> None:
        """Raise ValueError naming the link/joint and the violated condition."""
        shapes = {"origin_xyz": (6, 3), "origin_rpy": (6, 3), "axis": (6, 3), "tool_xyz": (3,),
                  "mass": (6,), "com": (6, 3), "inertia": (6, 3, 3), "gravity": (3,)}
        for name, shape in shapes.items():
            value = getattr(self, name)
            if value.shape != shape:
                raise ValueError(f"{name}: expected shape {shape}, got {value.shape}")
            if not np.all(np.isfinite(value)):
                if shape[0] == N_JOINTS:
                    row = int(np.argwhere(~np.isfinite(value.reshape(N_JOINTS, -1)))[0, 0])
                    kind = "joint" if name in ("origin_xyz", "origin_rpy", "axis") else "link"
                    raise ValueError(f"{kind} {row + 1}: {name}: values must be finite")
                raise ValueError(f"{name}: values must be finite")
        for j in range(N_JOINTS):
            norm = np.linalg.norm(self.axis[j])
            if abs(norm - 1.0) > 1e-9:
                raise ValueError(f"joint {j + 1}: axis must be a unit vector (|axis| = {norm:.6g})")
        for j in range(N_JOINTS):
            if not self.mass[j] > 0.0:
                raise ValueError(f"link {j + 1}: mass must be > 0 (got {self.mass[j]!r})")
            problems = inertia_violations(self.inertia[j])
            if problems:
                raise ValueError(f"link {j + 1}: invalid inertia tensor: {'; '.join(problems)}")
        scalars = {"payload_kg": self.payload_kg, "approach_speed_floor": self.approach_speed_floor,
                   "mu_static": self.mu_static, "mu_dynamic": self.mu_dynamic,
                   "v_static": self.v_static, "v_dynamic": self.v_dynamic}
        for name, value in scalars.items():
            if not np.isfinite(value):
                raise ValueError(f"{name}: must be finite (got {value!r})")
        if self.payload_kg < 0:
            raise ValueError(f"payload_kg: must be >= 0 (got {self.payload_kg})")
        if not self.approach_speed_floor > 0:
            raise ValueError("approach_speed_floor: must be > 0")
        if not (0 <= self.mu_dynamic <= self.mu_static):
            raise ValueError("friction: need 0 <= mu_dynamic <= mu_static")
        if not (0 < self.v_static < self.v_dynamic):
            raise ValueError("friction: need 0 < v_static < v_dynamic")
        if self.contact_law not in CONTACT_LAWS:
            raise ValueError(f"contact_law: must be one of {CONTACT_LAWS} (got {self.contact_law!r})")
        per_joint = ("clearance", "bearing_radius", "young_modulus", "poisson", "restitution",
                     "stiffness", "damping", "gear_ratio", "rotor_inertia", "motor_viscous",
                     "torque_constant", "resistance", "inductance", "voltage_limit", "current_limit")
        for name in per_joint:
            values = getattr(self, name)
            for j in range(N_JOINTS):
                if not np.isfinite(values[j]):
                    raise ValueError(f"joint {j + 1}: {name} must be finite (got {values[j]!r})")
        for j in range(N_JOINTS):
            c, radius = self.clearance[j], self.bearing_radius[j]
            if c < 0:
                raise ValueError(f"joint {j + 1}: clearance must be >= 0 (got {c:.6g} m)")
            if not radius > 0:
                raise ValueError(f"joint {j + 1}: bearing_radius must be > 0 (got {radius:.6g} m)")
            if c >= radius:
                raise ValueError(
                    f"joint {j + 1}: clearance ({c:.6g} m) must be smaller than the bearing radius "
                    f"({radius:.6g} m): the journal radius R_J = R_B - c would be <= 0")
            if not 0 < self.restitution[j] <= 1:
                raise ValueError(f"joint {j + 1}: restitution must be in (0, 1] (got {self.restitution[j]})")
            if not 0 <= self.poisson[j] < 0.5:
                raise ValueError(f"joint {j + 1}: poisson must be in [0, 0.5)")
            for name in ("young_modulus", "gear_ratio", "rotor_inertia", "torque_constant",
                         "resistance", "inductance", "voltage_limit", "current_limit", "stiffness"):
                if not getattr(self, name)[j] > 0:
                    raise ValueError(f"joint {j + 1}: {name} must be > 0 (got {getattr(self, name)[j]!r})")
            for name in ("damping", "motor_viscous"):
                if getattr(self, name)[j] < 0:
                    raise ValueError(f"joint {j + 1}: {name} must be >= 0")

    # ------------------------------------------------------------ derived data
    @property
    def journal_radius(self) -> np.ndarray:
        """R_J = R_B − c [m]."""
        return self.bearing_radius - self.clearance

    @property
    def contact_stiffness(self) -> np.ndarray:
        """Per-joint Hertz stiffness K [N/m^1.5] (0 for ideal joints)."""
        return np.array([
            contact_stiffness(self.bearing_radius[j], self.journal_radius[j], self.young_modulus[j], self.poisson[j])
            if self.clearance[j] > 0 else 0.0 for j in range(N_JOINTS)])

    @property
    def reflected_rotor_inertia(self) -> np.ndarray:
        """J = N² J_m, link side [kg·m²]."""
        return self.gear_ratio ** 2 * self.rotor_inertia

    @property
    def joint_torque_constant(self) -> np.ndarray:
        """K_T = N k_t, link-side torque per ampere [N·m/A]."""
        return self.gear_ratio * self.torque_constant

    @property
    def back_emf_constant(self) -> np.ndarray:
        """K_e = N k_t (SI motor: k_e = k_t), volts per link rad/s [V·s/rad]."""
        return self.gear_ratio * self.torque_constant

    def replace(self, **changes) -> "ArmModel":
        """A validated copy with some fields changed."""
        fields = {f.name: copy.deepcopy(getattr(self, f.name)) for f in dataclasses.fields(self)}
        unknown = set(changes) - set(fields)
        if unknown:
            raise ValueError(f"unknown ArmModel fields: {sorted(unknown)}")
        fields.update(changes)
        if "inertia" in changes and "metadata" not in changes:
            # The recorded repairs described the old tensors, not the new ones.
            metadata = dict(fields["metadata"])
            metadata.pop("inertia_repairs", None)
            metadata["inertia"] = "user-supplied"
            fields["metadata"] = metadata
        return ArmModel(**fields)

    def with_clearance(self, clearance_m) -> "ArmModel":
        return self.replace(clearance=checked_vector(clearance_m, "clearance"))

    def to_urdf(self, path) -> str:
        from .urdf import write_urdf
        return write_urdf(self, path)
