"""Open-loop simulation of the plant under given motor voltages or torques."""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from ..dynamics.arm_system import (TORQUE_INPUT, VOLTAGE_INPUT, contact_state, make_arm_system, tool_position,
                                   spring_torque)
from ..integrators.genalpha import (N_STATS, STAT_NEWTON_ITERATIONS, STAT_REJECTED, STAT_STEPS, advance,
                                   initial_acceleration, make_newton_cache)
from .initial import seated_state
from .stepping import StepControl, positive_period, whole_multiple


@dataclass
class Trajectory:
    """Decimated simulation output. Angles [rad], eccentricities [m], currents [A],
    torques [N·m], forces [N]. Per-sample arrays have the time axis first.

    contact_events: onsets per joint (6,); contact_onsets: one row per onset,
    (time [s], joint index 0-5, latched approach speed [m/s]), the first 4096.
    """

    t: np.ndarray
    q: np.ndarray
    q_dot: np.ndarray
    eccentricity: np.ndarray
    theta: np.ndarray
    theta_dot: np.ndarray
    current: np.ndarray
    spring_torque: np.ndarray
    normal_force: np.ndarray
    friction_force: np.ndarray
    penetration: np.ndarray
    tool_position: np.ndarray
    contact_events: np.ndarray
    contact_onsets: np.ndarray
    peak_contact_force: np.ndarray
    steps: int
    rejected_steps: int
    newton_iterations: int
    failed: bool
    wall_s: float
    x: np.ndarray = field(repr=False, default=None)
    v: np.ndarray = field(repr=False, default=None)


@njit(cache=True)
def _record(system, x, v, n_link, row, t, times, xs, vs, taus, contacts, tools):
    times[row] = t
    xs[row] = x
    vs[row] = v
    taus[row] = spring_torque(system, x, v)
    contacts[row] = contact_state(system, x, v)
    tools[row] = tool_position(system, x)


@njit(cache=True)
def run_open_loop(system, coeffs, x, v, inputs, units_per_tick, unit, ticks_per_output, max_level,
                  error_atol, newton_tol, max_newton):
    """Compiled loop: zero-order-hold inputs per control tick, recorded every ticks_per_output."""
    n = x.shape[0]
    n_link = system.parameters.chain.parent.shape[0]
    n_ticks = inputs.shape[0]
    n_out = n_ticks // ticks_per_output + 1
    times = np.zeros(n_out)
    xs = np.zeros((n_out, n))
    vs = np.zeros((n_out, n))
    taus = np.zeros((n_out, 6))
    contacts = np.zeros((n_out, 6, 4))
    tools = np.zeros((n_out, 3))
    system.inputs.command[:] = inputs[0]
    acc = initial_acceleration(system, 0.0, x, v)
    a_var = acc.copy()
    stats = np.zeros(N_STATS, dtype=np.int64)
    cache = make_newton_cache(n, system.parameters.rev_index)  # its drive rows are condensed (drive_links)
    _record(system, x, v, n_link, 0, 0.0, times, xs, vs, taus, contacts, tools)
    row = 1
    level = 0
    failed = False
    for tick in range(n_ticks):
        # Through the system: a local alias of the command array makes this loop ~10% slower.
        system.inputs.command[:] = inputs[tick]
        level = advance(system, coeffs, x, v, acc, a_var, tick * units_per_tick * unit, units_per_tick, unit,
                        level, max_level, error_atol, newton_tol, max_newton, stats, cache)
        if level < 0:
            failed = True
            break
        if (tick + 1) % ticks_per_output == 0:
            _record(system, x, v, n_link, row, (tick + 1) * units_per_tick * unit, times, xs, vs, taus,
                    contacts, tools)
            row += 1
    return times[:row], xs[:row], vs[:row], taus[:row], contacts[:row], tools[:row], stats, failed


def _checked_state(initial_state, n: int):
    try:
        x, v = (np.array(part, dtype=float) for part in initial_state)
    except (TypeError, ValueError):
        raise ValueError("initial_state must be a pair (x, v) of float arrays") from None
    if x.shape != (n,) or v.shape != (n,):
        raise ValueError(f"initial_state: x and v must have shape ({n},), got {x.shape} and {v.shape}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(v))):
        raise ValueError("initial_state contains non-finite values")
    return x, v


def _real_array(value, name: str, expected: str) -> np.ndarray:
    """A float array from numbers (not booleans, strings or ragged lists), or a ValueError naming `name`."""
    try:
        raw = np.asarray(value)
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected {expected}, got {value!r}") from None
    if raw.dtype.kind not in "iuf":
        raise ValueError(f"{name}: expected {expected}, got {value!r}")
    return array


def _checked_inputs(given, name: str, n_ticks: int) -> np.ndarray:
    """Motor inputs (n_ticks, 6) from (6,) held or one row per control tick; ValueError naming `name`."""
    inputs = _real_array(given, name, f"6 numbers or an ({n_ticks}, 6) array")
    if inputs.shape == (6,):
        inputs = np.tile(inputs, (n_ticks, 1))
    if inputs.shape != (n_ticks, 6):
        raise ValueError(f"{name}: input must have shape (6,) or ({n_ticks}, 6), got {inputs.shape}")
    if not np.all(np.isfinite(inputs)):
        raise ValueError(f"{name}: input contains non-finite values")
    return inputs


def _checked_impact(impact):
    """None, or (t_start [s], duration [s], peak [N], direction (3,)) as floats; ValueError naming `impact`."""
    if impact is None:
        return None
    shape = "(t_start [s], duration [s], peak [N], direction (3,))"
    if isinstance(impact, (str, bytes)):
        raise ValueError(f"impact: expected None or {shape}, got {impact!r}")
    try:
        t_start, duration, peak, direction = impact
    except (TypeError, ValueError):
        raise ValueError(f"impact: expected None or {shape}, got {impact!r}") from None
    numbers = []
    for name, value in (("t_start", t_start), ("duration", duration), ("peak", peak)):
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise ValueError(f"impact: {name} must be a number, got {value!r}")
        numbers.append(float(value))
    direction = _real_array(direction, "impact", "a direction of 3 numbers")
    return (*numbers, direction)


def _check_arm(arm) -> None:
    from ..model import ArmModel

    if isinstance(arm, ArmModel):
        return
    hint = " (call it: paper_arm())" if callable(arm) else ""
    raise ValueError(f"arm: expected an ArmModel{hint}, got {getattr(arm, '__name__', type(arm).__name__)!r}")


def simulate_open_loop(arm, duration: float, voltage=None, torque=None, q0=None, control_period: float = 1e-3,
                       output_period: float | None = None, impact=None, step: StepControl | None = None,
                       initial_state=None) -> Trajectory:
    """Run the plant open loop.

    voltage / torque: None (hold the initial pose's gravity load), an array
    (6,) held constant, or (n_ticks, 6), one row per control period (ZOH).
    Exactly one of voltage / torque selects the input mode (default voltage).
    impact: None or (t_start [s], duration [s], peak [N], direction (3,)).
    duration and output_period (default: control_period) must be whole
    multiples of control_period.
    The run starts at rest at q0 with the journals seated (`seated_state`),
    unless initial_state = (x, v) is given.
    """
    _check_arm(arm)
    if step is None:
        step = StepControl()
    elif not isinstance(step, StepControl):
        raise ValueError(f"step: expected a StepControl or None, got {type(step).__name__}")
    if voltage is not None and torque is not None:
        raise ValueError("give either voltage or torque, not both")
    control_period = positive_period(control_period, "control_period")
    n_ticks = whole_multiple(duration, control_period, "duration", "control_period")
    if output_period is None:
        output_period = control_period
    ticks_per_output = whole_multiple(output_period, control_period, "output_period", "control_period")
    mode = TORQUE_INPUT if torque is not None else VOLTAGE_INPUT
    input_name = "torque" if mode == TORQUE_INPUT else "voltage"
    given = torque if mode == TORQUE_INPUT else voltage
    inputs = None if given is None else _checked_inputs(given, input_name, n_ticks)
    impact = _checked_impact(impact)
    q0 = None if q0 is None else _real_array(q0, "q0", "6 finite joint angles [rad]")
    system = make_arm_system(arm, mode, impact)
    x, v, hold_voltage, hold_torque = seated_state(arm, q0, system)
    if initial_state is not None:
        x, v = _checked_state(initial_state, x.shape[0])
    if inputs is None:
        inputs = np.tile(hold_voltage, (n_ticks, 1))
    if mode == VOLTAGE_INPUT:
        inputs = np.clip(inputs, -arm.voltage_limit, arm.voltage_limit)
    units_per_tick, unit = step.units_per_period(control_period)
    started = time.perf_counter()
    times, xs, vs, taus, contacts, tools, stats, failed = run_open_loop(
        system, step.coefficient_array(), x.copy(), v.copy(), inputs, units_per_tick, unit, ticks_per_output,
        step.max_level, step.error_weights(system), step.newton_tol, step.max_newton)
    wall = time.perf_counter() - started
    parameters, latches = system.parameters, system.latches
    n_link = parameters.chain.parent.shape[0]
    ecc = np.zeros((len(times), 6, 2))
    for j in range(6):
        if parameters.ecc_index[j, 0] >= 0:
            ecc[:, j, :] = xs[:, parameters.ecc_index[j]]
    return Trajectory(
        t=times, q=xs[:, parameters.rev_index], q_dot=vs[:, parameters.rev_index], eccentricity=ecc,
        theta=xs[:, n_link:n_link + 6], theta_dot=vs[:, n_link:n_link + 6], current=vs[:, n_link + 6:],
        spring_torque=taus, normal_force=contacts[:, :, 0], friction_force=contacts[:, :, 1],
        penetration=contacts[:, :, 2], tool_position=tools, contact_events=latches.contact_events.copy(),
        contact_onsets=latches.event_log[:min(int(latches.event_count[0]), latches.event_log.shape[0])].copy(),
        peak_contact_force=latches.peak_force.copy(), steps=int(stats[STAT_STEPS]),
        rejected_steps=int(stats[STAT_REJECTED]), newton_iterations=int(stats[STAT_NEWTON_ITERATIONS]),
        failed=bool(failed), wall_s=wall, x=xs, v=vs)
