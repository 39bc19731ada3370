"""Simulated runs of the paper comparison (`fj-bench paper`): the recorded closed-loop runs behind
Fig 3/9/10 and Table 4 and what is measured on them (the long tuner runs of Fig 7 are
`fj_gym.bench.paper_long`, the held-out panels `fj_gym.bench.paper_heldout`).

`fj_gym.bench.paper_plots` draws them and `fj_gym.bench.paper` writes the files and the README.
"""
from __future__ import annotations

import importlib
import math
from dataclasses import dataclass

import numpy as np

from ..constants import N_JOINTS


# ------------------------------------------------------------ recorded runs
@dataclass
class RecordedRun:
    """One closed-loop run with what the trajectory does not carry, sampled at every output row.

    deflection_rad (k, 6): spring deflection θ − q [rad]; eccentricity_m (k, 6): journal
    eccentricity |e| [m] (0 for ideal joints); penetration_m (k, 6): contact penetration [m]
    (0 when not in contact).
    """

    label: str
    scenario: object
    pid_gains: tuple | None
    trajectory: object
    deflection_rad: np.ndarray
    eccentricity_m: np.ndarray
    penetration_m: np.ndarray


def run_recorded(cases, controller=None, sample_every: int = 1, penetration: bool = True) -> list[RecordedRun]:
    """Simulate (label, scenario, pid_gains or None) cases in one batch, tick by tick.

    controller: the `ControllerGains` of every case (None: the default; e.g. the paper's PID form,
    `pid_form="raw", pid_reference="pre"`). sample_every: the state is read every that many
    output rows (1: every row; the trajectory keeps every row whatever it is, and the sampled
    arrays hold the rows read); penetration: False leaves `penetration_m` zero (its contact-state
    call is most of a sample's cost).

    The batch advances one output row at a time (`advance_loops` up to a tick, as `run_episodes`
    with tick_end does), which is bitwise the same run as in one piece; between calls the state at
    that row's time is read for θ − q, the eccentricities and the penetrations.
    """
    from ..dynamics.arm_system import contact_state
    from ..sim.closed_loop import advance_loops, pid_gain_matrix, run_episodes, trajectory
    from ..task.episode import DEFAULT_CONTROLLER_GAINS, start_episode

    # numba.typed by name: a module whose source imports numba joins the key of fj_gym's numba
    # cache folder (fj_gym._numba_cache_dir), and editing this file must not recompile the package.
    typed = importlib.import_module("numba.typed")

    if isinstance(sample_every, bool) or not isinstance(sample_every, int) or sample_every < 1:
        raise ValueError(f"sample_every: expected a positive integer, got {sample_every!r}")
    controller = DEFAULT_CONTROLLER_GAINS if controller is None else controller
    episodes = [start_episode(scenario, controller) for _, scenario, _ in cases]
    pid = np.stack([pid_gain_matrix(g) if g is not None else np.zeros((N_JOINTS, 3)) for _, _, g in cases])
    pid_on = np.array([g is not None for _, _, g in cases])
    n_ticks = max(e.n_ticks for e in episodes)
    stride = int(episodes[0].state.ints[1])  # control ticks per output row
    samples = [([], [], []) for _ in episodes]

    def sample():
        for episode, (deflection, eccentricity, penetration) in zip(episodes, samples):
            if episode.done:
                continue
            system, x, v = episode.system, episode.state.x, episode.state.v
            n_link = system.parameters.chain.parent.shape[0]
            rev, ecc = system.parameters.rev_index, system.parameters.ecc_index
            deflection.append(x[n_link:n_link + N_JOINTS] - x[rev])
            e = np.zeros(N_JOINTS)
            for j in range(N_JOINTS):
                if ecc[j, 0] >= 0:
                    e[j] = math.hypot(x[ecc[j, 0]], x[ecc[j, 1]])
            eccentricity.append(e)
            penetration.append(np.maximum(contact_state(system, x, v)[:, 2], 0.0) if read_penetration
                               else np.zeros(N_JOINTS))

    # The typed Lists are built once: `run_episodes` rebuilds them per call, ~3 ms, which would
    # dominate thousands of one-row segments. They hold the episodes' own arrays, advanced in place.
    systems = typed.List([e.system for e in episodes])
    nominals = typed.List([e.nominal for e in episodes])
    states = typed.List([e.state for e in episodes])
    controller_gains = np.ascontiguousarray(np.stack([e.gains for e in episodes]))
    read_penetration = penetration
    for tick in range(0, n_ticks + 1, stride * sample_every):
        advance_loops(systems, nominals, controller_gains, pid, pid_on, states,
                      np.full(len(episodes), tick, dtype=np.int64))
        sample()
    run_episodes(episodes, pid, pid_on)
    runs = []
    for (label, scenario, gains), episode, arrays in zip(cases, episodes, samples):
        traj = trajectory(episode)
        k = -(-len(traj.t) // sample_every)  # the rows read of the trajectory's rows
        runs.append(RecordedRun(label, scenario, gains, traj, *(np.array(a)[:k] for a in arrays)))
    return runs


# --------------------------------------------------------------- analysis
def post_impact(traj, scenario) -> np.ndarray:
    """Mask of the samples at or after the impact."""
    return traj.t >= scenario.impact_time_s - 1e-9 * max(1.0, scenario.impact_time_s)


def torque_amplitudes_nmm(run: RecordedRun) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per joint [N·mm]: half peak-to-peak of e_τ over [t_impact, T]; of e_τ high-passed above
    5 Hz (the vibration part, the slow tracking part removed) over the same window; and of the
    high-passed e_τ before the impact, over [ramp end, t_impact) (the chatter the impact adds to)."""
    from ..task.metrics import torque_ripple, vibration_envelope

    traj = run.trajectory
    error = traj.spring_torque - traj.tau_pre
    ripple, _ = torque_ripple(error, traj.t, run.scenario.impact_time_s)
    vibration, _ = vibration_envelope(error, traj.t)
    window = post_impact(traj, run.scenario)
    vib = 0.5 * (vibration[window].max(axis=0) - vibration[window].min(axis=0))
    quiet = (traj.t >= run.scenario.ramp_s) & ~window
    pre = 0.5 * (vibration[quiet].max(axis=0) - vibration[quiet].min(axis=0))
    return 1e3 * ripple, 1e3 * vib, 1e3 * pre


def deviation_mm(run: RecordedRun, reference: RecordedRun) -> np.ndarray:
    """Tool deviation from the reference run (k, 3) [mm]."""
    k = min(len(run.trajectory.t), len(reference.trajectory.t))
    return 1e3 * (run.trajectory.tool_position[:k] - reference.trajectory.tool_position[:k])
