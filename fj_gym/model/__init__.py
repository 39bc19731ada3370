"""Arm models: parameters and their validation, inertia repair, URDF export and import (the presets are `fj_gym.presets`)."""
from .arm import CONTACT_LAWS, ArmModel, contact_stiffness
from .inertia import inertia_violations, repair_inertia
from .urdf_import import from_urdf

__all__ = ["ArmModel", "contact_stiffness", "inertia_violations", "repair_inertia", "CONTACT_LAWS", "from_urdf"]
