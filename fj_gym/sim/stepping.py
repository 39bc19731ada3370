"""Step-control settings shared by every simulation of the arm."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..integrators import coefficient_array, make_coefficients


def whole_multiple(value, period: float, name: str, period_name: str) -> int:
    """value / period as an int >= 1, or a ValueError naming `name`."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a finite number > 0 (got {value!r})")
    ratio = float(value) / period
    count = int(round(ratio))
    if count < 1 or abs(ratio - count) > 1e-9 * max(1.0, ratio):
        raise ValueError(f"{name} ({value!r} s) must be a whole multiple of {period_name} ({period!r} s)")
    return count


def positive_period(value, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a finite number > 0 (got {value!r})")
    return float(value)


@dataclass(frozen=True)
class StepControl:
    """Time-integration settings.

    base_step [s]: the largest step; it must divide the control period.
    max_level: up to 2^max_level-fold dyadic refinement around impacts.
    atol_eccentricity [m], atol_angle [rad]: local-error tolerances.
    newton_tol [SI velocity]: Newton correction bound; max_newton: iterations.
    method: 'generalized-alpha', 'hht' or 'newmark'; rho_inf its spectral radius.
    The defaults come from the convergence study (results/step_convergence.md).
    """

    base_step: float = 1e-4
    max_level: int = 6
    atol_eccentricity: float = 1e-8
    atol_angle: float = 1e-6
    newton_tol: float = 1e-8
    max_newton: int = 20
    method: str = "generalized-alpha"
    rho_inf: float = 0.8

    def __post_init__(self):
        for name in ("base_step", "atol_eccentricity", "atol_angle", "newton_tol", "rho_inf"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
                    or not math.isfinite(value) or (value <= 0 and name != "rho_inf"):
                raise ValueError(f"StepControl.{name} must be a finite number > 0 (got {value!r})")
        for name, low, high in (("max_level", 0, 20), ("max_newton", 1, 100)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not low <= value <= high:
                raise ValueError(f"StepControl.{name} must be an int in [{low}, {high}] (got {value!r})")
        if not 0.0 <= self.rho_inf <= 1.0:
            raise ValueError(f"StepControl.rho_inf must be in [0, 1] (got {self.rho_inf!r})")
        self.coefficients()  # validates method (and rho_inf for HHT)

    def coefficients(self):
        if self.method == "newmark":
            return make_coefficients("newmark")
        return make_coefficients(self.method, rho_inf=self.rho_inf)

    def coefficient_array(self) -> np.ndarray:
        return coefficient_array(self.coefficients())

    def units_per_period(self, period: float) -> tuple[int, float]:
        """(finest steps per period, finest step [s]); the period must be a multiple of base_step."""
        steps = whole_multiple(period, self.base_step, "control_period", "base_step (StepControl)")
        unit = self.base_step / (1 << int(self.max_level))
        return steps << self.max_level, unit

    @classmethod
    def from_text(cls, text: str, control_period: float | None = None) -> "StepControl":
        """A StepControl from 'field:value,field:value' (the scripts' --candidate syntax), e.g.
        'base_step:2.5e-4,newton_tol:1e-6'; a ValueError names an unknown field or a bad value.
        With control_period [s], the base step must also divide it."""
        settings = {}
        defaults = cls()
        for item in text.split(","):
            key, _, value = item.partition(":")
            if key not in cls.__dataclass_fields__ or not value:
                raise ValueError(f"{key!r} is not a StepControl field (or has no value after ':')")
            kind = type(getattr(defaults, key))
            try:
                number = float(value) if kind is not str else None
            except ValueError:
                raise ValueError(f"StepControl.{key}: {value!r} is not a number") from None
            if kind is int and not number.is_integer():
                raise ValueError(f"StepControl.{key}: {value!r} is not an integer")
            settings[key] = value if kind is str else kind(number)
        step = cls(**settings)
        if control_period is not None:
            step.units_per_period(control_period)
        return step

    def error_weights(self, system) -> np.ndarray:
        """Per-coordinate absolute tolerances (inf = not error-controlled)."""
        n_link = system.parameters.chain.parent.shape[0]
        weights = np.full(n_link + 12, np.inf)
        weights[: n_link + 6] = self.atol_angle
        for j in range(6):
            for k in range(2):
                index = system.parameters.ecc_index[j, k]
                if index >= 0:
                    weights[index] = self.atol_eccentricity
        return weights


def named_step_control(text: str, control_period: float | None = None) -> tuple[str, StepControl]:
    """'NAME=field:value,...' → (NAME, StepControl.from_text(...)): the scripts' --candidate syntax."""
    name, _, fields = text.partition("=")
    if not name or not fields:
        raise ValueError(f"expected NAME=field:value,..., got {text!r}")
    try:
        return name, StepControl.from_text(fields, control_period)
    except ValueError as error:
        raise ValueError(f"{name}: {error}") from None
