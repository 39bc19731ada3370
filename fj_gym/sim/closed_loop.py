"""The closed loop: plant + adaptive backstepping + PID, compiled end to end.

The core is `advance_loop(system, nominal, gains, pid, pid_on, state, tick_end)`, a
function of plain arrays only (Brax style): it advances one episode's `LoopState`
in place up to a control tick, so an episode can run whole (tuning) or segment
by segment with new PID gains per segment (scheduling). `advance_loops` runs a
batch of them over the cores with numba prange; `run_episodes` is its Python
entry and `simulate_closed_loop` the one-episode convenience wrapper.
"""
from __future__ import annotations

import time
from collections import namedtuple
from dataclasses import dataclass

import numba
import numpy as np
from numba import njit, prange, typed

from ..control.backstepping import (DIAG_BARRIER, DIAG_W1, DIAG_W2, N_DIAGNOSTICS, ControllerGains, controller_step,
                                    initial_controller_state, make_nominal_model)
from ..dynamics.arm_system import (VOLTAGE_INPUT, drive_links, make_arm_system, normal_forces_into, spring_torque,
                                   tool_position)
from ..integrators.genalpha import (INFO_FACTORIZATIONS, N_STATS, STAT_NEWTON_ITERATIONS, STAT_REJECTED,
                                   STAT_RESCUED, STAT_STEPS, advance, initial_acceleration, make_newton_cache)
from .initial import seated_state
from .stepping import StepControl, positive_period, whole_multiple

DIVERGENCE_LIMIT_RAD = 1.0  # |q − x_d| beyond this ends the episode as diverged
BARRIER_BREACH_TICKS = 100  # a barrier violated this many ticks in a row is unrecoverable
WEIGHT_LIMIT = 1e8          # an RBF weight norm beyond this is an exploding adaptation


@dataclass
class ClosedLoopTrajectory:
    """Decimated closed-loop output (time axis first). Units: rad, rad/s, N·m, V, A, N, m.

    diagnostics columns (DIAG_* of control.backstepping): ‖z₁‖ [rad], ‖z₂‖ [rad/s], ‖z₃‖ [A], V [-], ‖Ŵ₁‖,
    ‖Ŵ₂‖, barrier flag.
    diverged_cause: why a diverged run ended, one of DIVERGENCE_CAUSES ("" if it did not).
    steps, rejected_steps, newton_iterations, factorizations: the integrator's work; rescued_steps:
    finest steps whose Newton iteration failed and that the failure path (`rescue_step`) finished.
    """

    t: np.ndarray
    q: np.ndarray
    q_dot: np.ndarray
    x_d: np.ndarray
    spring_torque: np.ndarray
    tau_pre: np.ndarray
    voltage: np.ndarray
    current: np.ndarray
    normal_force: np.ndarray
    tool_position: np.ndarray
    diagnostics: np.ndarray
    contact_events: np.ndarray
    contact_onsets: np.ndarray
    peak_contact_force: np.ndarray
    barrier_violations: int
    diverged: bool
    diverged_at_s: float
    diverged_cause: str
    steps: int
    rejected_steps: int
    wall_s: float
    newton_iterations: int = 0
    factorizations: int = 0
    rescued_steps: int = 0


# Integer counters of a LoopState: next tick to run, output rows written, step-control level,
# consecutive barrier-breach ticks, status (RUNNING / FINISHED / DIVERGED), divergence cause.
TICK, ROW, LEVEL, BREACH, STATUS, CAUSE = 0, 1, 2, 3, 4, 5
RUNNING, FINISHED, DIVERGED = 0, 1, 2
# Why a DIVERGED episode ended (counters[CAUSE]); DIVERGENCE_CAUSES[code] says it in words.
NO_CAUSE, NON_FINITE, TRACKING_LIMIT, BARRIER_BREACH, EXPLODING_WEIGHTS, INTEGRATOR_FAILURE = range(6)
DIVERGENCE_CAUSES = ("", "non-finite state or command", "tracking error beyond the divergence limit",
                     "barrier breach", "exploding RBF weights",
                     "integrator failure: Newton did not converge at the finest step, or the state became "
                     "non-finite")


def is_integrator_failure(reason: str) -> bool:
    """Whether a run's diverged reason (an episode's ``diverged_reason``) names an integrator failure."""
    return DIVERGENCE_CAUSES[INTEGRATOR_FAILURE] in reason


# Float settings of a LoopState: control period [s], finest step [s], Newton tolerance, divergence limit [rad],
# diverged-at time [s] (−1 while not diverged).
DT, UNIT, NEWTON_TOL, DIVERGENCE, DIVERGED_AT = 0, 1, 2, 3, 4
# Integer settings: finest steps per tick, ticks per output row, finest level, Newton iterations.
UNITS_PER_TICK, TICKS_PER_OUTPUT, MAX_LEVEL, MAX_NEWTON = 0, 1, 2, 3

LoopState = namedtuple("LoopState", [
    "x", "v", "acc", "a_var", "controller", "newton_cache", "stats", "counters", "reals", "ints",
    "coeffs", "error_atol", "xd", "xd_dot", "xd_ddot", "tau_pre", "voltage", "diag",
    "out_t", "out_q", "out_q_dot", "out_tau", "out_voltage", "out_current", "out_force", "out_tool", "out_diag",
    "out_rows",
])
LoopState.__doc__ = """Everything one closed-loop episode carries between segments, as plain arrays.

`advance_loop(system, nominal, gains, pid, pid_on, state, tick_end)`, a compiled function of plain
arrays, advances it in place; the output buffers (out_*) are preallocated for the whole episode and
filled as rows are reached."""


@njit(cache=True)
def advance_loop(system, nominal, gains, pid_gains, pid_on, state, tick_end):
    """Run control ticks state.counters[TICK] … tick_end − 1 (ZOH voltages), recording output rows.

    The last reference sample (tick n_ticks) is only controlled and recorded, then the episode is
    FINISHED. The episode ends early as DIVERGED on a non-finite state or command, a tracking error
    beyond the divergence limit [rad], a barrier breach lasting BARRIER_BREACH_TICKS ticks, exploding
    RBF weights, or an integrator failure. Returns the status.
    """
    counters = state.counters
    if counters[STATUS] != RUNNING:
        return counters[STATUS]
    x, v, acc, a_var = state.x, state.v, state.acc, state.a_var
    xd, voltage, diag = state.xd, state.voltage, state.diag
    dt = state.reals[DT]
    unit = state.reals[UNIT]
    units_per_tick = state.ints[UNITS_PER_TICK]
    ticks_per_output = state.ints[TICKS_PER_OUTPUT]
    n_link = system.parameters.chain.parent.shape[0]
    rev = system.parameters.rev_index
    n_ticks = xd.shape[0] - 1
    last = min(tick_end, n_ticks + 1)
    for tick in range(counters[TICK], last):
        q = x[rev]
        qd = v[rev]
        current = v[n_link + 6:]
        tau_s = spring_torque(system, x, v)
        controller_step(nominal, gains, pid_gains, state.controller, dt, q, qd, current, tau_s, xd[tick],
                        state.xd_dot[tick], state.xd_ddot[tick], state.tau_pre[tick], pid_on, voltage, diag)
        if tick % ticks_per_output == 0:
            row = counters[ROW]
            state.out_t[row] = tick * dt
            state.out_q[row] = q
            state.out_q_dot[row] = qd
            state.out_tau[row] = tau_s
            state.out_voltage[row] = voltage
            state.out_current[row] = current
            normal_forces_into(system, x, v, state.out_force[row])
            state.out_tool[row] = tool_position(system, x)
            state.out_diag[row] = diag
            state.out_rows[row] = tick
            counters[ROW] = row + 1
        if tick == n_ticks:
            counters[TICK] = tick + 1
            counters[STATUS] = FINISHED
            return FINISHED
        finite = True
        worst = 0.0
        for j in range(6):
            err = abs(q[j] - xd[tick, j])
            if not np.isfinite(err) or not np.isfinite(voltage[j]):
                finite = False
            elif err > worst:
                worst = err
        counters[BREACH] = counters[BREACH] + 1 if diag[DIAG_BARRIER] > 0.0 else 0
        weights_ok = diag[DIAG_W1] <= WEIGHT_LIMIT and diag[DIAG_W2] <= WEIGHT_LIMIT  # False for NaN too
        if not finite:
            return _diverge(state, tick * dt, NON_FINITE)
        if worst > state.reals[DIVERGENCE]:
            return _diverge(state, tick * dt, TRACKING_LIMIT)
        if counters[BREACH] >= BARRIER_BREACH_TICKS:
            return _diverge(state, tick * dt, BARRIER_BREACH)
        if not weights_ok:
            return _diverge(state, tick * dt, EXPLODING_WEIGHTS)
        system.inputs.command[:] = voltage
        if tick == 0:
            acc[:] = initial_acceleration(system, 0.0, x, v)
            a_var[:] = acc
        level = advance(system, state.coeffs, x, v, acc, a_var, tick * units_per_tick * unit, units_per_tick,
                        unit, counters[LEVEL], state.ints[MAX_LEVEL], state.error_atol, state.reals[NEWTON_TOL],
                        state.ints[MAX_NEWTON], state.stats, state.newton_cache)
        if level < 0:
            return _diverge(state, (tick + 1) * dt, INTEGRATOR_FAILURE)
        counters[LEVEL] = level
        counters[TICK] = tick + 1
    return counters[STATUS]


@njit(cache=True)
def _diverge(state, t, cause):
    state.counters[STATUS] = DIVERGED
    state.counters[CAUSE] = cause
    state.reals[DIVERGED_AT] = t
    return DIVERGED


@njit(cache=True, parallel=True)
def advance_loops(systems, nominals, gains, pid_gains, pid_on, states, tick_end):
    """`advance_loop` for a batch, one episode per thread (numba prange).

    systems, nominals, states: typed Lists; gains (N, n_gains); pid_gains (N, 6, 3); pid_on (N,) bool;
    tick_end (N,) int. Each episode touches only its own arrays, so the result is bitwise the same as
    running them one by one."""
    for i in prange(len(states)):
        k = np.int64(i)  # typed-List indices are signed
        advance_loop(systems[k], nominals[k], gains[k], pid_gains[k], pid_on[k], states[k], tick_end[k])


def pid_gain_matrix(pid_gains) -> np.ndarray:
    """(3,) shared [Kp, Ki, Kd] or (6, 3) per joint → (6, 3); validated finite."""
    gains = np.asarray(pid_gains, dtype=float)
    if gains.shape == (3,):
        gains = np.tile(gains, (6, 1))
    elif gains.shape == (18,):
        gains = gains.reshape(6, 3)
    if gains.shape != (6, 3):
        raise ValueError(f"PID gains must have shape (3,), (18,) or (6, 3), got {np.shape(pid_gains)}")
    if not np.all(np.isfinite(gains)):
        raise ValueError(f"PID gains must be finite, got {pid_gains!r}")
    return gains


@dataclass
class Episode:
    """One closed-loop episode: the plant system, the controller's nominal model, the controller
    settings array and the LoopState. Advance it (alone or batched) with `run_episodes`."""

    system: object
    nominal: object
    gains: np.ndarray
    state: LoopState

    @property
    def n_ticks(self) -> int:
        return int(self.state.xd.shape[0] - 1)

    @property
    def tick(self) -> int:
        """Next control tick to run."""
        return int(self.state.counters[TICK])

    @property
    def status(self) -> int:
        return int(self.state.counters[STATUS])

    @property
    def done(self) -> bool:
        return self.status != RUNNING

    @property
    def rows(self) -> int:
        return int(self.state.counters[ROW])

    @property
    def diverged(self) -> bool:
        return self.status == DIVERGED

    def copy(self) -> "Episode":
        """An independent episode in the same state: every writable array is copied (dtype, shape
        and memory order kept, so numba sees the same types); read-only arrays are shared."""
        return Episode(_copied(self.system), _copied(self.nominal), self.gains.copy(), _copied(self.state))

    @property
    def diverged_at_s(self) -> float:
        """Time the episode ended as diverged [s], −1 otherwise."""
        return float(self.state.reals[DIVERGED_AT])

    @property
    def diverged_cause(self) -> str:
        """Why the episode ended as diverged (one of DIVERGENCE_CAUSES), "" otherwise."""
        return DIVERGENCE_CAUSES[int(self.state.counters[CAUSE])] if self.diverged else ""


def _copied(value):
    """`value` with its writable arrays copied, recursing into (named) tuples."""
    if isinstance(value, np.ndarray):
        return value.copy(order="K") if value.flags.writeable else value
    if isinstance(value, tuple):
        items = [_copied(item) for item in value]
        return type(value)(*items) if hasattr(value, "_fields") else tuple(items)
    return value


def make_episode(plant_arm, nominal_arm, reference, q0, gains: ControllerGains | None = None, impact=None,
                 step: StepControl | None = None, output_period: float = 1e-3,
                 control_period: float = 1e-3) -> Episode:
    """Build an episode at tick 0, journals seated (see `seated_state`).

    reference: object with arrays xd, xd_dot, xd_ddot, tau_pre of shape (n_ticks + 1, 6), sampled at
    the control period [s]; output rows are recorded every output_period [s].
    """
    gains = gains or ControllerGains()
    step = step or StepControl()
    system = make_arm_system(plant_arm, VOLTAGE_INPUT, impact)
    x, v, _, _ = seated_state(plant_arm, q0, system)
    control_period = positive_period(control_period, "control_period")
    units_per_tick, unit = step.units_per_period(control_period)
    ticks_per_output = whole_multiple(output_period, control_period, "output_period", "control_period")
    # Own writable copies: numba types read-only arrays apart, and a pickled episode comes back writable.
    arrays = [np.array(getattr(reference, name), dtype=float, order="C")
              for name in ("xd", "xd_dot", "xd_ddot", "tau_pre")]
    n_ticks = arrays[0].shape[0] - 1
    if n_ticks < 1 or any(a.shape != (n_ticks + 1, 6) for a in arrays):
        raise ValueError(f"reference arrays must all have shape (n_ticks + 1, 6) with n_ticks >= 1, got "
                         f"{[a.shape for a in arrays]}")
    n_out = n_ticks // ticks_per_output + 1
    n = x.shape[0]
    state = LoopState(
        x=x.copy(), v=v.copy(), acc=np.zeros(n), a_var=np.zeros(n), controller=initial_controller_state(),
        newton_cache=make_newton_cache(n, drive_links(system)), stats=np.zeros(N_STATS, dtype=np.int64),
        counters=np.zeros(6, dtype=np.int64), reals=np.array([control_period, unit, step.newton_tol,
                                                                DIVERGENCE_LIMIT_RAD, -1.0]),
        ints=np.array([units_per_tick, ticks_per_output, step.max_level, step.max_newton], dtype=np.int64),
        coeffs=step.coefficient_array(), error_atol=step.error_weights(system), xd=arrays[0], xd_dot=arrays[1],
        xd_ddot=arrays[2], tau_pre=arrays[3], voltage=np.zeros(6), diag=np.zeros(N_DIAGNOSTICS),
        out_t=np.zeros(n_out), out_q=np.zeros((n_out, 6)), out_q_dot=np.zeros((n_out, 6)),
        out_tau=np.zeros((n_out, 6)), out_voltage=np.zeros((n_out, 6)), out_current=np.zeros((n_out, 6)),
        out_force=np.zeros((n_out, 6)), out_tool=np.zeros((n_out, 3)), out_diag=np.zeros((n_out, N_DIAGNOSTICS)),
        out_rows=np.zeros(n_out, dtype=np.int64))
    return Episode(system, make_nominal_model(nominal_arm), gains.array(), state)


#: (members, systems, nominals, states) of the last `run_episodes` call, see `_loop_lists`
_LAST_LOOP_LISTS: tuple | None = None


def _loop_lists(episodes) -> tuple:
    """Typed lists of the episodes' systems, nominal models and loop states.

    Numba types each item of a typed list it is given from Python, and an arm system is a tuple
    of dozens of arrays: about a millisecond an item. A scheduling-mode env advances the same
    episodes segment after segment, so the lists of the last call are kept and reused while the
    same objects come back (checked by identity; the lists hold the same arrays, so the result is
    bit-identical to lists built anew).
    """
    global _LAST_LOOP_LISTS
    members = tuple((e.system, e.nominal, e.state) for e in episodes)
    last = _LAST_LOOP_LISTS
    if last is not None and len(last[0]) == len(members) and all(
            a is x and b is y and c is z for (a, b, c), (x, y, z) in zip(last[0], members)):
        return last[1:]
    lists = tuple(_typed_list([member[k] for member in members]) for k in range(3))
    _LAST_LOOP_LISTS = (members, *lists)
    return lists


def _typed_list(items: list) -> typed.List:
    """`typed.List(items)` built by cached compiled functions.

    `typed.List`'s own methods are compiled anew in every process for each item type, about 4 s
    for the three types here; these two are compiled once and loaded from numba's cache.
    """
    result = _list_of_one(items[0])
    for item in items[1:]:
        _append_to_list(result, item)
    return result


@njit(cache=True)
def _list_of_one(item):
    result = typed.List()
    result.append(item)
    return result


@njit(cache=True)
def _append_to_list(items, item):
    items.append(item)


def run_episodes(episodes, pid_gains, pid_on, tick_end=None) -> float:
    """Advance every episode to its tick_end (default: the end) in one compiled, thread-parallel call.

    pid_gains: (N, 6, 3) gain matrices (see `pid_gain_matrix`); pid_on: (N,) bools; tick_end: None,
    an int, or (N,) ints. Episodes already finished or diverged are left as they are. Returns the
    wall time of the call [s].
    """
    count = len(episodes)
    if count == 0:
        return 0.0
    pid = np.ascontiguousarray(pid_gains, dtype=float).reshape(count, 6, 3)
    on = np.ascontiguousarray(pid_on, dtype=np.bool_).reshape(count)
    if tick_end is None:
        ends = np.array([e.n_ticks + 1 for e in episodes], dtype=np.int64)
    else:
        ends = np.broadcast_to(np.asarray(tick_end, dtype=np.int64), (count,)).copy()
    gains = np.ascontiguousarray(np.stack([e.gains for e in episodes]))
    systems, nominals, states = _loop_lists(episodes)
    started = time.perf_counter()
    with numba.parallel_chunksize(1):  # hand out episodes one at a time: their costs differ widely
        advance_loops(systems, nominals, gains, pid, on, states, ends)
    return time.perf_counter() - started


def trajectory(episode: Episode, wall_s: float = float("nan")) -> ClosedLoopTrajectory:
    """The decimated output recorded so far, as a ClosedLoopTrajectory (copies)."""
    state, system = episode.state, episode.system
    row = episode.rows
    rows = state.out_rows[:row].copy()
    latches = system.latches
    count = min(int(latches.event_count[0]), latches.event_log.shape[0])
    diags = state.out_diag[:row].copy()
    return ClosedLoopTrajectory(
        t=state.out_t[:row].copy(), q=state.out_q[:row].copy(), q_dot=state.out_q_dot[:row].copy(),
        x_d=state.xd[rows], spring_torque=state.out_tau[:row].copy(), tau_pre=state.tau_pre[rows],
        voltage=state.out_voltage[:row].copy(), current=state.out_current[:row].copy(),
        normal_force=state.out_force[:row].copy(), tool_position=state.out_tool[:row].copy(), diagnostics=diags,
        contact_events=latches.contact_events.copy(), contact_onsets=latches.event_log[:count].copy(),
        peak_contact_force=latches.peak_force.copy(), barrier_violations=int(diags[:, DIAG_BARRIER].sum()),
        diverged=episode.diverged, diverged_at_s=episode.diverged_at_s, diverged_cause=episode.diverged_cause,
        steps=int(state.stats[STAT_STEPS]), rejected_steps=int(state.stats[STAT_REJECTED]), wall_s=wall_s,
        newton_iterations=int(state.stats[STAT_NEWTON_ITERATIONS]),
        factorizations=int(state.newton_cache.info[INFO_FACTORIZATIONS]), rescued_steps=int(state.stats[STAT_RESCUED]))


def simulate_closed_loop(plant_arm, nominal_arm, reference, q0, pid_gains=None, gains: ControllerGains | None = None,
                         impact=None, step: StepControl | None = None, output_period: float = 1e-3,
                         control_period: float = 1e-3) -> ClosedLoopTrajectory:
    """Run one closed-loop episode to its end (see `make_episode`). pid_gains None runs without the PID loop."""
    pid_on = pid_gains is not None
    pid = pid_gain_matrix(pid_gains) if pid_on else np.zeros((6, 3))
    episode = make_episode(plant_arm, nominal_arm, reference, q0, gains, impact, step, output_period,
                           control_period)
    wall = run_episodes([episode], pid[None], [pid_on])
    return trajectory(episode, wall)
