"""The closed-loop task: reference trajectory, pre-applied torque, impact, clearances.

A `Scenario` fixes everything that defines one episode of the task (SPEC §1.5,
§3.1): the reference x_d(t), the external tool impact, the per-joint
clearances, the payload and the seed. `reference(scenario)` samples x_d and
its derivatives at every control tick and computes the pre-applied torque

    τ_pre(t) = M₀(x_d) ẍ_d + C₀(x_d, ẋ_d) ẋ_d + g₀(x_d),

the inverse dynamics of the nominal, rigid, clearance-free model along x_d.

Trajectory (per joint j, all six move), a sinusoid whose phase spins up:

    x_d,j(t) = q0_j + A_j [sin(ω_j S(t) + φ_j) − sin φ_j],   ω_j = 2π / P_j,

    S(t) = ∫₀ᵗ s(u) du,  s(t) = 35τ⁴ − 84τ⁵ + 70τ⁶ − 20τ⁷,  τ = min(t / T_r, 1),

so the phase rate is θ̇_j = ω_j s(t): it rises from 0 to ω_j over the ramp-in
window T_r (the C³ "smootherstep"), and S(t) = t − T_r/2 afterwards. Hence
x_d(0) = q0 with ẋ_d = ẍ_d = 0 (the seated start is consistent; the jerk at 0
is 0 too), |ẋ_d,j| ≤ A_j ω_j at all times, |x_d,j − q0_j| ≤ A_j(1 + |sin φ_j|),
and x_d is C⁴ (analytic off t = 0 and t = T_r). The jerk is returned too, for
controllers that differentiate ẍ_d analytically. The motion continues,
unchanged, through the impact to the end of the episode.

A scenario may follow joint waypoints instead (`waypoint_times_s`, `waypoints_rad`): rest to
rest from q0 through each pose on a smootherstep segment, C³ as well (`waypoint_state`).

The default (`paper`) motion sweeps the arm about q0 = (0.3, −1.5, 0, −1.55,
0.5, 0.1) rad, near the UR "upright" home pose (0, −π/2, 0, −π/2, 0, 0):
amplitudes (0.35, 0.28, 0.22, 0.17, 0.11, 0.07) rad, periods (2.5, 2.0, 1.6,
1.25, 1.0, 0.8) s, T_r = 0.5 s, so |ẋ_d| ≤ 0.88 rad/s and |ẍ_d| ≤ 4.4 rad/s².
Load reversals (see `reversal_report`; measured on `paper`):

- τ_pre changes sign in every joint, both before and after the impact at
  3 s: the upper arm and forearm swing through the vertical, so the gravity
  torques of the shoulder (2) and elbow (3) cross zero (τ_2 ∈ [−254, 188],
  τ_3 ∈ [−138, 102] N·m, sign changes near 1.2, 2.1, 3.2, 4.1 s); the base
  (1, vertical axis, no gravity torque) and the wrist (4-6, small gravity
  torques) reverse with their inertial torque (5-9 sign changes each).
- The in-plane journal load (what presses a journal against its bearing)
  turns all the way round in joints 1 (the weight is axial; only inertial
  loads act in the plane) and 5 (axis near vertical): those journals cross
  their clearances during the motion. Joints 2, 3 and 4 have horizontal
  axes and carry the weight of the arm beyond them (140-390 N) in the bearing
  plane; with |ẍ_d| < 5 rad/s² their loads turn < 100° and they stay seated
  (the journal slides round the bearing). Joint 6 (45-77 N) turns ~100°.
  The default impact (200 N, forward and upward) unloads the wrist and lifts
  journals 4-6 off their seats as well.
"""
from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import numpy as np

from ..constants import N_JOINTS, SWEEP_CLEARANCES_MM
from .arm_source import PAPER_ARM, ArmSource
from .cache import LRUCache

_ZERO3 = np.zeros(3)

# Default task (SPEC §3.1). Joint periods are distinct, so the joint motions
# do not stay in phase; amplitudes keep |ẋ_d| < 1 rad/s and |ẍ_d| < 5 rad/s².
DEFAULT_Q0 = (0.3, -1.5, 0.0, -1.55, 0.5, 0.1)
DEFAULT_AMPLITUDES = (0.35, 0.28, 0.22, 0.17, 0.11, 0.07)
DEFAULT_PERIODS = (2.5, 2.0, 1.6, 1.25, 1.0, 0.8)
DEFAULT_PHASES = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
# Forward and upward (a tool struck from below-front): the upward part
# unloads the wrist bearings, so the impact also lifts journals 4 and 6 off
# their seats; the gravity-loaded shoulder and elbow journals stay seated.
DEFAULT_IMPACT_DIRECTION = (0.6, 0.0, 0.8)


def _waypoint_times(value) -> np.ndarray:
    """Waypoint times (m,) [s], read-only: finite, > 0 and increasing; ValueError naming waypoint_times_s."""
    try:
        times = np.array(value, dtype=float).reshape(-1) if np.ndim(value) <= 1 else None
    except (TypeError, ValueError):
        times = None
    if times is None:
        raise ValueError(f"waypoint_times_s: expected a list of times [s], got {value!r}")
    if not (np.all(np.isfinite(times)) and np.all(times > 0) and np.all(np.diff(times) > 0)):
        raise ValueError(f"waypoint_times_s: times must be finite, > 0 and increasing (got {times.tolist()})")
    times.flags.writeable = False
    return times


def _waypoint_poses(value, count: int) -> np.ndarray:
    """Waypoint poses (count, 6) [rad], read-only; ValueError naming waypoints_rad."""
    try:
        poses = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"waypoints_rad: expected {count} poses of {N_JOINTS} angles [rad], got {value!r}") from None
    if poses.size == 0 and count == 0:
        poses = np.zeros((0, N_JOINTS))
    if poses.shape != (count, N_JOINTS) or not np.all(np.isfinite(poses)):
        raise ValueError(f"waypoints_rad: expected {count} finite poses of {N_JOINTS} angles [rad] (one per "
                         f"waypoint time), got shape {poses.shape}")
    poses.flags.writeable = False
    return poses


def _array(value, name: str, length: int, *, scalar_ok: bool = True) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.ndim == 0 and scalar_ok:
        array = np.full(length, float(array))
    if array.shape != (length,):
        raise ValueError(f"{name}: expected {'a scalar or ' if scalar_ok else ''}{length} values, "
                         f"got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name}: values must be finite (got {array.tolist()!r})")
    array = array.copy()
    array.flags.writeable = False
    return array


def finite_number(value, name: str) -> float:
    """float(value), or a ValueError that starts with name (bools, non-numbers, NaN and inf)."""
    if isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name}: expected a number, got {value!r}")
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a number, got {value!r}") from None
    if not math.isfinite(value):
        raise ValueError(f"{name}: must be finite (got {value!r})")
    return value


_ARRAY_FIELDS = {"clearance_mm": N_JOINTS, "impact_direction": 3, "q0": N_JOINTS, "amplitudes_rad": N_JOINTS,
                 "periods_s": N_JOINTS, "phases_rad": N_JOINTS}


@dataclass(frozen=True, eq=False)
class Scenario:
    """One episode of the closed-loop task. Immutable; arrays are read-only.

    Attributes (units):
        name: label (registry name, or a derived one).
        duration_s: episode length T [s].
        control_period_s: controller tick T_s [s]; T must be a whole number of ticks.
        clearance_mm: radial clearance per joint (6,) [mm]; a scalar is broadcast.
        payload_kg: tool payload of the plant [kg].
        nominal_payload_kg: payload the controller's nominal model assumes [kg]
            (default 0: the payload is an unknown the adaptive terms absorb).
        impact_time_s: start of the half-sine tool force pulse [s], in (0, T).
        impact_duration_s: pulse length [s]; the pulse must end by T.
        impact_peak_N: pulse peak [N] (0 disables the impact).
        impact_direction: unit force direction (3,) in base coordinates
            (a nonzero vector is normalised).
        q0: start pose x_d(0) (6,) [rad]; the centre of the motion when φ = 0.
        amplitudes_rad: sinusoid amplitudes A_j (6,) [rad], A_j(1 + |sin φ_j|) ≤ 1.
        periods_s: sinusoid periods P_j (6,) [s].
        phases_rad: sinusoid phases φ_j (6,) [rad].
        ramp_s: ramp-in window T_r [s], 0 < T_r ≤ impact_time_s.
        waypoint_times_s, waypoints_rad: a waypoint motion instead of the sinusoids, (m,) times
            [s], increasing and > 0, and (m, 6) poses [rad]: x_d goes from q0 at t = 0 to each
            pose in turn, resting at each (see `waypoint_state`), and holds the last. Empty (the
            default): the sinusoid motion above.
        friction_scale: multiplies the plant's journal friction coefficients μ_s, μ_d [-]
            (1 = the model defaults, 0 = frictionless contact); the nominal model has no friction.
        seed: seed for the episode's random draws (sensor noise, ...).
        arm_source: where the plant and the nominal model come from (`ArmSource`: a preset or a
            URDF, with overrides); default the `paper` preset.
    """

    name: str = "paper"
    duration_s: float = 5.0
    control_period_s: float = 1e-3
    clearance_mm: np.ndarray = 0.25
    payload_kg: float = 0.0
    nominal_payload_kg: float = 0.0
    impact_time_s: float = 3.0
    impact_duration_s: float = 0.01
    impact_peak_N: float = 200.0
    impact_direction: np.ndarray = DEFAULT_IMPACT_DIRECTION
    q0: np.ndarray = DEFAULT_Q0
    amplitudes_rad: np.ndarray = DEFAULT_AMPLITUDES
    periods_s: np.ndarray = DEFAULT_PERIODS
    phases_rad: np.ndarray = DEFAULT_PHASES
    ramp_s: float = 0.5
    friction_scale: float = 1.0
    seed: int = 0
    arm_source: ArmSource = PAPER_ARM
    waypoint_times_s: np.ndarray = ()
    waypoints_rad: np.ndarray = ()

    def __post_init__(self):
        def put(name, value):
            object.__setattr__(self, name, value)

        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"name: expected a nonempty string, got {self.name!r}")
        for name, length in _ARRAY_FIELDS.items():
            put(name, _array(getattr(self, name), name, length, scalar_ok=(length == N_JOINTS)))
        for name in ("duration_s", "control_period_s", "payload_kg", "nominal_payload_kg", "impact_time_s",
                     "impact_duration_s", "impact_peak_N", "ramp_s", "friction_scale"):
            put(name, finite_number(getattr(self, name), name))
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise ValueError(f"seed: expected a nonnegative integer, got {self.seed!r}")
        put("seed", int(self.seed))
        put("waypoint_times_s", _waypoint_times(self.waypoint_times_s))
        put("waypoints_rad", _waypoint_poses(self.waypoints_rad, self.waypoint_times_s.shape[0]))
        if not isinstance(self.arm_source, ArmSource):
            raise ValueError(f"arm_source: expected an ArmSource, got {type(self.arm_source).__name__}")

        if not self.duration_s > 0:
            raise ValueError(f"duration_s: must be > 0 (got {self.duration_s})")
        if not self.control_period_s > 0:
            raise ValueError(f"control_period_s: must be > 0 (got {self.control_period_s})")
        ticks = self.duration_s / self.control_period_s
        if abs(ticks - round(ticks)) > 1e-6 * max(1.0, ticks) or round(ticks) < 1:
            raise ValueError(f"control_period_s: duration_s ({self.duration_s}) must be a whole number "
                             f"of control periods ({self.control_period_s})")
        if np.any(self.clearance_mm < 0):
            j = int(np.argmax(self.clearance_mm < 0))
            raise ValueError(f"clearance_mm: must be >= 0 (joint {j + 1}: {self.clearance_mm[j]})")
        for name in ("payload_kg", "nominal_payload_kg", "impact_peak_N", "friction_scale"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name}: must be >= 0 (got {getattr(self, name)})")
        if not 0 < self.impact_time_s < self.duration_s:
            raise ValueError(f"impact_time_s: must lie in (0, duration_s = {self.duration_s}) "
                             f"(got {self.impact_time_s})")
        if not self.impact_duration_s > 0:
            raise ValueError(f"impact_duration_s: must be > 0 (got {self.impact_duration_s})")
        if self.impact_time_s + self.impact_duration_s > self.duration_s + 1e-12:
            raise ValueError(f"impact_duration_s: the pulse [{self.impact_time_s}, "
                             f"{self.impact_time_s + self.impact_duration_s}] s must end by duration_s "
                             f"= {self.duration_s}")
        norm = float(np.linalg.norm(self.impact_direction))
        if not norm > 1e-12:
            raise ValueError("impact_direction: must be a nonzero vector")
        put("impact_direction", _array(self.impact_direction / norm, "impact_direction", 3, scalar_ok=False))
        if np.any(self.amplitudes_rad < 0):
            raise ValueError(f"amplitudes_rad: must be >= 0 (got {self.amplitudes_rad.tolist()})")
        reach = self.amplitudes_rad * (1.0 + np.abs(np.sin(self.phases_rad)))
        if np.any(reach > 1.0 + 1e-12):
            raise ValueError(f"amplitudes_rad: the motion A(1 + |sin φ|) must stay within 1 rad of q0 "
                             f"(got {reach.round(4).tolist()})")
        if not np.all(self.periods_s > 0):
            raise ValueError(f"periods_s: must be > 0 (got {self.periods_s.tolist()})")
        if not 0 < self.ramp_s <= self.impact_time_s:
            raise ValueError(f"ramp_s: must lie in (0, impact_time_s = {self.impact_time_s}] (got {self.ramp_s})")

    # ------------------------------------------------------------ identity
    def _key(self):
        # every field is immutable (a frozen dataclass of read-only arrays), so the key is built once
        key = self.__dict__.get("_identity")
        if key is None:
            key = _values_key(self, [f.name for f in dataclasses.fields(self)])
            object.__setattr__(self, "_identity", key)
        return key

    def __getstate__(self):
        # the kept key is a cache of the fields: a pickle (a worker's copy) carries the fields only
        return {name: value for name, value in self.__dict__.items() if name != "_identity"}

    def __eq__(self, other):
        if not isinstance(other, Scenario):
            return NotImplemented
        return self._key() == other._key()

    def __hash__(self):
        return hash(self._key())

    def __repr__(self):
        parts = []
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            parts.append(f"{f.name}={value.tolist() if isinstance(value, np.ndarray) else value!r}")
        return f"Scenario({', '.join(parts)})"

    # -------------------------------------------------------------- derived
    @property
    def n_ticks(self) -> int:
        """Number of control periods in the episode (samples are k = 0..n_ticks)."""
        return int(round(self.duration_s / self.control_period_s))

    @property
    def clearance_m(self) -> np.ndarray:
        return self.clearance_mm * 1e-3

    def replace(self, **changes) -> "Scenario":
        """A validated copy with some fields changed (ValueError on unknown fields)."""
        names = {f.name for f in dataclasses.fields(self)}
        unknown = sorted(set(changes) - names)
        if unknown:
            raise ValueError(f"unknown Scenario fields: {unknown}; valid: {sorted(names)}")
        return dataclasses.replace(self, **changes)

    def arm(self, **overrides):
        """The plant: the arm of `arm_source` (default the paper preset) with this scenario's
        clearances and payload.

        overrides: any further ArmModel field or damping_ratio.
        """
        for name in ("clearance_mm", "payload_kg"):
            if name in overrides:
                raise ValueError(f"{name}: set it on the Scenario, not as an arm override")
        arm = self.arm_source.build(self.clearance_mm, self.payload_kg, **overrides)
        if self.friction_scale != 1.0:
            arm = arm.replace(mu_static=arm.mu_static * self.friction_scale,
                              mu_dynamic=arm.mu_dynamic * self.friction_scale)
        return arm

    def nominal_arm(self, **overrides):
        """The controller's nominal model: the same links (masses, COMs, inertias),
        rigid and clearance-free (c = 0 in every joint), carrying
        nominal_payload_kg, not the plant's payload."""
        for name in ("clearance_mm", "payload_kg"):
            if name in overrides:
                raise ValueError(f"{name}: the nominal model is clearance-free and carries nominal_payload_kg")
        return self.arm_source.build(0.0, self.nominal_payload_kg, **overrides)

    def impact(self):
        """(t_start [s], duration [s], peak [N], direction (3,)) as `make_arm_system` takes it,
        or None when impact_peak_N is 0."""
        if self.impact_peak_N == 0.0:
            return None
        return (self.impact_time_s, self.impact_duration_s, self.impact_peak_N, self.impact_direction.copy())

    def impact_force(self, t) -> np.ndarray:
        """Tool force [N] (…, 3) in base coordinates at times t [s]: peak·sin(π(t − t_imp)/Δ) on the pulse."""
        t = np.asarray(t, dtype=float)
        phase = (t - self.impact_time_s) / self.impact_duration_s
        on = (phase >= 0.0) & (phase <= 1.0)
        magnitude = np.where(on, self.impact_peak_N * np.sin(np.pi * np.clip(phase, 0.0, 1.0)), 0.0)
        return magnitude[..., None] * self.impact_direction

    def rng(self) -> np.random.Generator:
        """A fresh numpy Generator seeded with this scenario's seed."""
        return np.random.default_rng(self.seed)


# --------------------------------------------------------------- trajectory
def _ramp(t, ramp_s):
    """The phase ramp: S(t) = ∫₀ᵗ s, s = smootherstep(t/T_r), and s, ṡ, s̈ (arrays like t).

    s = 35τ⁴ − 84τ⁵ + 70τ⁶ − 20τ⁷ on τ = t/T_r ∈ [0, 1], 1 after; S = t − T_r/2 after the ramp.
    """
    t = np.asarray(t, dtype=float)
    tau = np.clip(t / ramp_s, 0.0, 1.0)
    inside = (t > 0.0) & (t < ramp_s)
    big_s = np.where(t < ramp_s, ramp_s * tau ** 5 * (7.0 - 14.0 * tau + 10.0 * tau ** 2 - 2.5 * tau ** 3),
                     t - 0.5 * ramp_s)
    s = tau ** 4 * (35.0 - 84.0 * tau + 70.0 * tau ** 2 - 20.0 * tau ** 3)
    s1 = np.where(inside, 140.0 * tau ** 3 * (1.0 - tau) ** 3 / ramp_s, 0.0)
    s2 = np.where(inside, 420.0 * tau ** 2 * (1.0 - tau) ** 2 * (1.0 - 2.0 * tau) / ramp_s ** 2, 0.0)
    return big_s, s, s1, s2


def desired_state(scenario: Scenario, t):
    """x_d and its first three derivatives at times t [s] (any shape): four arrays (…, 6).

    x_d,j = q0_j + A_j [sin(ω_j S(t) + φ_j) − sin φ_j], ω_j = 2π/P_j; see the module docstring.
    A scenario with waypoints follows them instead (`waypoint_state`).
    """
    t = np.asarray(t, dtype=float)
    if scenario.waypoint_times_s.size:
        return waypoint_state(scenario, t)
    big_s, s, s1, s2 = (v[..., None] for v in _ramp(t, scenario.ramp_s))
    amp = scenario.amplitudes_rad
    omega = 2.0 * np.pi / scenario.periods_s
    theta = omega * big_s + scenario.phases_rad          # phase θ_j(t), θ̇ = ω s
    rate, rate1, rate2 = omega * s, omega * s1, omega * s2  # θ̇, θ̈, θ⃛
    sin, cos = np.sin(theta), np.cos(theta)
    x = scenario.q0 + amp * (sin - np.sin(scenario.phases_rad))
    v = amp * cos * rate
    a = amp * (cos * rate1 - sin * rate ** 2)
    j = amp * (cos * (rate2 - rate ** 3) - 3.0 * sin * rate * rate1)
    return x, v, a, j


def waypoint_state(scenario: Scenario, t):
    """x_d and its first three derivatives along the scenario's waypoints at times t [s]: four arrays (…, 6).

    From q0 at t = 0 to pose w_k at t_k, one segment at a time: on [t_{k-1}, t_k] (Δ = t_k − t_{k−1}),
    x_d = w_{k−1} + (w_k − w_{k−1}) s(τ), τ = (t − t_{k−1})/Δ, with the smootherstep
    s = 35τ⁴ − 84τ⁵ + 70τ⁶ − 20τ⁷, whose first three derivatives vanish at both ends: the arm
    rests at each waypoint and x_d is C³ (the start is seated, as with the sinusoids). After the
    last time it holds the last pose.
    """
    times = np.concatenate([[0.0], scenario.waypoint_times_s])
    poses = np.vstack([scenario.q0, scenario.waypoints_rad])
    t = np.asarray(t, dtype=float)
    k = np.clip(np.searchsorted(times, t, side="right") - 1, 0, times.size - 2)
    span = times[k + 1] - times[k]
    tau = np.clip((t - times[k]) / span, 0.0, 1.0)
    inside = ((t > times[k]) & (t < times[k + 1]))[..., None]
    s = tau ** 4 * (35.0 - 84.0 * tau + 70.0 * tau ** 2 - 20.0 * tau ** 3)
    s1 = 140.0 * tau ** 3 * (1.0 - tau) ** 3 / span
    s2 = 420.0 * tau ** 2 * (1.0 - tau) ** 2 * (1.0 - 2.0 * tau) / span ** 2
    s3 = 840.0 * tau * (1.0 - tau) * (1.0 - 5.0 * tau + 5.0 * tau ** 2) / span ** 3
    step = poses[k + 1] - poses[k]
    x = poses[k] + step * s[..., None]
    return (x, *(np.where(inside, step * d[..., None], 0.0) for d in (s1, s2, s3)))


@dataclass(frozen=True)
class Reference:
    """The reference sampled at every control tick t_k = k·T_s, k = 0..n_ticks.

    t (n+1,) [s]; x_d, xd_dot, xd_ddot, xd_dddot (n+1, 6) [rad, rad/s, rad/s², rad/s³];
    tau_pre (n+1, 6) [N·m]: nominal rigid clearance-free inverse dynamics along x_d.
    Arrays are read-only. `xd` is an alias of `x_d`.
    """

    t: np.ndarray
    x_d: np.ndarray
    xd_dot: np.ndarray
    xd_ddot: np.ndarray
    xd_dddot: np.ndarray
    tau_pre: np.ndarray

    @property
    def xd(self) -> np.ndarray:
        return self.x_d

    @property
    def n_ticks(self) -> int:
        return self.t.shape[0] - 1


def inverse_dynamics(arm, q, qd, qdd) -> np.ndarray:
    """Rigid ideal-joint inverse dynamics M(q)q̈ + C(q,q̇)q̇ + g(q) row by row, (n, 6) [N·m]."""
    from ..dynamics.build import build_chain
    from ..dynamics.chain import rnea

    chain = build_chain(arm, ideal=True).chain
    q, qd, qdd = (np.ascontiguousarray(np.atleast_2d(a), dtype=float) for a in (q, qd, qdd))
    gravity = np.ascontiguousarray(arm.gravity, dtype=float)
    out = np.empty_like(q)
    for k in range(q.shape[0]):
        out[k] = rnea(chain, q[k], qd[k], qdd[k], gravity, -1, _ZERO3, _ZERO3)
    return out


#: The Scenario fields the reference depends on (scenario draws that differ only in the
#: impact, clearances or friction share one cached reference).
_REFERENCE_FIELDS = ("duration_s", "control_period_s", "q0", "amplitudes_rad", "periods_s", "phases_rad",
                     "ramp_s", "nominal_payload_kg", "arm_source", "waypoint_times_s", "waypoints_rad")


REFERENCE_CACHE_SIZE = 32
_REFERENCES = LRUCache(REFERENCE_CACHE_SIZE)


def reference(scenario: Scenario) -> Reference:
    """Sample x_d, its derivatives and τ_pre at every control tick (cached per trajectory)."""
    key = _values_key(scenario, _REFERENCE_FIELDS)
    return _REFERENCES.get_or_build(key, lambda: _sample_reference(scenario))


def _values_key(scenario: Scenario, names) -> tuple:
    """The values of the fields ``names`` as one hashable tuple, an array by its bytes."""
    values = (getattr(scenario, name) for name in names)
    return tuple(value.tobytes() if isinstance(value, np.ndarray) else value for value in values)


def _sample_reference(scenario: Scenario) -> Reference:
    t = np.arange(scenario.n_ticks + 1) * scenario.control_period_s
    x, v, a, j = desired_state(scenario, t)
    tau = inverse_dynamics(scenario.nominal_arm(), x, v, a)
    arrays = [t, x, v, a, j, tau]
    for array in arrays:
        array.flags.writeable = False
    return Reference(*arrays)


# -------------------------------------------------------- load reversals
def journal_loads(scenario: Scenario, ref: Reference | None = None) -> np.ndarray:
    """In-plane bearing load (n+1, 6, 2) [N] along x_d on the nominal model.

    The force each bearing must supply to its journal, in the bearing frame
    (u, w) of `clearance_plane`, from the inverse dynamics of the chain with
    eccentricity coordinates held at zero. Its direction is where the journal
    is pressed; when it swings round, the journal crosses its clearance.
    """
    from ..dynamics.build import build_chain
    from ..dynamics.chain import rnea

    ref = reference(scenario) if ref is None else ref
    arm = scenario.nominal_arm().with_clearance(np.full(N_JOINTS, 1e-4))  # geometry only; e = 0
    layout = build_chain(arm)
    n_link = layout.chain.parent.shape[0]
    rev = layout.rev_index
    q, qd, qdd = np.zeros(n_link), np.zeros(n_link), np.zeros(n_link)
    out = np.empty((ref.t.shape[0], N_JOINTS, 2))
    for k in range(ref.t.shape[0]):
        q[rev], qd[rev], qdd[rev] = ref.x_d[k], ref.xd_dot[k], ref.xd_ddot[k]
        load = rnea(layout.chain, q, qd, qdd, arm.gravity, -1, _ZERO3, _ZERO3)
        out[k] = load[layout.ecc_index]
    return out


def sign_changes(t, signal, after: float = 0.0, hysteresis: float = 0.0) -> np.ndarray:
    """Times [s] where `signal` changes sign for t ≥ after, ignoring excursions inside ±hysteresis."""
    t = np.asarray(t, dtype=float)
    signal = np.asarray(signal, dtype=float)
    mask = t >= after
    t, signal = t[mask], signal[mask]
    times, state = [], 0
    for k in range(signal.shape[0]):
        value = signal[k]
        new = 1 if value > hysteresis else (-1 if value < -hysteresis else 0)
        if new != 0 and state != 0 and new != state:
            times.append(t[k])
        if new != 0:
            state = new
    return np.array(times)


def reversal_report(scenario: Scenario, ref: Reference | None = None, hysteresis_frac: float = 0.02) -> list[dict]:
    """Per joint: where τ_pre changes sign after the ramp-in, and how far its journal load turns.

    Each entry: tau_sign_changes (times [s]; excursions within hysteresis_frac
    of the joint's peak |τ_pre| are ignored), tau_range (min, max) [N·m],
    load_turn_deg (span of the in-plane load direction after the ramp-in,
    unwrapped, [deg]; ≥ 180 means the load points the opposite way at some
    time), load_min_N and load_max_N (its magnitude range).
    """
    ref = reference(scenario) if ref is None else ref
    after = scenario.ramp_s
    loads = journal_loads(scenario, ref)
    window = ref.t >= after
    report = []
    for j in range(N_JOINTS):
        tau = ref.tau_pre[:, j]
        peak = float(np.max(np.abs(tau[window])))
        angle = np.unwrap(np.arctan2(loads[window, j, 1], loads[window, j, 0]))
        magnitude = np.hypot(loads[window, j, 0], loads[window, j, 1])
        report.append(dict(
            joint=j + 1,
            tau_sign_changes=sign_changes(ref.t, tau, after, hysteresis_frac * peak),
            tau_range=(float(tau[window].min()), float(tau[window].max())),
            load_turn_deg=float(np.degrees(angle.max() - angle.min())),
            load_min_N=float(magnitude.min()), load_max_N=float(magnitude.max()),
        ))
    return report


# ----------------------------------------------------------------- registry
def sweep_scenario_name(clearance_mm: float) -> str:
    """Name of the clearance-sweep scenario with ``clearance_mm`` [mm] in every joint: 'clearance-0.25'."""
    return f"clearance-{clearance_mm:g}"


def _registry() -> dict[str, tuple[Scenario, str]]:
    """Every built-in scenario with a one-line description, in registry order: the one place a
    scenario is added (fj-bench derives a shared-gains and a per-joint problem from each)."""
    paper = Scenario(name="paper")
    entries = {"paper": (paper, "the paper's task (0.25 mm in every joint, impact at 3 s of 5 s)")}
    for c in SWEEP_CLEARANCES_MM:
        name = sweep_scenario_name(c)
        entries[name] = (paper.replace(name=name, clearance_mm=c),
                         f"the paper's task with {c:g} mm radial clearance in every joint")
    entries["short"] = (paper.replace(name="short", duration_s=1.0, impact_time_s=0.5, ramp_s=0.4),
                        "a short episode of the paper's task (1 s, impact at 0.5 s; tests, smoke runs)")
    return entries


_ENTRIES = _registry()
SCENARIOS: dict[str, Scenario] = {name: scenario for name, (scenario, _) in _ENTRIES.items()}
"""Built-in scenarios: `paper` (c = 0.25 mm in every joint, impact at 3 s of 5 s), the clearance
sweep `clearance-0` (ideal joints), `clearance-0.1`, `clearance-0.25`, `clearance-0.5` (same task),
and `short` (1 s, impact at 0.5 s, ramp 0.4 s) for tests."""
DESCRIPTIONS: dict[str, str] = {name: description for name, (_, description) in _ENTRIES.items()}
"""One line per built-in scenario, by name (`fj-bench list` prints them)."""


def make_scenario(name: str = "paper", **overrides) -> Scenario:
    """A registered scenario, optionally with fields changed (validated)."""
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; valid names: {', '.join(SCENARIOS)}")
    return SCENARIOS[name].replace(**overrides) if overrides else SCENARIOS[name]


# ------------------------------------------------------------ randomization
#: The keys a randomize dict takes: Scenario fields, and `clearance_scale` [-], one factor on every
#: joint's clearance (the scenario's own, jittered by its set), so that a draw keeps the shape of a
#: scenario given one clearance for all joints. New keys go last: the draws of the others keep their bits.
RANDOMIZABLE = ("clearance_mm", "payload_kg", "impact_peak_N", "impact_time_s", "impact_duration_s",
                "friction_scale", "clearance_scale")


def randomized(scenario: Scenario, rng: np.random.Generator, ranges: dict) -> Scenario:
    """A copy with some fields drawn uniformly from [lo, hi] using `rng`.

    ranges: {field: (lo, hi)} for fields in RANDOMIZABLE. clearance_mm draws
    each joint independently; its lo and hi may be scalars or 6 values.
    clearance_scale draws one factor that multiplies every joint's clearance
    (not with clearance_mm: ValueError naming both). Draws
    happen in the fixed order of RANDOMIZABLE (not the dict's order), then a
    new seed is drawn, so the result depends only on the generator's state
    and the ranges. Unknown keys, nonfinite bounds or lo > hi raise
    ValueError naming the key.
    """
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng: expected a numpy.random.Generator, got {type(rng).__name__}")
    unknown = [key for key in ranges if key not in RANDOMIZABLE]
    if unknown:
        raise ValueError(f"unknown randomization key {unknown[0]!r}; valid keys: {', '.join(RANDOMIZABLE)}")
    if "clearance_mm" in ranges and "clearance_scale" in ranges:
        raise ValueError("clearance_mm and clearance_scale: randomize one of them, not both")
    changes = {}
    for key in RANDOMIZABLE:
        if key not in ranges:
            continue
        try:
            lo, hi = ranges[key]
        except (TypeError, ValueError):
            raise ValueError(f"{key}: expected a (lo, hi) pair, got {ranges[key]!r}") from None
        size = N_JOINTS if key == "clearance_mm" else None
        shape = (N_JOINTS,) if size else ()
        try:
            lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
            lo, hi = np.broadcast_to(lo, shape), np.broadcast_to(hi, shape)
        except (TypeError, ValueError):
            raise ValueError(f"{key}: bounds must be numbers: scalars{' or 6 values' if size else ''} "
                             f"(got {ranges[key]!r})") from None
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            raise ValueError(f"{key}: bounds must be finite (got {ranges[key]!r})")
        if np.any(lo > hi):
            raise ValueError(f"{key}: need lo <= hi (got {ranges[key]!r})")
        value = rng.uniform(lo, hi, size=size)
        if key == "clearance_scale":
            changes["clearance_mm"] = scenario.clearance_mm * float(value)
        else:
            changes[key] = value if size else float(value)
    changes["seed"] = int(rng.integers(0, 2 ** 31 - 1))
    name = scenario.name if scenario.name.endswith("~random") else f"{scenario.name}~random"
    return scenario.replace(name=name, **changes)


__all__ = ["Scenario", "Reference", "SCENARIOS", "DESCRIPTIONS", "SWEEP_CLEARANCES_MM", "RANDOMIZABLE",
           "make_scenario", "sweep_scenario_name",
           "reference", "desired_state", "inverse_dynamics", "journal_loads", "sign_changes", "reversal_report",
           "randomized"]
