"""Ziegler–Nichols ultimate-sensitivity autotune of the PID torque loop, per joint.

The classical baseline (SPEC §6): what a control engineer tries first. It is a
one-shot procedure on the closed loop, not an ask/tell tuner, so it is not
registered; its cost is the number of closed-loop runs it makes.

Source
------
J. G. Ziegler and N. B. Nichols, "Optimum settings for automatic
controllers", Trans. ASME 64:759–768, 1942: the *ultimate sensitivity*
method. With integral and derivative action off, raise the proportional gain
until the loop sustains an oscillation; that gain is the ultimate gain K_u
and the oscillation's period the ultimate period T_u. Their table then gives

=====  ==========  ============  ===========
rule   K_p         T_i           T_d
=====  ==========  ============  ===========
p      0.5 K_u     –             –
pi     0.45 K_u    T_u / 1.2     –
pid    0.6 K_u     T_u / 2       T_u / 8
=====  ==========  ============  ===========

(Åström & Hägglund's relay experiment, Automatica 20(5):645–651, 1984, finds
the same point of the Nyquist curve with one run instead of a gain search; it
needs a relay in place of the PID, which the closed-loop API does not offer,
so the gain search is the honest choice here.)

The loop being tuned (``fj_gym.control.backstepping``)
------------------------------------------------------
Per joint j, at the control period T_s (1 ms), on the controller's torque error e_k (default
τ_d − τ_s), the default scaled form

    u_k = κ_P Kp e_k + κ_I Ki T_s Σ_{i≤k} e_i + κ_D Kd (e_k − e_{k−1}) / T_s

turns the continuous rule K(e + ∫e/T_i + T_d ė), K = κ_P Kp, into Ki = κ_P Kp / (κ_I T_i) and
Kd = κ_P Kp T_d / κ_D (T_i, T_d in seconds). The paper's raw form u_k = κ (Kp e_k + Ki Σe + Kd Δe)
is per-tick (a sum and a difference), so there Ki = Kp / T_i and Kd = Kp · T_d with T_i, T_d in
ticks (`zn_gains`). K_u is found in the units of Kp (the κ's stay in the loop), so Kp needs no
conversion.

The experiment, per joint j
---------------------------
* The loop: PID of joint j on with [Kp, 0, 0]; the other five joints' PID
  gains zero (their loops contribute nothing), the backstepping controller
  and the plant unchanged.
* Excitation: one closed-loop run of ``scenario`` (default ``'short'``: 1 s,
  the task's motion with ramp 0.4 s and the tool impact at 0.5 s as the bump).
  The analysis window is from the impact to the end of the episode (or
  ``window``, in seconds).
* Sustained oscillation: the joint's torque error is high-passed (4th-order
  Butterworth at ``highpass_hz`` = 20 Hz, zero phase) to remove the slow,
  trajectory-driven part; the window is cut in thirds, and the *envelope
  ratio* ρ = RMS(last third) / RMS(first third) measures decay: after the
  bump a stable loop decays (ρ ≈ 0.05–0.3 measured), a loop at or beyond its
  ultimate gain does not (ρ ≈ 1, the oscillation grows until the PID output
  limit holds it in a limit cycle). The oscillation counts as sustained when
  ρ ≥ ``decay_threshold`` (0.9) *and* the last third's RMS is at least
  ``amplitude_factor`` (2) times that of the run with all PID gains zero (so
  a loop whose error merely stays at the level the motion forces is not
  called oscillating). A run that diverges counts as beyond the ultimate gain.
* Gain search: Kp = ``kp_start`` (the box's upper Kp, 20), doubled until the
  oscillation is sustained or ``kp_max`` (default 1024 · kp_start) is passed;
  then ``bisections`` (6) bisections of the last [stable, sustained] bracket.
  K_u is the upper end of the final bracket (the smallest gain seen to
  sustain the oscillation), T_u the median spacing of the upward zero
  crossings (linearly interpolated) of the high-passed error in the window of
  that run, in ticks.
* Gains: the rule's Kp, T_i, T_d converted as above, then fitted into the box
  ``bounds`` (default the paper's Kp ∈ [−20, 20], Ki, Kd ∈ [−30, 30]):
  ``clip='coordinate'`` clips each gain on its own (the literal box), and
  ``clip='scale'`` scales Kp, Ki, Kd by one factor, keeping T_i and T_d (the
  ZN shape) while it fits. Every clipping, an ultimate gain outside the box,
  and a joint without an ultimate gain up to kp_max (its gains are then zero,
  the loop of that joint off) are reported in ``notes``.
* Shared 3-D gains: the per-coordinate median of the final per-joint gains
  of the joints that have an ultimate gain (zeros if none has).

Cost: one run with zero gains, plus per joint the doubling and bisection
runs (no gain is run twice); ``runs`` counts them all.

Only positive Kp is searched (negative Kp is positive feedback of the torque
error; ZN has no rule for it).

Measured (default settings, ``short``, scaled PID on the torque demand,
`ziegler_nichols_autotune("short")`): K_u = 96, none up to 20480, 5120, 52,
40, 40 and T_u = 5.7, -, 8.0, 9.6, 10.3, 10.1 ticks for joints 1-6, in 62
runs (~15 s on one core). Every K_u found lies above the box's Kp limit of 20
(2-256 times), so the rule's Kp and Ki clip to the box edge (20, 30) and only
Kd stays inside (8-11; joint 3 clips to 30); joint 2 gets no PID. The
ultimate gain depends on the operating point, and the sustained-oscillation
test is not monotone in Kp everywhere (joint 2 hovers at an envelope ratio
of 0.8 from Kp = 160 on; bisection assumes monotonicity).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.signal import butter, sosfiltfilt

from optimizers.checks import as_bounds, one_of, positive_float, positive_int

from ..constants import N_JOINTS, PID_BOUNDS

#: Ziegler & Nichols (1942): rule -> (Kp / K_u, T_i / T_u or None, T_d / T_u or None)
RULES = {
    "p": (0.5, None, None),
    "pi": (0.45, 1.0 / 1.2, None),
    "pid": (0.6, 0.5, 0.125),
}
CLIPS = ("coordinate", "scale")


@dataclass(frozen=True)
class Trial:
    """One closed-loop run of the gain search for one joint."""

    kp: float
    sustained: bool
    diverged: bool
    envelope_ratio: float  # RMS(last third) / RMS(first third) of the window; NaN if diverged early
    late_rms: float  # RMS of the high-passed torque error in the last third [N·m]


@dataclass(frozen=True)
class JointExperiment:
    """The ultimate-gain experiment of one joint and the gains the rule gives it."""

    joint: int  # 0-based
    ultimate_gain: float | None  # K_u, in the units of Kp; None if none up to kp_max
    ultimate_period_ticks: float | None  # T_u in control ticks; None if not measurable
    bracket: tuple[float, float]  # final (stable, sustained) Kp bracket; hi = inf if none found
    trials: tuple[Trial, ...]
    unclipped_gains: np.ndarray | None  # the rule's [Kp, Ki, Kd] before fitting into the box
    gains: np.ndarray  # [Kp, Ki, Kd] in the box
    notes: tuple[str, ...]


@dataclass(frozen=True)
class ZieglerNicholsResult:
    """Per-joint and shared gains of one autotune, and what it cost."""

    per_joint: np.ndarray  # (6, 3) [Kp, Ki, Kd] per joint, in the box
    shared: np.ndarray  # (3,) median over joints with an ultimate gain
    joints: tuple[JointExperiment, ...]
    runs: int  # closed-loop runs used (the procedure's evaluation cost)
    wall_s: float
    scenario: str
    control_period_s: float
    settings: dict = field(default_factory=dict)
    notes: tuple[str, ...] = ()

    @property
    def gains_18(self) -> np.ndarray:
        """Per-joint gains as the (18,) vector (joint 1 Kp, Ki, Kd, joint 2 Kp, ...)."""
        return self.per_joint.reshape(-1).copy()

    def ultimate_period_s(self, joint: int) -> float | None:
        """T_u of ``joint`` in seconds, or None."""
        ticks = self.joints[joint].ultimate_period_ticks
        return None if ticks is None else ticks * self.control_period_s

    def table(self) -> str:
        """A plain-text table of K_u, T_u and the gains per joint."""
        lines = ["joint  K_u        T_u [ticks]  Kp        Ki        Kd        (unclipped Kp, Ki, Kd)"]
        for experiment in self.joints:
            ku = "none" if experiment.ultimate_gain is None else f"{experiment.ultimate_gain:.1f}"
            tu = "-" if experiment.ultimate_period_ticks is None else f"{experiment.ultimate_period_ticks:.2f}"
            kp, ki, kd = experiment.gains
            raw = "-" if experiment.unclipped_gains is None else ", ".join(
                f"{g:.1f}" for g in experiment.unclipped_gains)
            lines.append(f"{experiment.joint + 1:<6} {ku:<10} {tu:<12} {kp:<9.3f} {ki:<9.3f} {kd:<9.3f} ({raw})")
        kp, ki, kd = self.shared
        lines.append(f"shared {'':<10} {'':<12} {kp:<9.3f} {ki:<9.3f} {kd:<9.3f}")
        lines.append(f"runs {self.runs}, wall {self.wall_s:.1f} s, scenario {self.scenario!r}")
        return "\n".join(lines)


def zn_gains(ultimate_gain: float, ultimate_period_ticks: float, rule: str = "pid", controller=None,
             control_period_s: float = 1e-3) -> np.ndarray:
    """The rule's [Kp, Ki, Kd] in box units from K_u and T_u (ticks).

    The raw per-tick form (``controller`` None or ``pid_form="raw"``): Ki = Kp / T_i, Kd = Kp · T_d
    with T_i, T_d in ticks. The scaled form u = κ_P Kp e + κ_I Ki T_s Σe + κ_D Kd Δe/T_s: the
    continuous rule K(e + ∫e/T_i + T_d ė) with K = κ_P Kp gives Ki = κ_P Kp / (κ_I T_i) and
    Kd = κ_P Kp T_d / κ_D, T_i and T_d in seconds.
    """
    kp_factor, ti_factor, td_factor = RULES[one_of("rule", rule, RULES)]
    kp = kp_factor * ultimate_gain
    if controller is None or controller.pid_form == "raw":
        ki = 0.0 if ti_factor is None else kp / (ti_factor * ultimate_period_ticks)
        kd = 0.0 if td_factor is None else kp * td_factor * ultimate_period_ticks
        return np.array([kp, ki, kd])
    period_s = ultimate_period_ticks * control_period_s
    gain = controller.kappa_p * kp
    ki = 0.0 if ti_factor is None else gain / (controller.kappa_i * ti_factor * period_s)
    kd = 0.0 if td_factor is None else gain * td_factor * period_s / controller.kappa_d
    return np.array([kp, ki, kd])


def fit_into_box(gains: np.ndarray, bounds: np.ndarray, clip: str = "coordinate") -> tuple[np.ndarray, bool]:
    """(gains fitted into the box, whether they had to change); see the module docstring."""
    gains = np.asarray(gains, dtype=float)
    low, high = bounds[:, 0], bounds[:, 1]
    if np.all((gains >= low) & (gains <= high)):
        return gains.copy(), False
    if one_of("clip", clip, CLIPS) == "coordinate":
        return np.clip(gains, low, high), True
    # One factor for all three: the largest s in (0, 1] with s * gains in the box (the box holds 0).
    factors = [1.0]
    for g, lo, hi in zip(gains, low, high):
        if g > hi:
            factors.append(hi / g)
        elif g < lo:
            factors.append(lo / g)
    scale = max(0.0, min(factors))
    return np.clip(scale * gains, low, high), True


def ziegler_nichols_autotune(scenario="short", *, rule: str = "pid", bounds=PID_BOUNDS, kp_start: float | None = None,
                             kp_max: float | None = None, bisections: int = 6, decay_threshold: float = 0.9,
                             amplitude_factor: float = 2.0, highpass_hz: float = 20.0, window=None,
                             clip: str = "coordinate", joints=None, controller=None, step=None,
                             progress=None) -> ZieglerNicholsResult:
    """Run the ultimate-sensitivity experiment per joint and apply the ZN rule.

    Long: the argument checks, then per joint the grow-and-bisect search for the ultimate
    gain and its record, in the order the module docstring describes; the search's state
    (bracket, trials, runs) stays local to one function instead of passing between pieces.

    Parameters
    ----------
    scenario : str or Scenario
        Excitation run (default ``'short'``); a name goes to ``make_scenario``.
    rule : {'pid', 'pi', 'p'}
        Ziegler–Nichols table row.
    bounds : (3, 2)
        Box for [Kp, Ki, Kd] (default the paper's); must contain 0.
    kp_start, kp_max : float
        First Kp tried (default the box's upper Kp) and the largest (default 1024 · kp_start).
    bisections : int >= 0
        Bisections of the [stable, sustained] bracket.
    decay_threshold, amplitude_factor, highpass_hz
        The sustained-oscillation test (module docstring).
    window : (t0, t1) in seconds or None
        Analysis window; default from the impact to the end.
    clip : {'coordinate', 'scale'}
        How the rule's gains are fitted into the box.
    joints : iterable of 0-based joints or None
        Joints to tune (default all six); the others get zero gains.
    controller, step
        ``ControllerGains`` and ``StepControl`` of the runs (defaults: the episode's).
    progress : callable or None
        Called as ``progress(joint, trial)`` after every run of the search.
    """
    from ..task.episode import DEFAULT_CONTROLLER_GAINS, DEFAULT_STEP, run_scenario, torque_error
    from ..task.scenario import Scenario, make_scenario

    started = time.perf_counter()
    if isinstance(scenario, str):
        scenario = make_scenario(scenario)
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario must be a scenario name or a Scenario, got {type(scenario).__name__}")
    controller = DEFAULT_CONTROLLER_GAINS if controller is None else controller
    step = DEFAULT_STEP if step is None else step
    one_of("rule", rule, RULES)
    one_of("clip", clip, CLIPS)
    bounds = as_bounds(bounds)
    if bounds.shape != (3, 2):
        raise ValueError(f"bounds must be the (3, 2) box of [Kp, Ki, Kd], got shape {bounds.shape}")
    if not np.all((bounds[:, 0] <= 0.0) & (bounds[:, 1] >= 0.0)):
        raise ValueError("bounds must contain zero gains (lower <= 0 <= upper in every row)")
    kp_start = positive_float("kp_start", bounds[0, 1] if kp_start is None else kp_start)
    kp_max = positive_float("kp_max", 1024.0 * kp_start if kp_max is None else kp_max)
    if kp_max < kp_start:
        raise ValueError(f"kp_max must be >= kp_start, got kp_max={kp_max!r} < kp_start={kp_start!r}")
    bisections = positive_int("bisections", bisections, minimum=0)
    decay_threshold = positive_float("decay_threshold", decay_threshold)
    amplitude_factor = positive_float("amplitude_factor", amplitude_factor)
    control_period = float(scenario.control_period_s)
    nyquist = 0.5 / control_period
    highpass_hz = positive_float("highpass_hz", highpass_hz)
    if highpass_hz >= nyquist:
        raise ValueError(f"highpass_hz must be below the Nyquist frequency {nyquist:g} Hz, got {highpass_hz!r}")
    t0, t1 = (scenario.impact_time_s, scenario.duration_s) if window is None else map(float, window)
    if not (0.0 <= t0 < t1 <= scenario.duration_s):
        raise ValueError(f"window must satisfy 0 <= t0 < t1 <= duration {scenario.duration_s:g} s, got {window!r}")
    joints = tuple(range(N_JOINTS)) if joints is None else tuple(sorted(set(int(j) for j in joints)))
    if not joints or any(j < 0 or j >= N_JOINTS for j in joints):
        raise ValueError(f"joints must be a non-empty set of joint indices in 0..5, got {joints!r}")
    settings = dict(scenario=scenario.name, rule=rule, bounds=bounds.tolist(), kp_start=kp_start, kp_max=kp_max,
                    bisections=bisections, decay_threshold=decay_threshold, amplitude_factor=amplitude_factor,
                    highpass_hz=highpass_hz, window=(t0, t1), clip=clip, joints=joints)

    sos = butter(4, highpass_hz, "highpass", fs=1.0 / control_period, output="sos")
    runs = 0

    def run(pid):
        nonlocal runs
        runs += 1
        traj = run_scenario(scenario, pid, controller, step)
        error = torque_error(traj)
        if traj.diverged or len(traj.t) < 16:
            return traj, None
        return traj, sosfiltfilt(sos, error, axis=0)

    def window_rows(t):
        return np.flatnonzero((t >= t0 - 1e-12) & (t <= t1 + 1e-12))

    def thirds_rms(filtered, t, joint):
        rows = window_rows(t)
        if rows.size < 9:
            return np.nan, np.nan
        parts = np.array_split(filtered[rows, joint], 3)
        first, last = (float(np.sqrt(np.mean(p * p))) for p in (parts[0], parts[-1]))
        return (last / first if first > 0.0 else np.inf), last

    # Reference: every PID gain zero (the forced response of the motion and the bump).
    reference_traj, reference_filtered = run(np.zeros((N_JOINTS, 3)))
    if reference_filtered is None:
        raise RuntimeError(f"the run with zero PID gains diverged on scenario {scenario.name!r}; "
                           "no ultimate-gain experiment is possible")
    reference_late = [thirds_rms(reference_filtered, reference_traj.t, j)[1] for j in range(N_JOINTS)]

    experiments = []
    for joint in range(N_JOINTS):
        if joint not in joints:
            experiments.append(JointExperiment(joint, None, None, (0.0, np.inf), (), None, np.zeros(3),
                                               ("not tuned (not in joints); gains zero",)))
            continue
        trials: list[Trial] = []
        runs_at: dict[float, tuple] = {}

        def trial(kp, joint=joint, trials=trials, runs_at=runs_at):
            pid = np.zeros((N_JOINTS, 3))
            pid[joint, 0] = kp
            traj, filtered = run(pid)
            if filtered is None:
                result = Trial(kp, True, bool(traj.diverged), np.nan, np.nan)
            else:
                ratio, late = thirds_rms(filtered, traj.t, joint)
                sustained = bool(ratio >= decay_threshold and late >= amplitude_factor * reference_late[joint])
                result = Trial(kp, sustained, False, float(ratio), float(late))
            trials.append(result)
            runs_at[kp] = (traj, filtered)
            if progress is not None:
                progress(joint, result)
            return result.sustained

        low, high = 0.0, np.inf
        kp = kp_start
        while kp <= kp_max * (1.0 + 1e-12):
            if trial(kp):
                high = kp
                break
            low = kp
            kp *= 2.0
        notes = []
        if not np.isfinite(high):
            notes.append(f"no sustained oscillation up to Kp = {low:g}: no ultimate gain found; "
                         "joint left without PID (gains zero)")
            experiments.append(JointExperiment(joint, None, None, (low, high), tuple(trials), None, np.zeros(3),
                                               tuple(notes)))
            continue
        for _ in range(bisections):
            middle = 0.5 * (low + high)
            if trial(middle):
                high = middle
            else:
                low = middle
        ultimate_gain = high
        traj, filtered = runs_at[high]
        period = None if filtered is None else _period_ticks(filtered, traj.t, joint, t0, t1, control_period)
        if ultimate_gain > bounds[0, 1]:
            notes.append(f"ultimate gain K_u = {ultimate_gain:.4g} lies outside the box (Kp <= {bounds[0, 1]:g})")
        if period is None:
            notes.append("ultimate period not measurable (the run at K_u diverged or had < 3 crossings); "
                         "joint left without PID (gains zero)")
            experiments.append(JointExperiment(joint, ultimate_gain, None, (low, high), tuple(trials), None,
                                               np.zeros(3), tuple(notes)))
            continue
        if period > 0.5 / (highpass_hz * control_period):
            notes.append(f"T_u = {period:.1f} ticks is near the high-pass cut-off ({highpass_hz:g} Hz); "
                         "the oscillation may be attenuated by the filter")
        raw = zn_gains(ultimate_gain, period, rule, controller, control_period)
        fitted, clipped = fit_into_box(raw, bounds, clip)
        if clipped:
            notes.append(f"rule gains ({raw[0]:.4g}, {raw[1]:.4g}, {raw[2]:.4g}) fitted into the box by "
                         f"clip='{clip}' -> ({fitted[0]:.4g}, {fitted[1]:.4g}, {fitted[2]:.4g})")
        if RULES[rule][2] is not None and RULES[rule][2] * period < 1.0:
            notes.append(f"T_d = {RULES[rule][2] * period:.2f} ticks is shorter than one control period")
        experiments.append(JointExperiment(joint, float(ultimate_gain), float(period), (low, high), tuple(trials),
                                           raw, fitted, tuple(notes)))

    per_joint = np.array([experiment.gains for experiment in experiments])
    tuned = [experiment.gains for experiment in experiments if experiment.unclipped_gains is not None]
    shared = np.median(np.array(tuned), axis=0) if tuned else np.zeros(3)
    overall = []
    if not tuned:
        overall.append("no joint has an ultimate gain: shared gains are zero")
    if any(e.ultimate_gain is not None and e.ultimate_gain > bounds[0, 1] for e in experiments):
        overall.append("no ultimate gain exists inside the box for joint(s) "
                       + ", ".join(str(e.joint + 1) for e in experiments
                                   if e.ultimate_gain is not None and e.ultimate_gain > bounds[0, 1]))
    return ZieglerNicholsResult(per_joint=per_joint, shared=shared, joints=tuple(experiments), runs=runs,
                                wall_s=time.perf_counter() - started, scenario=scenario.name,
                                control_period_s=control_period, settings=settings, notes=tuple(overall))


def _period_ticks(filtered, t, joint, t0, t1, control_period) -> float | None:
    """Median spacing of the upward zero crossings in [t0, t1], in ticks; None if fewer than 3."""
    rows = np.flatnonzero((t >= t0 - 1e-12) & (t <= t1 + 1e-12))
    x = filtered[rows, joint]
    times = t[rows]
    up = np.flatnonzero((x[:-1] < 0.0) & (x[1:] >= 0.0))
    if up.size < 3:
        return None
    fraction = -x[up] / (x[up + 1] - x[up])
    crossings = times[up] + fraction * (times[up + 1] - times[up])
    return float(np.median(np.diff(crossings)) / control_period)
