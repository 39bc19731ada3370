"""One scored closed-loop episode: scenario → closed loop → metrics and cost J.

The cost normalises by the same scenario run without PID (SPEC §4); that
baseline, and the clearance-free run that the tool deviation is measured
against, are deterministic and cached per (scenario, controller, step). A run
without PID reads none of the PID loop's settings (`PID_ONLY_FIELDS`: its form,
error reference, scales and limit), so the baseline is simulated and cached
with those at their defaults (`baseline_gains`): every PID form of a scenario
is normalised by the one no-PID run of that scenario, bit for bit.
Batches of scenarios get their missing baselines in one parallel call
(`prepare_baselines`), so a vector env with randomized scenarios pays for
them at the speed of the batch.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..constants import N_JOINTS
from ..control.backstepping import DIAG_Z1, DIAG_Z2, ControllerGains
from ..sim.closed_loop import (ClosedLoopTrajectory, Episode, make_episode, pid_gain_matrix, run_episodes,
                               simulate_closed_loop, trajectory)
from ..sim.stepping import StepControl
from .cache import LRUCache
from .metrics import CostWeights, EpisodeMetrics, electrical_energy, envelope_settling_time, torque_ripple
from .scenario import Scenario, reference

#: the backstepping controller's gains (the PID loop's are the `pid_gains` arguments)
DEFAULT_CONTROLLER_GAINS = ControllerGains()
DEFAULT_STEP = StepControl()
#: ControllerGains fields that only the PID loop reads (`controller_step` uses them under `pid_on`):
#: a no-PID run is the same, bit for bit, whatever they are.
PID_ONLY_FIELDS = ("pid_form", "pid_reference", "pid_scale", "pid_limit", "kappa_p", "kappa_i", "kappa_d")
BASELINE_CACHE_SIZE = 512  # a tuning problem's 8 + 128 draws, several problems at once
EPISODE_TEMPLATE_CACHE_SIZE = 16  # each holds a whole episode's output buffers (~2.5 MB for `paper`)


@dataclass(frozen=True)
class Baseline:
    """The no-PID run of a scenario, which J is normalised by.

    ripple_Nm A⁰_j (6,) [N·m]; settling_s T⁰_j (6,) [s] (the cost's envelope definition);
    rms_Nm RMS of e_τ,j over the whole episode (6,) [N·m]; tool_reference the clearance-free
    tool path (k, 3) [m]; tracking_rms_rad RMS of q − x_d over the whole episode (6,) [rad];
    tracking_window_rms_rad Q⁰_j, the same over the evaluation window [t_impact, T] (6,) [rad].
    """

    ripple_Nm: np.ndarray
    settling_s: np.ndarray
    rms_Nm: np.ndarray
    tool_reference: np.ndarray
    tracking_rms_rad: np.ndarray
    tracking_window_rms_rad: np.ndarray


_BASELINES = LRUCache(BASELINE_CACHE_SIZE)
_EPISODE_TEMPLATES = LRUCache(EPISODE_TEMPLATE_CACHE_SIZE)


def run_scenario(scenario: Scenario, pid_gains=None, gains: ControllerGains = DEFAULT_CONTROLLER_GAINS,
                 step: StepControl = DEFAULT_STEP, plant_overrides: dict | None = None) -> ClosedLoopTrajectory:
    """Closed-loop run of a scenario; pid_gains None runs without the PID loop."""
    plant = scenario.arm(**(plant_overrides or {}))
    return simulate_closed_loop(plant, scenario.nominal_arm(), reference(scenario), scenario.q0, pid_gains,
                                gains, scenario.impact(), step, control_period=scenario.control_period_s)


def start_episode(scenario: Scenario, gains: ControllerGains = DEFAULT_CONTROLLER_GAINS, step: StepControl = DEFAULT_STEP,
                  plant_overrides: dict | None = None) -> Episode:
    """An Episode of the scenario at tick 0, ready for `run_episodes`.

    Building one (plant and nominal models, their validation, the seated initial state) is serial
    Python, ~6 ms, while the cores wait; a tuner starts thousands from one scenario. So a fresh
    episode of each recent (scenario, gains, step, overrides) is kept as a template, never run,
    and each call returns a copy of it: the same arrays, bit for bit.
    """
    try:
        key = (scenario, gains, step, tuple(sorted((plant_overrides or {}).items())))
        hash(key)
    except TypeError:  # an unhashable override (an array): build it afresh
        return _new_episode(scenario, gains, step, plant_overrides)
    template = _EPISODE_TEMPLATES.get_or_build(key, lambda: _new_episode(scenario, gains, step, plant_overrides))
    return template.copy()


def _new_episode(scenario, gains, step, plant_overrides) -> Episode:
    plant = scenario.arm(**(plant_overrides or {}))
    return make_episode(plant, scenario.nominal_arm(), reference(scenario), scenario.q0, gains, scenario.impact(),
                        step, control_period=scenario.control_period_s)


def torque_error(traj: ClosedLoopTrajectory) -> np.ndarray:
    """e_τ = τ_s − τ_pre [N·m], (k, 6)."""
    return traj.spring_torque - traj.tau_pre


def _baseline_from(scenario: Scenario, untuned: ClosedLoopTrajectory, ideal: ClosedLoopTrajectory):
    if untuned.diverged:
        return None
    error = torque_error(untuned)
    ripple, _ = torque_ripple(error, untuned.t, scenario.impact_time_s)
    settling, _, _ = envelope_settling_time(error, untuned.t, scenario.impact_time_s, scenario.ramp_s)
    rms = np.sqrt(np.mean(error ** 2, axis=0))
    tracking = np.sqrt(np.mean((untuned.q - untuned.x_d) ** 2, axis=0))
    window = untuned.t >= scenario.impact_time_s - 1e-9 * max(1.0, scenario.impact_time_s)
    tracking_window = np.sqrt(np.mean((untuned.q[window] - untuned.x_d[window]) ** 2, axis=0))
    return Baseline(ripple, settling, rms, ideal.tool_position, tracking, tracking_window)


def baseline_gains(gains: ControllerGains) -> ControllerGains:
    """The controller gains a no-PID baseline is simulated and cached with: `gains` with the
    `PID_ONLY_FIELDS` at their defaults. The run without PID does not read them, so a raw-form
    (`pid_form="raw"`) or `pid_reference="pre"` controller is normalised by the same no-PID run of
    the scenario as the default form, and shares its cache entry."""
    return replace(gains, **{name: getattr(DEFAULT_CONTROLLER_GAINS, name) for name in PID_ONLY_FIELDS})


def prepare_baselines(scenarios, gains: ControllerGains = DEFAULT_CONTROLLER_GAINS, step: StepControl = DEFAULT_STEP) -> list:
    """Baselines of several scenarios; the uncached ones are simulated in one parallel batch.

    Cached per (scenario, `baseline_gains(gains)`, step): the PID loop's form and scales do not
    enter a run without PID. Returns a list of `Baseline` or None (None: the no-PID run of that
    scenario diverges, so every episode of it is scored as diverged).
    """
    gains = baseline_gains(gains)
    keys = [(s, gains, step) for s in scenarios]
    missing = list(dict.fromkeys(k for k in keys if k not in _BASELINES))
    computed = {}
    if missing:
        episodes = []
        for scenario, _, _ in missing:
            episodes.append(start_episode(scenario, gains, step))
            episodes.append(start_episode(scenario.replace(clearance_mm=np.zeros(N_JOINTS)), gains, step))
        run_episodes(episodes, np.zeros((len(episodes), 6, 3)), np.zeros(len(episodes), dtype=bool))
        for index, key in enumerate(missing):
            untuned, ideal = trajectory(episodes[2 * index]), trajectory(episodes[2 * index + 1])
            computed[key] = _baseline_from(key[0], untuned, ideal)
    # every answer is read before the new ones go in and the cache forgets anything
    out = [computed[key] if key in computed else _BASELINES.get(key) for key in keys]
    for key, value in computed.items():
        _BASELINES.put(key, value)
    return out


def baseline(scenario: Scenario, gains: ControllerGains = DEFAULT_CONTROLLER_GAINS, step: StepControl = DEFAULT_STEP):
    """The `Baseline` of one scenario (cached), or None when its no-PID run diverges."""
    return prepare_baselines([scenario], gains, step)[0]


def score(scenario: Scenario, traj: ClosedLoopTrajectory, normalisation: Baseline | None,
          weights: CostWeights | None = None) -> EpisodeMetrics:
    """Metrics and cost J of a finished (or diverged) run. Never raises for a diverging run: it gets
    the finite penalty graded by the time it survived (`metrics.diverged_cost`) and diverged=True,
    its `diverged_reason` naming the cause (an integrator failure as such)."""
    reason = f"diverged at t = {traj.diverged_at_s:.3f} s ({traj.diverged_cause})" if traj.diverged else ""
    survived = traj.diverged_at_s / scenario.duration_s if traj.diverged else 0.0
    if normalisation is None:
        # No finite J without a baseline: the row is kept, scored as diverged.
        ripple0, settling0, tracking0, tool_reference = np.ones(N_JOINTS), np.ones(N_JOINTS), np.ones(N_JOINTS), traj.tool_position
        reason = reason or "the no-PID baseline of this scenario and controller diverged"
    else:
        ripple0, settling0 = normalisation.ripple_Nm, normalisation.settling_s
        tracking0, tool_reference = normalisation.tracking_window_rms_rad, normalisation.tool_reference
    k = min(len(traj.t), len(tool_reference))
    return EpisodeMetrics.from_signals(
        torque_error(traj), traj.t, scenario.impact_time_s, ripple0, settling0, tracking0, weights,
        t_quiet=scenario.ramp_s, q=traj.q, x_d=traj.x_d, tool=traj.tool_position[:k], tool_reference=tool_reference[:k],
        barrier_violations=traj.barrier_violations, peak_contact_force_N=traj.peak_contact_force,
        contact_events=traj.contact_events, energy_J=electrical_energy(traj.voltage, traj.current, traj.t),
        diverged=bool(reason), diverged_reason=reason, survived_fraction=survived,
        extra={"wall_s": traj.wall_s, "steps": traj.steps, "max_z1_rad": float(traj.diagnostics[:, DIAG_Z1].max()),
               "max_z2_rad_s": float(traj.diagnostics[:, DIAG_Z2].max())})


def evaluate(scenario: Scenario, pid_gains=None, gains: ControllerGains = DEFAULT_CONTROLLER_GAINS,
             step: StepControl = DEFAULT_STEP, weights: CostWeights | None = None,
             plant_overrides: dict | None = None) -> tuple[EpisodeMetrics, ClosedLoopTrajectory]:
    """Score one episode. Never raises for a diverging run: it gets the finite penalty and diverged=True."""
    if pid_gains is not None:
        pid_gains = pid_gain_matrix(pid_gains)
    normalisation = baseline(scenario, gains, step)
    traj = run_scenario(scenario, pid_gains, gains, step, plant_overrides)
    return score(scenario, traj, normalisation, weights), traj


def evaluate_many(scenarios, pid_gains, gains: ControllerGains = DEFAULT_CONTROLLER_GAINS, step: StepControl = DEFAULT_STEP,
                  weights: CostWeights | None = None) -> list[EpisodeMetrics]:
    """Score many (scenario, PID gains) pairs in one thread-parallel call.

    scenarios: a list of N Scenarios (or one, used for every row); pid_gains: N gain vectors
    ((3,), (18,) or (6, 3) each; None runs that row without the PID loop). Bitwise the same as N
    calls of `evaluate`. Returns N EpisodeMetrics.
    """
    rows = list(pid_gains)
    if isinstance(scenarios, Scenario):
        scenarios = [scenarios] * len(rows)
    scenarios = list(scenarios)
    if len(scenarios) != len(rows):
        raise ValueError(f"scenarios: expected one or {len(rows)}, got {len(scenarios)}")
    normalisations = prepare_baselines(scenarios, gains, step)
    pid_on = np.array([row is not None for row in rows], dtype=bool)
    pid = np.stack([pid_gain_matrix(row) if row is not None else np.zeros((6, 3)) for row in rows]) if rows \
        else np.zeros((0, 6, 3))
    episodes = [start_episode(scenario, gains, step) for scenario in scenarios]
    run_episodes(episodes, pid, pid_on)
    return [score(scenario, trajectory(episode), normalisation, weights)
            for scenario, episode, normalisation in zip(scenarios, episodes, normalisations)]
