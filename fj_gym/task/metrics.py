"""Scoring metrics of a closed-loop episode and the scalar cost J (SPEC §4).

Everything here is plain NumPy and works on logged signals sampled at the
control ticks: ``t`` is a 1-D array of ``k`` non-decreasing sample times [s]
and per-joint signals are ``(k, n)`` arrays (``n = 6`` for the arm). Averages
(RMS) are plain sample means, so the samples are assumed uniformly spaced, as
the closed loop logs them once per control period.

Torque error and evaluation window
----------------------------------
Per joint j the torque error is ``e_τ,j(t) = τ_s,j − τ_pre,j`` [N·m]. The
evaluation window is every sample with ``t ≥ t_impact`` up to the last sample
``T = t[-1]``. A sample that lies within ``1e-9·max(1, |t_impact|)`` s before
``t_impact`` counts as inside, so that a grid time such as ``2.9999999999996``
is not lost to rounding.

Torque ripple
-------------
``A_j = ½ (max e_τ,j − min e_τ,j)`` over the window, in N·m, with the RMS of
``e_τ,j`` (not mean-removed) over the same window. Tables that follow the
paper show N·mm: multiply by 1e3 (:attr:`EpisodeMetrics.ripple_Nmm`).

Settling time (the cost's definition: vibration envelope)
-------------------------------------------------------
A band on |e_τ,j| itself never settles on this arm: clearance chatter goes on
at every load reversal after the impact. The cost therefore measures the
*vibration* against what it was before the impact
(:func:`envelope_settling_time`):

1. ``v_j`` = ``e_τ,j`` high-passed above :data:`VIBRATION_CUTOFF_HZ` (5 Hz;
   2nd-order Butterworth, causal), which removes the slow tracking part of
   the error (the motion's own frequencies are below 1.3 Hz);
2. the envelope ``E_j(t)`` = RMS of ``v_j`` over the trailing
   :data:`ENVELOPE_WINDOW_S` (50 ms);
3. the quiet level ``L_j`` = RMS of ``v_j`` over the pre-impact reference
   window ``[t_quiet, t_impact)`` (the scenario passes its ramp end, so the
   level includes the chatter of the load reversals before the impact);
4. ``T_s,j`` = the time after ``t_impact`` that ``E_j`` spends above
   ``m · L_j``, ``m`` = :data:`SETTLING_ENVELOPE_MULTIPLE` (2). For a vibration
   that decays once this is the classical settling time; a later, separate
   burst of chatter adds its own duration only, instead of moving the settling
   time to its end (a last-crossing definition on this arm jumps by up to a
   second with any gain change: that is most of the per-draw noise it
   measured). A joint still above the threshold at the end is flagged never
   settled.

The older band definition (:func:`settling_time`: |e_τ| within 5% of its
post-impact peak) stays available as a metric.

Cost
----
::

    J = [ w_A · mean_j A_j/A⁰_j  +  w_T · mean_j T_s,j / mean_j T⁰_s,j
          + w_q · mean_j Q_j/Q⁰_j ] / (w_A + w_T + w_q)
        + barrier_penalty · barrier_violations
        + never_settled_penalty · (number of never-settled joints)

``Q_j`` is the RMS of ``q_j − x_d,j`` over the evaluation window
``[t_impact, T]``. ``A⁰_j``, ``T⁰_s,j`` and ``Q⁰_j`` come from the same scenario
run without PID, so with any weights **J = 1 means "no better than untuned"**
and J = 0.8 means 20% better on the weighted mix. The tracking term keeps a
gain vector from buying torque smoothness with position error: the torque loop
can make the spring torque follow τ_pre while the link drifts from x_d. It
averages the joints (the worst joint's ratio is twice as noisy across scenario
draws and the gains are shared); ``tracking_window_rms_rad`` reports each
joint. Lower is better. Defaults: w_A = w_T = w_q = 1.

Guards, all documented constants:

* ``A⁰_j`` is floored at ``max(A⁰_j, RIPPLE_BASELINE_REL_FLOOR · max_j A⁰_j,
  RIPPLE_BASELINE_ABS_FLOOR_NM)``, and ``Q⁰_j`` likewise with the tracking
  floors, so a joint without baseline ripple gives a large finite ratio,
  never inf/NaN.
* ``mean_j T⁰_s,j`` is floored at :data:`SETTLING_BASELINE_FLOOR_FRACTION` of
  the post-impact window (5%), so an untuned run that settles at once does not
  turn a few milliseconds into a huge ratio.
* Bounded cost (:data:`COST_CAP` = J_CAP = 3, the ``cost_cap`` weight). A run that finished
  costs its J up to J_CAP and J_CAP + ¼ (1 − J_CAP / J) beyond (:func:`saturated_cost`,
  :data:`SATURATION_SPAN`), so worse runs still rank worse (a search that starts among them
  keeps a slope: the median training J of uniform random gains is far above 3) while
  staying below J_CAP + ¼: "three times worse than untuned" is already a run no tuner keeps,
  and the cap bounds what one held-out draw can do to a mean of K draws (at most
  (J_CAP + 1 − J_other)/K; 3/128 ≈ 0.023 against a draw at the untuned J = 1, below the
  seed-to-seed IQR of a tuner's validated J, 0.05–0.2 on the paper plan, docs/findings.md),
  while the cost stays graded where tuners are compared (the paper plan's median validated
  incumbents lie between 0.96 and 1.15); beyond three times untuned a run is a failure
  whatever its exact J.
* A diverged run (``diverged=True``, or any NaN/inf in the ripple, settling or tracking of
  the run) costs :func:`diverged_cost`: ``J_CAP + 1 − DIVERGED_SURVIVAL_CREDIT · s`` with
  ``s = clip(t_diverged / T, 0, 1)`` the fraction of the episode it survived (0 when the
  time is unknown), so it lies in ``[J_CAP + ½, J_CAP + 1]``: strictly behind every run
  that finished (the ½ keeps a run that diverged at the last tick behind one at the cap),
  graded by the time survived (a later divergence costs less), and bounded. Why a run
  diverged stays in ``diverged_reason`` (an integrator failure is named as such, never as
  the controller's divergence).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from .scenario import finite_number

__all__ = [
    "SETTLING_RELATIVE_BAND",
    "SETTLING_ABSOLUTE_FLOOR_NM",
    "SETTLING_HOLD_S",
    "COST_CAP",
    "SATURATION_SPAN",
    "saturated_cost",
    "is_divergence_cost",
    "DIVERGED_SURVIVAL_CREDIT",
    "diverged_cost",
    "RIPPLE_BASELINE_REL_FLOOR",
    "RIPPLE_BASELINE_ABS_FLOOR_NM",
    "SETTLING_BASELINE_FLOOR_S",
    "SETTLING_BASELINE_FLOOR_FRACTION",
    "SETTLING_ENVELOPE_MULTIPLE",
    "VIBRATION_CUTOFF_HZ",
    "ENVELOPE_WINDOW_S",
    "TRACKING_BASELINE_ABS_FLOOR_RAD",
    "UNTUNED_COST_DEFAULT",
    "vibration_envelope",
    "envelope_settling_time",
    "torque_ripple",
    "settling_time",
    "tracking_errors",
    "tool_deviation_mm",
    "electrical_energy",
    "CostWeights",
    "episode_cost",
    "EpisodeMetrics",
]

#: Settling band as a fraction of the post-impact peak |e_τ| (SPEC §4: 5 %).
SETTLING_RELATIVE_BAND = 0.05
#: Default absolute floor of the settling band [N·m] (= 1 N·mm).
SETTLING_ABSOLUTE_FLOOR_NM = 1e-3
#: Shortest final in-band run that counts as settled [s] (50 control ticks of 1 ms).
SETTLING_HOLD_S = 0.05
#: J_CAP, the largest cost of a run that finished [-]: three times worse than untuned (see Cost).
COST_CAP = 3.0
#: A diverged run costs J_CAP + 1 − this × the fraction of the episode it survived [-].
DIVERGED_SURVIVAL_CREDIT = 0.5
#: A finished run worse than J_CAP costs J_CAP + this × (1 − J_CAP / J) [-]: still ranked, below
#: J_CAP + this (reached only in rounding), so below every diverged run (≥ J_CAP + 1 − DIVERGED_SURVIVAL_CREDIT).
SATURATION_SPAN = 0.25
#: Relative floor of a per-joint baseline ripple A⁰_j, times max_j A⁰_j.
RIPPLE_BASELINE_REL_FLOOR = 1e-6
#: Absolute floor of a per-joint baseline ripple A⁰_j [N·m].
RIPPLE_BASELINE_ABS_FLOOR_NM = 1e-12
#: Floor of the baseline settling time T⁰ [s] (one 1 ms control period).
SETTLING_BASELINE_FLOOR_S = 1e-3
#: Floor of the baseline mean settling time, as a fraction of the post-impact window [-].
SETTLING_BASELINE_FLOOR_FRACTION = 0.05
#: The vibration has settled when its envelope is back within this multiple of its pre-impact level.
SETTLING_ENVELOPE_MULTIPLE = 2.0
#: High-pass cutoff separating vibration from the tracking part of the torque error [Hz].
VIBRATION_CUTOFF_HZ = 5.0
#: Trailing window of the vibration's RMS envelope [s].
ENVELOPE_WINDOW_S = 0.05
#: Absolute floor of a per-joint baseline tracking RMS Q⁰_j [rad].
TRACKING_BASELINE_ABS_FLOOR_RAD = 1e-9
#: J of the no-PID run against itself (any weights, no penalties).
UNTUNED_COST_DEFAULT = 1.0


# ----------------------------------------------------------------------------
# input handling
# ----------------------------------------------------------------------------
def _signals(error, t) -> tuple[np.ndarray, np.ndarray]:
    """Validate a (k, n) signal and its (k,) time vector."""
    e = np.asarray(error, dtype=float)
    tt = np.asarray(t, dtype=float)
    if e.ndim == 1:
        e = e[:, None]
    if e.ndim != 2:
        raise ValueError(f"error must be (k, n), got shape {e.shape}")
    if tt.ndim != 1 or tt.shape[0] != e.shape[0]:
        raise ValueError(f"t must be (k,) with k = {e.shape[0]}, got shape {tt.shape}")
    if tt.size == 0:
        raise ValueError("empty signal")
    if not np.all(np.isfinite(tt)):
        raise ValueError("t must be finite")
    if tt.size > 1 and np.any(np.diff(tt) < 0):
        raise ValueError("t must be non-decreasing")
    return e, tt


def _window(tt: np.ndarray, t_impact: float) -> np.ndarray:
    """Boolean mask of the evaluation window [t_impact, T] (with a rounding tolerance)."""
    t_impact = float(t_impact)
    if not math.isfinite(t_impact):
        raise ValueError("t_impact must be finite")
    tol = 1e-9 * max(1.0, abs(t_impact))
    mask = tt >= t_impact - tol
    if not mask.any():
        raise ValueError(f"no samples in the evaluation window: t_impact = {t_impact} > T = {tt[-1]}")
    return mask


# ----------------------------------------------------------------------------
# per-signal metrics
# ----------------------------------------------------------------------------
def torque_ripple(error, t, t_impact: float) -> tuple[np.ndarray, np.ndarray]:
    """Half peak-to-peak and RMS of the torque error over [t_impact, T].

    Parameters
    ----------
    error : (k, n) array
        ``e_τ = τ_s − τ_pre`` [N·m] at the sample times ``t``.
    t : (k,) array
        Non-decreasing sample times [s].
    t_impact : float
        Time of the external impact [s]; start of the evaluation window.

    Returns
    -------
    half_peak_to_peak, rms : (n,) arrays [N·m]
        Multiply by 1e3 for N·mm. NaN where the window holds a NaN.
    """
    e, tt = _signals(error, t)
    w = e[_window(tt, t_impact)]
    with np.errstate(invalid="ignore", over="ignore"):  # NaN/inf propagate as NaN/inf
        half_ptp = 0.5 * (w.max(axis=0) - w.min(axis=0))
        rms = np.sqrt(np.mean(w * w, axis=0))
    return half_ptp, rms


def settling_time(error, t, t_impact: float, relative_band: float = SETTLING_RELATIVE_BAND,
                  absolute_floor: float = SETTLING_ABSOLUTE_FLOOR_NM,
                  hold_time: float = SETTLING_HOLD_S,
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Time after ``t_impact`` until |e_τ,j| stays inside its band to the end.

    ``band_j = max(relative_band · max_window |e_j|, absolute_floor)`` [N·m].
    The joint is settled at ``t_s``, the first sample of the final run of
    samples with ``|e_j| ≤ band_j``; the settling time is ``t_s − t_impact``
    (clipped at 0). If all window samples are in band, ``t_s`` is the first of
    them. Otherwise, if the last sample is out of band (a non-finite sample
    is out of band) or ``T − t_s < hold_time``, the joint never settled and
    gets ``T − t_impact`` with ``T = t[-1]``.

    Returns
    -------
    settling : (n,) array [s]
    never_settled : (n,) bool array
    """
    relative_band = float(relative_band)
    absolute_floor = float(absolute_floor)
    if not (math.isfinite(relative_band) and relative_band >= 0):
        raise ValueError(f"relative_band must be finite and >= 0, got {relative_band}")
    if not (math.isfinite(absolute_floor) and absolute_floor >= 0):
        raise ValueError(f"absolute_floor must be finite and >= 0, got {absolute_floor}")
    hold_time = float(hold_time)
    if not (math.isfinite(hold_time) and hold_time >= 0):
        raise ValueError(f"hold_time must be finite and >= 0, got {hold_time}")
    e, tt = _signals(error, t)
    mask = _window(tt, t_impact)
    tw = tt[mask]
    aw = np.abs(e[mask])
    finite = np.isfinite(aw)
    # Peak over finite samples only (no NaN propagation, no warnings); a
    # non-finite sample is out of band by construction.
    peak = np.where(finite, aw, 0.0).max(axis=0)
    band = np.maximum(relative_band * peak, absolute_floor)
    inside = finite & (np.where(finite, aw, np.inf) <= band)
    n = e.shape[1]
    span = tt[-1] - float(t_impact)
    settling = np.empty(n)
    never = np.zeros(n, dtype=bool)
    for j in range(n):
        outside = np.flatnonzero(~inside[:, j])
        if outside.size == 0:
            t_s = tw[0]
        elif outside[-1] == tw.size - 1 or tw[-1] - tw[outside[-1] + 1] < hold_time:
            never[j] = True
            settling[j] = max(span, 0.0)
            continue
        else:
            t_s = tw[outside[-1] + 1]
        settling[j] = max(t_s - float(t_impact), 0.0)
    return settling, never


def vibration_envelope(error, t, cutoff_hz: float = VIBRATION_CUTOFF_HZ,
                       window_s: float = ENVELOPE_WINDOW_S) -> tuple[np.ndarray, np.ndarray]:
    """High-passed torque error and its trailing RMS envelope.

    Parameters
    ----------
    error : (k, n) array
        ``e_τ`` [N·m] on a uniform time grid ``t`` (k,) [s]; non-finite samples are read as 0
        (callers flag them).
    cutoff_hz : float
        High-pass cutoff [Hz], below the Nyquist frequency of the grid.
    window_s : float
        Envelope window [s], at least one sample.

    Returns
    -------
    vibration, envelope : (k, n) arrays [N·m]
        ``vibration`` is ``e_τ`` high-passed (2nd-order Butterworth, causal: a zero-phase filter
        would spread the impact back into the pre-impact level; its delay above 20 Hz is under
        2 ms); ``envelope[i]`` is the RMS of ``vibration`` over the samples in
        ``(t_i − window_s, t_i]``.
    """
    from scipy.signal import butter, sosfilt

    e, tt = _signals(error, t)
    if tt.size < 16:
        raise ValueError(f"vibration_envelope: need at least 16 samples, got {tt.size}")
    dt = float(tt[-1] - tt[0]) / (tt.size - 1)
    cutoff_hz = float(cutoff_hz)
    if not (math.isfinite(cutoff_hz) and 0 < cutoff_hz < 0.5 / dt):
        raise ValueError(f"cutoff_hz must lie in (0, {0.5 / dt:g}) Hz for this sample rate, got {cutoff_hz}")
    window = int(round(float(window_s) / dt))
    if not (math.isfinite(float(window_s)) and window >= 1):
        raise ValueError(f"window_s must cover at least one sample ({dt:g} s), got {window_s}")
    clean = np.where(np.isfinite(e), e, 0.0)
    sos = butter(2, cutoff_hz, btype="highpass", fs=1.0 / dt, output="sos")
    vibration = sosfilt(sos, clean, axis=0)
    power = np.cumsum(np.vstack([np.zeros((1, e.shape[1])), vibration * vibration]), axis=0)
    index = np.arange(1, tt.size + 1)
    start = np.maximum(index - window, 0)
    count = (index - start)[:, None]
    envelope = np.sqrt(np.maximum(power[index] - power[start], 0.0) / count)
    return vibration, envelope


def envelope_settling_time(error, t, t_impact: float, t_quiet: float | None = None,
                           multiple: float = SETTLING_ENVELOPE_MULTIPLE, cutoff_hz: float = VIBRATION_CUTOFF_HZ,
                           window_s: float = ENVELOPE_WINDOW_S) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Time after ``t_impact`` that the vibration envelope spends above ``multiple`` × its quiet level.

    The quiet level ``L_j`` is the RMS of the high-passed error over ``[t_quiet, t_impact)``
    (``t_quiet`` defaults to the first sample). ``T_s,j`` = (number of window samples with
    ``E_j > multiple · L_j``) × the sample period, at most ``T − t_impact``. For a vibration that
    decays once, this is the classical settling time (the last time it leaves the band); a
    later, separate burst (a clearance impact at a load reversal) adds only its own duration
    instead of moving the settling time to the end of the burst. A joint whose envelope is
    above the threshold at the last sample, or with a non-finite error sample in the window,
    is flagged never settled (the latter also gets ``T − t_impact``). See the module docstring.

    Returns
    -------
    settling : (n,) array [s]
    never_settled : (n,) bool array
    quiet_level : (n,) array [N·m]
    """
    multiple = float(multiple)
    if not (math.isfinite(multiple) and multiple > 0):
        raise ValueError(f"multiple must be finite and > 0, got {multiple}")
    e, tt = _signals(error, t)
    mask = _window(tt, t_impact)
    t_quiet = float(tt[0]) if t_quiet is None else float(t_quiet)
    quiet = (tt >= t_quiet) & ~mask
    if not quiet.any():
        raise ValueError(f"no samples in the quiet window [t_quiet = {t_quiet}, t_impact = {t_impact})")
    vibration, envelope = vibration_envelope(e, tt, cutoff_hz, window_s)
    level = np.sqrt(np.mean(vibration[quiet] ** 2, axis=0))
    above = envelope[mask] > multiple * level
    finite = np.all(np.isfinite(e[mask]), axis=0)
    span = max(float(tt[-1]) - float(t_impact), 0.0)
    period = float(tt[-1] - tt[0]) / (tt.size - 1)
    settling = np.where(finite, np.minimum(above.sum(axis=0) * period, span), span)
    never = ~finite | above[-1]
    return settling, never, level


def tracking_errors(q, x_d) -> dict[str, np.ndarray]:
    """Max |q − x_d| and RMS of q − x_d per joint [rad], over all samples.

    Returns ``{"max_rad": (n,), "rms_rad": (n,)}``.
    """
    q = np.asarray(q, dtype=float)
    x_d = np.asarray(x_d, dtype=float)
    if q.shape != x_d.shape:
        raise ValueError(f"q and x_d differ in shape: {q.shape} vs {x_d.shape}")
    if q.ndim == 1:
        q, x_d = q[:, None], x_d[:, None]
    if q.ndim != 2 or q.shape[0] == 0:
        raise ValueError(f"q must be a non-empty (k, n) array, got shape {q.shape}")
    with np.errstate(invalid="ignore", over="ignore"):
        z = q - x_d
        return {"max_rad": np.abs(z).max(axis=0), "rms_rad": np.sqrt(np.mean(z * z, axis=0))}


def tool_deviation_mm(tool, tool_reference) -> tuple[np.ndarray, float]:
    """Tool-point deviation from the clearance-free trajectory.

    Parameters
    ----------
    tool, tool_reference : (k, 3) arrays [m]
        Tool-point positions of the run and of the clearance-free reference.

    Returns
    -------
    deviation_mm : (k, 3) array [mm]
        ``1e3 · (tool − tool_reference)``, for Fig 3/10-style curves.
    max_norm_mm : float
        ``max_k ‖deviation_k‖`` [mm].
    """
    p = np.asarray(tool, dtype=float)
    r = np.asarray(tool_reference, dtype=float)
    if p.shape != r.shape or p.ndim != 2 or p.shape[1] != 3 or p.shape[0] == 0:
        raise ValueError(f"tool and tool_reference must both be (k, 3), got {p.shape} and {r.shape}")
    with np.errstate(invalid="ignore", over="ignore"):
        dev = 1e3 * (p - r)
        return dev, float(np.sqrt(np.sum(dev * dev, axis=1)).max())


def electrical_energy(voltage, current, t) -> float:
    """Electrical energy drawn by the motors, ``∫ Σ_j |U_j i_j| dt`` [J].

    Trapezoidal rule over ``t``; regeneration is counted as drawn energy
    (drives dissipate it), so the result is a non-negative effort measure.
    """
    u, tt = _signals(voltage, t)
    i, _ = _signals(current, t)
    if u.shape != i.shape:
        raise ValueError(f"voltage and current differ in shape: {u.shape} vs {i.shape}")
    if tt.size < 2:
        return 0.0
    with np.errstate(invalid="ignore", over="ignore"):
        p = np.abs(u * i).sum(axis=1)
        return float(np.sum(0.5 * (p[1:] + p[:-1]) * np.diff(tt)))


# ----------------------------------------------------------------------------
# cost
# ----------------------------------------------------------------------------
@dataclass(frozen=True)
class CostWeights:
    """Weights and penalties of the scalar cost J (see the module docstring).

    Attributes
    ----------
    w_ripple : float
        w_A, weight of mean_j A_j/A⁰_j (default 1).
    w_settling : float
        w_T, weight of mean_j T_s,j / mean_j T⁰_s,j (default 1).
    w_tracking : float
        w_q, weight of mean_j Q_j/Q⁰_j, the post-impact tracking RMS ratio (default 1).
        The three weights are normalised by their sum, so J = 1 is untuned whatever they are;
        at least one must be > 0.
    cost_cap : float
        J_CAP, the largest cost of a finished run, > 0 (default :data:`COST_CAP` = 3); a
        diverged run costs :func:`diverged_cost` of it, in [J_CAP + ½, J_CAP + 1].
    barrier_penalty : float
        Added per recoverable barrier violation (default 1, so that any run
        with a violation scores worse than the untuned J = 1).
    never_settled_penalty : float
        Added per never-settled joint (default 0: a never-settled joint already
        scores the longest possible T_s).
    """

    w_ripple: float = 1.0
    w_settling: float = 1.0
    w_tracking: float = 1.0
    cost_cap: float = COST_CAP
    barrier_penalty: float = 1.0
    never_settled_penalty: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
                raise ValueError(f"CostWeights.{f.name} must be a real number, got {value!r}")
            value = float(value)
            if not math.isfinite(value) or value < 0:
                raise ValueError(f"CostWeights.{f.name} must be finite and >= 0, got {value}")
            object.__setattr__(self, f.name, value)
        if self.cost_cap <= 0:
            raise ValueError(f"CostWeights.cost_cap must be > 0, got {self.cost_cap}")
        if self.w_ripple + self.w_settling + self.w_tracking <= 0:
            raise ValueError("CostWeights: at least one of w_ripple, w_settling, w_tracking must be > 0")

    @property
    def cap(self) -> float:
        """Largest cost a run that did not diverge can get (J_CAP)."""
        return self.cost_cap

    def untuned_cost(self) -> float:
        """J of the no-PID run scored against itself (no penalties): 1 by construction."""
        return UNTUNED_COST_DEFAULT


def saturated_cost(cost: float, cap: float = COST_CAP) -> float:
    """A finished run's bounded cost [-]: ``cost`` up to ``cap``, ``cap + SATURATION_SPAN·(1 − cap/cost)``
    beyond it (increasing, at most cap + SATURATION_SPAN, which a huge J reaches in rounding)."""
    if cost <= cap:
        return float(cost)
    return float(cap + SATURATION_SPAN * (1.0 - cap / cost))


def is_divergence_cost(cost: float, cap: float = COST_CAP) -> bool:
    """True when ``cost`` is what a diverged run costs (≥ cap + 1 − DIVERGED_SURVIVAL_CREDIT),
    which no finished run reaches (≤ cap + SATURATION_SPAN)."""
    return cost >= cap + 1.0 - DIVERGED_SURVIVAL_CREDIT


def diverged_cost(survived_fraction: float = 0.0, cap: float = COST_CAP) -> float:
    """Cost of a diverged run: ``cap + 1 − DIVERGED_SURVIVAL_CREDIT · s`` [-].

    survived_fraction: s = t_diverged / T, the part of the episode run before it diverged
    (clipped to [0, 1]; 0, the full penalty, when unknown); cap: J_CAP of the weights. The
    result lies in [cap + ½, cap + 1], above every finished run (≤ cap).
    """
    s = finite_number(survived_fraction, "survived_fraction")
    return float(cap + 1.0 - DIVERGED_SURVIVAL_CREDIT * min(max(s, 0.0), 1.0))


@dataclass(frozen=True)
class CostTerms:
    """The three normalised terms of J (each 1 for the untuned run) [-]."""

    ripple: float
    settling: float
    tracking: float


def _vector(name: str, value, n: int | None = None) -> np.ndarray:
    a = np.atleast_1d(np.asarray(value, dtype=float))
    if a.ndim != 1:
        raise ValueError(f"{name} must be 1-D, got shape {a.shape}")
    if n is not None and a.shape[0] != n:
        raise ValueError(f"{name} must have {n} entries, got {a.shape[0]}")
    return a


def _count(name: str, value) -> int:
    """A non-negative integer count (ints or integral floats), else ValueError."""
    message = f"{name} must be a non-negative integer, got {value!r}"
    try:
        v = finite_number(value, name)
    except ValueError:
        raise ValueError(message) from None
    if v < 0 or v != int(v):
        raise ValueError(message)
    return int(v)


def cost_terms(ripple, settling, tracking, ripple_baseline, settling_baseline, tracking_baseline,
               window_s: float) -> CostTerms:
    """The normalised terms of J: mean_j A_j/A⁰_j, mean_j T_s,j / mean_j T⁰_s,j, mean_j Q_j/Q⁰_j.

    Inputs are (n,) arrays [N·m], [s], [rad]; the baselines must be finite and ≥ 0 (ValueError
    otherwise); window_s is the post-impact window T − t_impact [s] that floors the settling
    baseline. Non-finite run values give non-finite terms (the caller scores them as diverged).
    """
    a0 = _vector("ripple_baseline", ripple_baseline)
    n = a0.shape[0]
    t0 = _vector("settling_baseline", settling_baseline, n)
    q0 = _vector("tracking_baseline", tracking_baseline, n)
    for name, b in (("ripple_baseline", a0), ("settling_baseline", t0), ("tracking_baseline", q0)):
        if not np.all(np.isfinite(b)) or np.any(b < 0):
            raise ValueError(f"{name} must be finite and >= 0 (the no-PID run must not diverge)")
    window_s = float(window_s)
    if not (math.isfinite(window_s) and window_s > 0):
        raise ValueError(f"window_s must be finite and > 0, got {window_s}")
    a = _vector("ripple", ripple, n)
    ts = _vector("settling", settling, n)
    q = _vector("tracking", tracking, n)
    a0_floor = np.maximum(a0, max(RIPPLE_BASELINE_REL_FLOOR * float(a0.max()), RIPPLE_BASELINE_ABS_FLOOR_NM))
    q0_floor = np.maximum(q0, max(RIPPLE_BASELINE_REL_FLOOR * float(q0.max()), TRACKING_BASELINE_ABS_FLOOR_RAD))
    t0_mean = max(float(t0.mean()), SETTLING_BASELINE_FLOOR_FRACTION * window_s, SETTLING_BASELINE_FLOOR_S)
    with np.errstate(over="ignore", invalid="ignore"):  # huge ratios overflow to inf, caught by the caller
        return CostTerms(ripple=float(np.mean(a / a0_floor)), settling=float(np.mean(ts)) / t0_mean,
                         tracking=float(np.mean(q / q0_floor)))


def episode_cost(ripple, settling, tracking, ripple_baseline, settling_baseline, tracking_baseline,
                 window_s: float, weights: CostWeights | None = None, diverged: bool = False,
                 barrier_violations: int = 0, never_settled=None, survived_fraction: float = 0.0) -> float:
    """Scalar cost J of one episode; always a finite float.

    Parameters
    ----------
    ripple, settling, tracking : (n,) arrays
        A_j [N·m], T_s,j [s] and the post-impact tracking RMS Q_j [rad] of the run. Any NaN/inf
        marks it diverged.
    ripple_baseline, settling_baseline, tracking_baseline : (n,) arrays
        A⁰_j, T⁰_s,j and Q⁰_j of the same scenario without PID; finite, ≥ 0.
    window_s : float
        The post-impact window T − t_impact [s] (floors the settling baseline).
    weights : CostWeights, optional
        Defaults to ``CostWeights()``.
    diverged : bool
        The run ended early as diverged or infeasible.
    barrier_violations : int
        Number of recoverable barrier violations (≥ 0).
    never_settled : (n,) bool array, optional
        Settling flags, for ``never_settled_penalty``.
    survived_fraction : float
        Of a diverged run: t_diverged / T, which grades its penalty (0 = the full penalty).

    Returns
    -------
    float
        ``diverged_cost(survived_fraction, weights.cap)`` for a diverged run, else J clipped to
        ``weights.cap``.
    """
    weights = CostWeights() if weights is None else weights
    if not isinstance(weights, CostWeights):
        raise TypeError(f"weights must be a CostWeights, got {type(weights).__name__}")
    barrier_violations = _count("barrier_violations", barrier_violations)
    terms = cost_terms(ripple, settling, tracking, ripple_baseline, settling_baseline, tracking_baseline, window_s)
    n = np.atleast_1d(ripple_baseline).shape[0]
    values = (np.atleast_1d(np.asarray(ripple, dtype=float)), np.atleast_1d(np.asarray(settling, dtype=float)),
              np.atleast_1d(np.asarray(tracking, dtype=float)))
    if diverged or not all(np.all(np.isfinite(v)) for v in values):
        return diverged_cost(survived_fraction, weights.cap)
    if any(np.any(v < 0) for v in values):
        raise ValueError("ripple, settling and tracking must be >= 0")
    total = weights.w_ripple + weights.w_settling + weights.w_tracking
    cost = (weights.w_ripple * terms.ripple + weights.w_settling * terms.settling
            + weights.w_tracking * terms.tracking) / total
    cost += weights.barrier_penalty * barrier_violations
    if never_settled is not None:
        flags = np.atleast_1d(np.asarray(never_settled, dtype=bool))
        if flags.shape != (n,):
            raise ValueError(f"never_settled must have {n} entries, got shape {flags.shape}")
        cost += weights.never_settled_penalty * int(flags.sum())
    if not math.isfinite(cost):  # only reachable through overflow of huge finite inputs
        return float(weights.cap + SATURATION_SPAN)
    return saturated_cost(cost, weights.cap)


# ----------------------------------------------------------------------------
# container
# ----------------------------------------------------------------------------
def _plain(value: Any) -> Any:
    """Convert to JSON-serialisable Python types; non-finite floats become None."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, str) or value is None:
        return value
    if isinstance(value, np.ndarray):
        return [_plain(v) for v in value.tolist()] if value.ndim else _plain(value.item())
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    raise TypeError(f"cannot convert {type(value).__name__} to a plain JSON value")


def _nan(n: int) -> np.ndarray:
    return np.full(n, np.nan)


@dataclass
class EpisodeMetrics:
    """Every metric of one closed-loop episode (SPEC §4).

    Per-joint entries are (n,) arrays. ``settling_s`` and ``never_settled`` follow the cost's
    envelope definition (``vibration_level_Nm`` is its pre-impact level L_j),
    ``settling_band_s`` the 5%-band one; ``tracking_rms_rad`` is over the whole log,
    ``tracking_window_rms_rad`` over the evaluation window (the cost's Q_j); ``cost_ripple``,
    ``cost_settling`` and ``cost_tracking`` are the normalised terms of J (1 = untuned).
    ``peak_contact_force_N`` and ``contact_events`` may be per joint (n,) or totals, as the
    closed loop logs them. Values that could not be computed (e.g. a run that diverged
    before the impact) are NaN here and ``None`` in :meth:`to_dict`.
    """

    ripple_Nm: np.ndarray
    ripple_rms_Nm: np.ndarray
    settling_s: np.ndarray
    never_settled: np.ndarray
    tracking_max_rad: np.ndarray
    tracking_rms_rad: np.ndarray
    tracking_window_rms_rad: np.ndarray = field(default_factory=lambda: np.full(6, np.nan))
    settling_band_s: np.ndarray = field(default_factory=lambda: np.full(6, np.nan))
    vibration_level_Nm: np.ndarray = field(default_factory=lambda: np.full(6, np.nan))
    cost_ripple: float = float("nan")
    cost_settling: float = float("nan")
    cost_tracking: float = float("nan")
    tool_deviation_max_mm: float = float("nan")
    barrier_violations: int = 0
    peak_contact_force_N: Any = float("nan")
    contact_events: Any = 0
    energy_J: float = float("nan")
    diverged: bool = False
    cost: float = float("nan")
    diverged_reason: str = ""
    extra: dict = field(default_factory=dict)

    @property
    def ripple_Nmm(self) -> np.ndarray:
        """Torque ripple in N·mm (the paper's table unit)."""
        return 1e3 * np.asarray(self.ripple_Nm, dtype=float)

    @property
    def ripple_rms_Nmm(self) -> np.ndarray:
        """RMS torque error in N·mm."""
        return 1e3 * np.asarray(self.ripple_rms_Nm, dtype=float)

    def to_dict(self) -> dict[str, Any]:
        """Plain lists/floats/ints/bools/str/None only; ``json.dumps``-ready."""
        out = {f.name: _plain(getattr(self, f.name)) for f in fields(self)}
        out["ripple_Nmm"] = _plain(self.ripple_Nmm)
        out["ripple_rms_Nmm"] = _plain(self.ripple_rms_Nmm)
        return out

    @classmethod
    def from_signals(cls, torque_error, t, t_impact: float, baseline_ripple, baseline_settling,
                     baseline_tracking, weights: CostWeights | None = None, *, t_quiet: float | None = None,
                     q=None, x_d=None, tool=None, tool_reference=None, barrier_violations: int = 0,
                     peak_contact_force_N: Any = float("nan"), contact_events: Any = 0,
                     energy_J: float = float("nan"), diverged: bool = False,
                     diverged_reason: str = "", survived_fraction: float = 0.0,
                     extra: dict | None = None) -> "EpisodeMetrics":
        """Compute every metric and the cost from logged signals.

        baseline_ripple A⁰_j [N·m], baseline_settling T⁰_s,j [s] and baseline_tracking Q⁰_j [rad]
        come from the no-PID run; t_quiet starts the pre-impact window of the settling level.
        A run whose log ends before ``t_impact`` or holds non-finite torque errors is treated as
        diverged: the metrics that cannot be computed are NaN and the cost is `diverged_cost`
        of ``survived_fraction`` (t_diverged / T of the run; 0, the full penalty, if unknown).
        """
        e, tt = _signals(torque_error, t)
        n = e.shape[1]
        reason = diverged_reason
        band = _nan(n)
        level = _nan(n)
        try:
            ripple, rms = torque_ripple(e, tt, t_impact)
            settling, never, level = envelope_settling_time(e, tt, t_impact, t_quiet)
            band, _ = settling_time(e, tt, t_impact)
        except ValueError as exc:
            if "evaluation window" not in str(exc) and "quiet window" not in str(exc) \
                    and "at least 16 samples" not in str(exc):
                raise
            ripple, rms, settling, never = _nan(n), _nan(n), _nan(n), np.ones(n, dtype=bool)
            diverged, reason = True, reason or "log ends before the impact"
        if not np.all(np.isfinite(ripple)):  # a non-finite window sample makes its ripple NaN/inf
            diverged, reason = True, reason or "non-finite torque error"
        window_rms = _nan(n)
        if q is not None and x_d is not None:
            track = tracking_errors(q, x_d)
            if tt[-1] >= t_impact:
                window_rms = tracking_errors(np.asarray(q, float)[_window(tt, t_impact)],
                                             np.asarray(x_d, float)[_window(tt, t_impact)])["rms_rad"]
        else:
            track = {"max_rad": _nan(n), "rms_rad": _nan(n)}
        dev_max = float("nan")
        if tool is not None and tool_reference is not None:
            _, dev_max = tool_deviation_mm(tool, tool_reference)
        window_s = max(float(tt[-1]) - float(t_impact), SETTLING_BASELINE_FLOOR_S)
        terms = cost_terms(np.nan_to_num(ripple, nan=np.inf), np.nan_to_num(settling, nan=np.inf),
                           np.nan_to_num(window_rms, nan=np.inf), baseline_ripple, baseline_settling,
                           baseline_tracking, window_s)
        cost = episode_cost(ripple, settling, window_rms, baseline_ripple, baseline_settling, baseline_tracking,
                            window_s, weights, diverged=bool(diverged), barrier_violations=barrier_violations,
                            never_settled=never, survived_fraction=survived_fraction)
        if not diverged and not np.all(np.isfinite(window_rms)):  # episode_cost scored it as diverged
            diverged, reason = True, reason or "non-finite tracking error"
        return cls(ripple_Nm=ripple, ripple_rms_Nm=rms, settling_s=settling, never_settled=never,
                   tracking_max_rad=track["max_rad"], tracking_rms_rad=track["rms_rad"],
                   tracking_window_rms_rad=window_rms, settling_band_s=band, vibration_level_Nm=level,
                   cost_ripple=terms.ripple, cost_settling=terms.settling, cost_tracking=terms.tracking,
                   tool_deviation_max_mm=dev_max,
                   barrier_violations=_count("barrier_violations", barrier_violations),
                   peak_contact_force_N=peak_contact_force_N, contact_events=contact_events,
                   energy_J=energy_J, diverged=diverged, cost=cost,
                   diverged_reason=reason if diverged else "", extra=dict(extra or {}))
