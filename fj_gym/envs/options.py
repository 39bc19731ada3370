"""Scenario options of `FlexJointClearance-v0`: validation and domain randomization.

The same keys are accepted as env constructor keywords (defaults for every
reset) and as `reset(options={...})` (that reset only). Every invalid value
raises a ValueError whose message starts with the key. The controller's PID
form (`pid_form`, `pid_reference`) is a constructor keyword only
(`controller_gains`): it is the env's controller, not a scenario.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..control.backstepping import PID_FORMS, PID_REFERENCES, ControllerGains
from ..task.episode import DEFAULT_CONTROLLER_GAINS
from ..task.scenario import N_JOINTS, RANDOMIZABLE, Scenario, finite_number, make_scenario, randomized

#: Range of each scalar option; these are also the observation bounds of the descriptor.
LIMITS = {
    "clearance_mm": (0.0, 5.0),       # [mm], per joint; the journal radius is 20 mm
    "payload_kg": (0.0, 10.0),        # [kg]
    "impact_peak_N": (0.0, 2000.0),   # [N]
    "impact_duration_s": (1e-3, 0.1),  # [s]
    "friction_scale": (0.0, 5.0),     # [-] multiplies μ_s and μ_d
    "clearance_scale": (0.0, 4.0),    # [-] randomize only: multiplies every joint's clearance
}
#: Keys `reset(options=...)` takes. impact_time_s must lie in [ramp_s, T - impact_duration_s] of the
#: scenario (the motion's ramp-in ends before the impact, and the pulse ends by the episode end T);
#: see `check_derived`.
OPTION_KEYS = ("clearance_mm", "payload_kg", "impact_time_s", "impact_peak_N", "impact_duration_s",
               "impact_direction", "friction_scale", "randomize")


def numeric_array(value, name: str, shape: tuple) -> np.ndarray:
    """``value`` as a float64 array of ``shape``; ValueError naming ``name`` for ragged, non-numeric
    or misshapen input."""
    try:
        array = np.asarray(value)
    except (TypeError, ValueError):  # ragged nested lists
        raise ValueError(f"{name} must have shape {shape}, got {value!r}") from None
    if array.dtype.kind not in "iuf":
        raise ValueError(f"{name} must be a real numeric array, got dtype {array.dtype}")
    if array.shape != tuple(shape):
        raise ValueError(f"{name} must have shape {tuple(shape)}, got {array.shape}")
    return array.astype(np.float64)


def _in_limits(key: str, value: np.ndarray, scenario: Scenario, label: str | None = None) -> None:
    """ValueError led by `label` (default: the key) when `value` leaves the key's range."""
    label = label or key
    lo, hi = LIMITS[key] if key in LIMITS else (0.0, scenario.duration_s)
    if key == "impact_time_s":
        if not np.all((value > lo) & (value < hi)):
            raise ValueError(f"{label}: must lie in (0, {hi}) s, the scenario's duration (got {value.tolist()})")
        return
    if not np.all((value >= lo) & (value <= hi)):
        raise ValueError(f"{label}: must lie in [{lo}, {hi}] (got {value.tolist()})")


def _clearance(value) -> np.ndarray:
    try:
        raw = np.asarray(value)
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"clearance_mm: expected one number or {N_JOINTS} numbers, got {value!r}") from None
    if raw.dtype.kind not in "iuf":  # True is not 1 mm, and "0.5" is not a number
        raise ValueError(f"clearance_mm: expected one number or {N_JOINTS} numbers, got {value!r}")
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
            label = f"randomize[{key!r}]"
            lo, hi = np.array([finite_number(lo, label)]), np.array([finite_number(hi, label)])
        if np.any(lo > hi):
            raise ValueError(f"randomize[{key!r}]: need lo <= hi (got {pair!r})")
        _in_limits(key, lo, scenario, f"randomize[{key!r}]")
        _in_limits(key, hi, scenario, f"randomize[{key!r}]")
        checked[key] = (lo, hi) if key == "clearance_mm" else (float(lo[0]), float(hi[0]))
    if "clearance_mm" in checked and "clearance_scale" in checked:
        raise ValueError("randomize['clearance_mm'] and randomize['clearance_scale']: give one of them, not both")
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


def controller_gains(pid_form: str | None, pid_reference: str | None,
                     base: ControllerGains = DEFAULT_CONTROLLER_GAINS) -> ControllerGains:
    """The env's controller: `base` (the default `ControllerGains`, or a task file's) with this PID
    form and error reference (None: base's).

    pid_form "scaled" (default) or "raw" (the paper's u = κ(Kp e + Ki Σe + Kd Δe)); pid_reference
    "demand" (default, e = τ_d − τ_s) or "pre" (the paper's e = τ_pre − τ_s). ValueError naming
    the keyword and the allowed values.
    """
    pid_form = base.pid_form if pid_form is None else pid_form
    pid_reference = base.pid_reference if pid_reference is None else pid_reference
    for name, value, allowed in (("pid_form", pid_form, PID_FORMS), ("pid_reference", pid_reference, PID_REFERENCES)):
        if not isinstance(value, str) or value not in allowed:
            raise ValueError(f"{name}: expected one of {', '.join(map(repr, allowed))}, got {value!r}")
    if (pid_form, pid_reference) == (base.pid_form, base.pid_reference):
        return base
    return replace(base, pid_form=pid_form, pid_reference=pid_reference)


def resolve_scenario(scenario) -> Scenario:
    """A Scenario from a registered name or a Scenario whose plant and nominal models can be built.

    A Scenario whose arm is invalid (e.g. a clearance not smaller than the bearing radius) fails
    here, at env construction, not at every reset.
    """
    if isinstance(scenario, str):
        try:
            return make_scenario(scenario)
        except ValueError as error:
            raise ValueError(f"scenario: {error}") from None
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario: expected a registered name or a Scenario, got {type(scenario).__name__}")
    for part, build in (("plant", scenario.arm), ("nominal model", scenario.nominal_arm)):
        try:
            build()
        except ValueError as error:
            raise ValueError(f"scenario {scenario.name!r}: its {part} is invalid: {error}") from None
    return scenario


def _span(key: str, base: Scenario, options: dict):
    """(lo, hi, label) of a timing key over the fixed value or randomize range in `options`;
    label is how the user gave it (None: the scenario's own value)."""
    ranges = options.get("randomize") or {}
    if key in ranges:
        lo, hi = ranges[key]
        return float(lo), float(hi), f"randomize[{key!r}]"
    if options.get(key) is not None:
        return float(options[key]), float(options[key]), key
    return float(getattr(base, key)), float(getattr(base, key)), None


def check_derived(base: Scenario, options: dict) -> None:
    """Check the constraints between option values, over whole randomize ranges, before any draw.

    `options` is validated (`check_options`). The impact must start at or after the motion's
    ramp-in (impact_time_s >= ramp_s) and its pulse must end by the episode end
    (impact_time_s + impact_duration_s <= T); both are checked at the range ends that matter, so
    every draw of a range accepted here gives a valid scenario. The ValueError is led by the
    user's key, e.g. "randomize['impact_time_s']: ...".
    """
    t_lo, t_hi, t_label = _span("impact_time_s", base, options)
    _, d_hi, d_label = _span("impact_duration_s", base, options)
    ramp, end = base.ramp_s, base.duration_s
    if t_lo < ramp:
        raise ValueError(f"{t_label or 'impact_time_s'}: must be >= ramp_s = {ramp:g} s on scenario "
                         f"{base.name!r}: the motion ramps in before the impact (got {t_lo:g} s); valid "
                         f"impact times: [{ramp:g}, {end - d_hi:g}] s")
    if t_hi + d_hi > end + 1e-12:
        labels = " and ".join(label for label in (t_label, d_label) if label) or "impact_time_s"
        raise ValueError(f"{labels}: the impact pulse must end by the episode end T = {end:g} s on scenario "
                         f"{base.name!r}; the latest pulse is [{t_hi:g}, {t_hi + d_hi:g}] s")
    _check_scaled_clearance(base, options)
    fixed = {key: value for key, value in options.items() if key != "randomize"}
    try:
        base.replace(**fixed)
    except ValueError as error:  # any further cross-field check of Scenario, led by the user's keys
        raise ValueError(f"{', '.join(fixed)}: {error}") from None


def _check_scaled_clearance(base: Scenario, options: dict) -> None:
    """A clearance_scale range must keep every joint's clearance (the fixed option's, else the
    scenario's) within clearance_mm's limit at its upper end."""
    ranges = options.get("randomize") or {}
    if "clearance_scale" not in ranges:
        return
    clearance = options["clearance_mm"] if options.get("clearance_mm") is not None else base.clearance_mm
    largest = float(np.max(clearance)) * ranges["clearance_scale"][1]
    limit = LIMITS["clearance_mm"][1]
    if largest > limit:
        raise ValueError(f"randomize['clearance_scale']: its upper end makes a clearance of {largest:g} mm, "
                         f"above clearance_mm's limit of {limit:g} mm")


def apply_options(base: Scenario, options: dict, rng: np.random.Generator) -> Scenario:
    """The episode's scenario: base with the fixed options set, then the randomize ranges drawn
    from rng (only when randomize is given, so a plain reset consumes no randomness)."""
    check_derived(base, options)
    fixed = {key: value for key, value in options.items() if key != "randomize"}
    scenario = base.replace(**fixed) if fixed else base
    ranges = options.get("randomize")
    if ranges:
        scenario = randomized(scenario, rng, ranges)
    return scenario
