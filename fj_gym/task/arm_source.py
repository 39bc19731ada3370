"""Where a scenario's arms come from: a preset by name (`fj_gym.presets.ARM_PRESETS`) or a URDF file.

A `Scenario` carries an `ArmSource`; its plant is ``source.build(clearance_mm, payload_kg)`` and
its nominal model ``source.build(0, nominal_payload_kg)``. The default source is the `paper`
preset with no overrides, whose arms are `paper_arm(clearance_mm=..., payload_kg=...)` bit for bit.
A source is immutable and hashable (it is part of the scenario's cache keys): override values are
held as floats, strings or tuples of floats.

What a URDF lacks (springs, bearings, contact, motors) is given as overrides, each an `ArmModel`
field or `damping_ratio`; everything not given is the paper arm's value (`fj_gym.model.from_urdf`).
"""
from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from ..model.arm import ArmModel
from ..model.urdf_import import URDF_FIELDS, from_urdf
from ..presets import ARM_PRESETS
from .cache import LRUCache

#: `ArmModel` fields an arm source may override: everything but the kinematics and rigid bodies (the
#: preset's or the URDF's), the clearance and the payload (the scenario's) and the metadata.
OVERRIDABLE = tuple(name for name in ArmModel.__dataclass_fields__
                    if name not in URDF_FIELDS + ("clearance", "payload_kg", "metadata")) + ("damping_ratio",)
#: URDF arms at one payload and no clearance, kept parsed (a scenario set builds hundreds of plants)
URDF_ARM_CACHE_SIZE = 64
_URDF_ARMS = LRUCache(URDF_ARM_CACHE_SIZE)


def _frozen_value(name: str, value):
    """A hashable copy of an override value: str, float or a (nested) tuple of floats."""
    if isinstance(value, str):
        return value
    if isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name}: expected a number or numbers, got {value!r}")
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a number or numbers, got {value!r}") from None
    return float(array) if array.ndim == 0 else tuple(array.tolist())


@dataclass(frozen=True)
class ArmSource:
    """An arm preset or a URDF file, and the `ArmModel` values that replace its defaults.

    preset: a name of `fj_gym.presets.ARM_PRESETS` (None with `urdf`); urdf: path of a URDF file
    (read by `fj_gym.model.from_urdf`); tool_link, locked_joints ((joint, position [rad or m]),
    ...): `from_urdf`'s arguments; overrides: ((field, value), ...) of `OVERRIDABLE` in their
    `ArmModel` units (SI), e.g. (("stiffness", 2e4),).
    """

    preset: str | None = "paper"
    urdf: str | None = None
    tool_link: str | None = None
    locked_joints: tuple = ()
    overrides: tuple = ()

    def __post_init__(self):
        if (self.preset is None) == (self.urdf is None):
            raise ValueError("arm: give a preset or a urdf, not both and not neither")
        if self.preset is not None and self.preset not in ARM_PRESETS:
            raise ValueError(f"preset: unknown arm preset {self.preset!r}; known: {', '.join(ARM_PRESETS)}")
        if self.urdf is not None:
            if not isinstance(self.urdf, str) or not os.path.isfile(self.urdf):
                raise ValueError(f"urdf: no such file: {self.urdf}")
        elif self.tool_link is not None or self.locked_joints:
            raise ValueError("tool_link, locked_joints: only a urdf arm takes them")
        overrides = []
        for name, value in dict(self.overrides).items():
            if name not in OVERRIDABLE:
                raise ValueError(f"{name}: not an arm value a source may set; valid: {', '.join(OVERRIDABLE)}")
            overrides.append((name, _frozen_value(name, value)))
        object.__setattr__(self, "overrides", tuple(sorted(overrides)))
        locked = tuple(sorted((str(name), float(position)) for name, position in dict(self.locked_joints).items()))
        object.__setattr__(self, "locked_joints", locked)

    def _keywords(self, extra: dict) -> dict:
        keywords = {name: np.array(value) if isinstance(value, tuple) else value for name, value in self.overrides}
        keywords.update(extra)
        return keywords

    def build(self, clearance_mm, payload_kg: float, **extra) -> ArmModel:
        """The arm with this radial clearance per joint [mm] (scalar or 6) and tool payload [kg].

        extra: further `ArmModel` fields (or damping_ratio) over the source's own overrides.
        """
        keywords = self._keywords(extra)
        if self.preset is not None:
            return ARM_PRESETS[self.preset](clearance_mm=clearance_mm, payload_kg=payload_kg, **keywords)
        if extra:  # e.g. a perturbed nominal model: built afresh, not cached
            return self._from_urdf(clearance_mm, payload_kg, keywords)
        # from_urdf's damping depends on the payload, not on the clearance: one parse per payload
        key = (self, float(payload_kg))
        arm = _URDF_ARMS.get_or_build(key, lambda: self._from_urdf(0.0, payload_kg, keywords))
        return arm.with_clearance(np.broadcast_to(np.asarray(clearance_mm, dtype=float), (6,)) * 1e-3)

    def _from_urdf(self, clearance_mm, payload_kg, keywords) -> ArmModel:
        return from_urdf(self.urdf, tool_link=self.tool_link, locked_joints=dict(self.locked_joints),
                         clearance_mm=clearance_mm, payload_kg=payload_kg, **keywords)

    def label(self) -> str:
        """What the arm is, in a few words: 'preset paper' or 'URDF /path/arm.urdf'."""
        return f"preset {self.preset}" if self.preset is not None else f"URDF {self.urdf}"


#: The paper preset without overrides: every built-in scenario's arm.
PAPER_ARM = ArmSource()
