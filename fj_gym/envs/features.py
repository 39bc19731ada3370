"""Observation vectors and the scheduling-mode segment cost of `FlexJointClearance-v0`.

Every entry has finite bounds and is clipped into them, so observations are
never NaN or inf (a diverged run reports its flag and the bound values).
"""
from __future__ import annotations

import numpy as np

from ..constants import N_JOINTS
from ..task.metrics import EpisodeMetrics
from .options import LIMITS

# (name, low, high) of the scenario descriptor, in observation order.
DESCRIPTOR = (
    *((f"clearance_mm[{j + 1}]", *LIMITS["clearance_mm"]) for j in range(N_JOINTS)),
    ("payload_kg", *LIMITS["payload_kg"]),
    ("impact_time_fraction", 0.0, 1.0),
    ("impact_peak_kN", LIMITS["impact_peak_N"][0] / 1e3, LIMITS["impact_peak_N"][1] / 1e3),
    ("friction_scale", *LIMITS["friction_scale"]),
)

LOG_RIPPLE = (-6.0, 4.0)      # log10 A_j [N·m]
LOG_TRACKING = (-9.0, 1.0)    # log10 RMS(q − x_d) [rad]
RATIO = (0.0, 100.0)          # segment statistics relative to the no-PID run

TUNING_RESPONSE = (
    *((f"log10_ripple_Nm[{j + 1}]", *LOG_RIPPLE) for j in range(N_JOINTS)),
    *((f"settling_fraction[{j + 1}]", 0.0, 1.0) for j in range(N_JOINTS)),
    *((f"log10_tracking_rms_rad[{j + 1}]", *LOG_TRACKING) for j in range(N_JOINTS)),
    ("diverged", 0.0, 1.0),
)

SEGMENT_STATS = (
    *((f"segment_rms_ratio[{j + 1}]", *RATIO) for j in range(N_JOINTS)),
    *((f"segment_peak_ratio[{j + 1}]", *RATIO) for j in range(N_JOINTS)),
    *((f"log10_segment_tracking_rms_rad[{j + 1}]", *LOG_TRACKING) for j in range(N_JOINTS)),
)


def scheduling_layout(gain_dim: int) -> tuple:
    return (*DESCRIPTOR, *SEGMENT_STATS, *((f"gain_normalized[{k}]", -1.0, 1.0) for k in range(gain_dim)),
            ("time_fraction", 0.0, 1.0))


def tuning_layout() -> tuple:
    return (*DESCRIPTOR, *TUNING_RESPONSE)


def bounds(layout) -> tuple[np.ndarray, np.ndarray]:
    low = np.array([entry[1] for entry in layout], dtype=np.float32)
    high = np.array([entry[2] for entry in layout], dtype=np.float32)
    return low, high


def descriptor(scenario) -> np.ndarray:
    return np.concatenate([scenario.clearance_mm, [scenario.payload_kg, scenario.impact_time_s / scenario.duration_s,
                                                   scenario.impact_peak_N / 1e3, scenario.friction_scale]])


def _log10(values, limits) -> np.ndarray:
    values = np.asarray(values, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        logged = np.log10(values)
    logged = np.where(np.isnan(values), limits[1], logged)  # not computable (diverged): worst bound
    return np.clip(logged, *limits)


def response(metrics: EpisodeMetrics | None, window_s: float, ripple=None, settling=None, tracking=None,
             diverged=False) -> np.ndarray:
    """Tuning-mode response features, from metrics or from raw (ripple, settling, tracking) arrays."""
    if metrics is not None:
        ripple, settling, tracking = metrics.ripple_Nm, metrics.settling_s, metrics.tracking_rms_rad
        diverged = metrics.diverged
    settling = np.asarray(settling, dtype=float) / window_s
    settling = np.where(np.isnan(settling), 1.0, settling)
    return np.concatenate([_log10(ripple, LOG_RIPPLE), np.clip(settling, 0.0, 1.0), _log10(tracking, LOG_TRACKING),
                           [1.0 if diverged else 0.0]])


def segment_statistics(error, tracking_error, rms_baseline, ripple_baseline):
    """(RMS ratio (6,), peak ratio (6,), log10 tracking RMS (6,), RMS e_τ (6,) [N·m]) of one segment.

    error: e_τ rows of the segment (k, 6) [N·m]; tracking_error: q − x_d rows (k, 6) [rad].
    """
    if error.shape[0] == 0:
        zeros = np.zeros(N_JOINTS)
        return zeros, zeros, np.full(N_JOINTS, LOG_TRACKING[0]), zeros
    with np.errstate(all="ignore"):
        rms = np.sqrt(np.mean(error ** 2, axis=0))
        peak = np.max(np.abs(error), axis=0)
        rms_ratio = rms / np.maximum(rms_baseline, 1e-12)
        peak_ratio = peak / np.maximum(2.0 * ripple_baseline, 1e-12)  # A⁰ is half the peak-to-peak
        track = np.sqrt(np.mean(tracking_error ** 2, axis=0))
    clean = lambda a: np.clip(np.where(np.isfinite(a), a, RATIO[1]), *RATIO)  # noqa: E731
    return clean(rms_ratio), clean(peak_ratio), _log10(np.where(np.isfinite(track), track, np.nan), LOG_TRACKING), rms


def segment_stats(rms_ratio, peak_ratio, log_tracking) -> np.ndarray:
    """The SEGMENT_STATS block of a scheduling observation (3 N_JOINTS,), in its order."""
    return np.concatenate([rms_ratio, peak_ratio, log_tracking])


def stats_before_any_segment() -> np.ndarray:
    """SEGMENT_STATS at reset: an empty segment's (ratios 0, tracking at its lower bound)."""
    empty = np.zeros((0, N_JOINTS))
    rms_ratio, peak_ratio, log_tracking, _ = segment_statistics(empty, empty, None, None)
    return segment_stats(rms_ratio, peak_ratio, log_tracking)


def segment_cost(rms, rms_baseline, segment_s: float, duration_s: float, weights) -> float:
    """c_k = (w_A / W) (T_seg / T) mean_j RMS_k(e_τ,j) / RMS⁰_j: J's ripple term spread over the segments.

    W = w_A + w_T + w_Q (`weights`, a CostWeights). Summed over an episode of the no-PID run it
    is at most w_A / W (Cauchy–Schwarz), the ripple share of the untuned J = 1."""
    share = weights.w_ripple / (weights.w_ripple + weights.w_settling + weights.w_tracking)
    with np.errstate(all="ignore"):
        value = float(share * segment_s / duration_s * np.mean(rms / np.maximum(rms_baseline, 1e-12)))
    return value if np.isfinite(value) else float("inf")
