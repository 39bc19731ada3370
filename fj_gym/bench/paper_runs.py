"""Simulated runs of the paper comparison (`fj-bench paper`): the recorded closed-loop runs behind
Fig 3/9/10 and Table 4, what is measured on them, and the paper-settings AFSA run of Fig 7.

`fj_gym.bench.paper_plots` draws them and `fj_gym.bench.paper` writes the files and the README.
"""
from __future__ import annotations

import importlib
import math
import time
from dataclasses import dataclass

import numpy as np

from ..constants import N_JOINTS, PAPER_GAINS

#: Prey tries per behaviour. The paper does not give it; the MATLAB reference's 100 makes one generation cost
#: up to ~10,000 evaluations (1,000 did not finish generation 1 here), so a few generations need fewer tries.
DEFAULT_AFSA_TRIES = 3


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


def run_recorded(cases, controller=None) -> list[RecordedRun]:
    """Simulate (label, scenario, pid_gains or None) cases in one batch, tick by tick.

    controller: the `ControllerGains` of every case (None: the default; e.g. the paper's PID form,
    `pid_form="raw", pid_reference="pre"`).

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
            penetration.append(np.maximum(contact_state(system, x, v)[:, 2], 0.0))

    # The typed Lists are built once: `run_episodes` rebuilds them per call, ~3 ms, which would
    # dominate thousands of one-row segments. They hold the episodes' own arrays, advanced in place.
    systems = typed.List([e.system for e in episodes])
    nominals = typed.List([e.nominal for e in episodes])
    states = typed.List([e.state for e in episodes])
    controller_gains = np.ascontiguousarray(np.stack([e.gains for e in episodes]))
    for tick in range(0, n_ticks + 1, stride):
        advance_loops(systems, nominals, controller_gains, pid, pid_on, states,
                      np.full(len(episodes), tick, dtype=np.int64))
        sample()
    run_episodes(episodes, pid, pid_on)
    runs = []
    for (label, scenario, gains), episode, arrays in zip(cases, episodes, samples):
        traj = trajectory(episode)
        k = len(traj.t)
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


# ------------------------------------------------------------------- AFSA
def run_afsa(scenario_name: str, budget: int, seed: int = 0, try_number: int = DEFAULT_AFSA_TRIES,
             pid_form: str | None = None, pid_reference: str | None = None) -> dict:
    """An AFSA run with the paper's settings (50 fish, visual 1, step 0.1; `try_number` prey tries) on the
    single-scenario objective (`scenario_set=None`), the controller's PID in `pid_form` and
    `pid_reference` (the env keywords; None: the env's default).

    Returns {"history": [{generation, evaluations, best_cost}], "best_gains", "best_cost",
    "paper_gains_cost", "wall_s"}; history has one row per tell (the last row of each generation
    is its best-so-far).
    """
    import fj_gym
    from optimizers import make

    env = {"scenario": scenario_name}
    env.update({key: value for key, value in (("pid_form", pid_form), ("pid_reference", pid_reference))
                if value is not None})
    problem = fj_gym.TuningProblem(env, budget=budget, seed=seed, scenario_set=None)
    tuner = make("afsa", bounds=problem.bounds, seed=seed, budget=budget, try_number=try_number)
    started = time.perf_counter()
    history, best_cost, best_gains = [], math.inf, None
    try:
        while not tuner.stop():
            remaining = problem.budget - problem.evaluations
            if remaining <= 0:
                break
            batch = tuner.ask()
            if batch.shape[0] == 0:
                break
            generation = int(tuner.generation)  # the batch's own generation: tell() may start the next
            keep = min(batch.shape[0], remaining)  # every new point is charged once; never overspend
            costs, _ = problem.evaluate(batch[:keep])
            tuner.tell(batch[:keep], costs)
            row = int(np.argmin(costs))
            if costs[row] < best_cost:
                best_cost, best_gains = float(costs[row]), batch[row].copy()
            history.append({"generation": generation, "evaluations": int(problem.evaluations),
                            "best_cost": best_cost})
            if keep < batch.shape[0]:
                break
        wall = time.perf_counter() - started
    finally:
        tuner.close()
    # J of the paper's gains on the same single scenario (a fresh problem: no budget is charged above)
    reference = fj_gym.TuningProblem(env, budget=2, seed=seed, scenario_set=None)
    costs, _ = reference.evaluate(np.array([PAPER_GAINS, np.zeros(3)], dtype=float))
    reference.close()
    problem.close()
    return {"history": history, "best_gains": best_gains, "best_cost": best_cost, "paper_gains_cost": float(costs[0]),
            "zero_gains_cost": float(costs[1]), "wall_s": wall, "budget": budget,
            "try_number": try_number}
