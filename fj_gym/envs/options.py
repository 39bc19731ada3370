"""Scenario options of `FlexJointClearance-v0`: validation and domain randomization.

The same keys are accepted as env constructor keywords (defaults for every
reset) and as `reset(options={...})` (that reset only). Every invalid value
raises a ValueError whose message starts with the key.
"""
from __future__ import annotations

import numpy as np

from ..control.scenario import N_JOINTS, RANDOMIZABLE, Scenario, finite_number, make_scenario, randomized

#: Range of each scalar option; these are also the observation bounds of the descriptor.
LIMITS = {
    "clearance_mm": (0.0, 5.0),       # [mm], per joint; the journal radius is 20 mm
    "payload_kg": (0.0, 10.0),        # [kg]
    "impact_peak_N": (0.0, 2000.0),   # [N]
    "impact_duration_s": (1e-3, 0.1),  # [s]
    "friction_scale": (0.0, 5.0),     # [-] multiplies μ_s and μ_d
}
#: Keys `reset(options=...)` takes. impact_time_s must lie in (0, duration) of the scenario.
OPTION_KEYS = ("clearance_mm", "payload_kg", "impact_time_s", "impact_peak_N", "impact_duration_s",
               "impact_direction", "friction_scale", "randomize")


def _in_limits(key: str, value: np.ndarray, scenario: Scenario) -> None:
    lo, hi = LIMITS[key] if key in LIMITS else (0.0, scenario.duration_s)
    if key == "impact_time_s":
        if not np.all((value > lo) & (value < hi)):
            raise ValueError(f"{key}: must lie in (0, {hi}) s, the scenario's duration (got {value.tolist()})")
        return
    if not np.all((value >= lo) & (value <= hi)):
        raise ValueError(f"{key}: must lie in [{lo}, {hi}] (got {value.tolist()})")


def _clearance(value) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"clearance_mm: expected one number or {N_JOINTS} numbers, got {value!r}") from None
    if array.ndim == 0:
        array = np.full(N_JOINTS, float(array))
    if array.shape != (N_JOINTS,):
        raise ValueError(f"clearance_mm: expected one number or {N_JOINTS} numbers, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"clearance_mm: must be finite, got {array.tolist()}")
    return array


def _ranges(scenario: Scenario, ranges) -> dict:
    """Validate a randomize dict {key: (lo, hi)} against RANDOMIZABLE and LIMITS."""
    if not isinstance(ranges, dict):
        raise ValueError(f"randomize: expected a dict {{key: (lo, hi)}}, got {type(ranges).__name__}")
    checked = {}
    for key, pair in ranges.items():
        if key not in RANDOMIZABLE:
            raise ValueError(f"randomize: unknown key {key!r}; valid keys: {', '.join(RANDOMIZABLE)}")
        try:
            lo, hi = pair
        except (TypeError, ValueError):
            raise ValueError(f"randomize[{key!r}]: expected a (lo, hi) pair, got {pair!r}") from None
        if key == "clearance_mm":
            lo, hi = _clearance(lo), _clearance(hi)
        else:
            lo, hi = np.array([finite_number(lo, key)]), np.array([finite_number(hi, key)])
        if np.any(lo > hi):
            raise ValueError(f"randomize[{key!r}]: need lo <= hi (got {pair!r})")
        try:
            _in_limits(key, lo, scenario)
            _in_limits(key, hi, scenario)
        except ValueError as error:
            raise ValueError(f"randomize[{error}") from None
        checked[key] = (lo, hi) if key == "clearance_mm" else (float(lo[0]), float(hi[0]))
    return checked


def check_options(options, scenario: Scenario) -> dict:
    """Validated copy of an options dict (None → {}); ValueError naming the bad key."""
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise ValueError(f"options: expected a dict, got {type(options).__name__}")
    out = {}
    for key, value in options.items():
        if key not in OPTION_KEYS:
            raise ValueError(f"{key}: unknown scenario option; valid options: {', '.join(OPTION_KEYS)}")
        if value is None:
            continue
        if key == "randomize":
            out[key] = _ranges(scenario, value)
        elif key == "clearance_mm":
            out[key] = _clearance(value)
            _in_limits(key, out[key], scenario)
        elif key == "impact_direction":
            try:
                direction = np.asarray(value, dtype=float)
            except (TypeError, ValueError):
                raise ValueError(f"impact_direction: expected 3 numbers, got {value!r}") from None
            if direction.shape != (3,) or not np.all(np.isfinite(direction)) or not np.linalg.norm(direction) > 0:
                raise ValueError(f"impact_direction: expected a finite nonzero 3-vector, got {value!r}")
            out[key] = direction
        else:
            out[key] = finite_number(value, key)
            _in_limits(key, np.array([out[key]]), scenario)
    return out


def resolve_scenario(scenario) -> Scenario:
    """A Scenario from a registered name or a Scenario."""
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, str):
        return make_scenario(scenario)
    raise ValueError(f"scenario: expected a registered name or a Scenario, got {type(scenario).__name__}")


def apply_options(base: Scenario, options: dict, rng: np.random.Generator) -> Scenario:
    """The episode's scenario: base with the fixed options set, then the randomize ranges drawn
    from rng (only when randomize is given, so a plain reset consumes no randomness)."""
    fixed = {key: value for key, value in options.items() if key != "randomize"}
    try:
        scenario = base.replace(**fixed) if fixed else base
    except ValueError as error:  # cross-field checks, e.g. the pulse must end by the episode end
        raise ValueError(str(error)) from None
    ranges = options.get("randomize")
    if ranges:
        scenario = randomized(scenario, rng, ranges)
    return scenario
