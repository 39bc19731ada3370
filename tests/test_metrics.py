"""Metrics and cost of SPEC §4 on synthetic signals with known answers."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fj_gym.task.metrics import (
    COST_CAP,
    SATURATION_SPAN,
    is_divergence_cost,
    saturated_cost,
    DIVERGED_SURVIVAL_CREDIT,
    SETTLING_ABSOLUTE_FLOOR_NM,
    CostWeights,
    EpisodeMetrics,
    electrical_energy,
    cost_terms,
    envelope_settling_time,
    diverged_cost,
    episode_cost,
    settling_time,
    vibration_envelope,
    tool_deviation_mm,
    torque_ripple,
    tracking_errors,
)

DT = 1e-3
T_IMP = 1.0
T_END = 4.0
N = 6


def _time(t_end: float = T_END, dt: float = DT) -> np.ndarray:
    return np.arange(int(round(t_end / dt)) + 1) * dt


def _decaying(t, amplitude, tau, omega, t_imp=T_IMP):
    s = np.clip(t - t_imp, 0.0, None)
    return np.where(t >= t_imp, amplitude * np.exp(-s / tau) * np.sin(omega * s), 0.0)


def _baseline_like(rng: np.random.Generator):
    """A plausible no-PID run: decaying sinusoids of different size per joint."""
    t = _time()
    amps = rng.uniform(1.0, 10.0, N)
    taus = rng.uniform(0.1, 0.5, N)
    omegas = 2 * np.pi * rng.uniform(5.0, 40.0, N)
    e = np.stack([_decaying(t, a, tau, w) for a, tau, w in zip(amps, taus, omegas)], axis=1)
    return e, t


# ----------------------------------------------------------------------------
# ripple
# ----------------------------------------------------------------------------
def test_ripple_of_offset_square_wave_is_half_peak_to_peak():
    t = _time()
    offsets = np.linspace(-3.0, 2.0, N)
    heights = np.array([0.5, 1.0, 2.0, 0.01, 4.0, 7.5])
    square = np.sign(np.sin(2 * np.pi * 7.0 * (t - T_IMP) + 0.1))[:, None]
    e = offsets + heights * square
    # A huge excursion before the impact must be ignored.
    e[t < T_IMP - 0.1] = 1e3
    ripple, rms = torque_ripple(e, t, T_IMP)
    np.testing.assert_allclose(ripple, heights, rtol=1e-12)
    assert ripple.shape == rms.shape == (N,)


def test_rms_of_sine_is_amplitude_over_sqrt2():
    t = np.arange(0, 3000) * DT  # 3 s, endpoint excluded: whole periods
    amps = np.arange(1.0, N + 1)
    e = amps * np.sin(2 * np.pi * 5.0 * t)[:, None]
    ripple, rms = torque_ripple(e, t, 0.0)
    np.testing.assert_allclose(rms, amps / np.sqrt(2), rtol=1e-9)
    np.testing.assert_allclose(ripple, amps, rtol=1e-6)


def test_window_includes_impact_sample_despite_rounding():
    t = np.arange(4001) * DT  # t[3000] = 3.0000000000000004 or so
    e = np.zeros((t.size, 1))
    e[3000] = 1.0
    ripple, _ = torque_ripple(e, t, 3.0)
    assert ripple[0] == 0.5


def test_window_after_log_end_raises():
    t = _time(1.0)
    with pytest.raises(ValueError, match="evaluation window"):
        torque_ripple(np.zeros((t.size, N)), t, 2.0)


def test_shape_validation():
    with pytest.raises(ValueError):
        torque_ripple(np.zeros((10, N)), np.zeros(9), 0.0)
    with pytest.raises(ValueError, match="non-decreasing"):
        torque_ripple(np.zeros((3, N)), np.array([0.0, 2.0, 1.0]), 0.0)


# ----------------------------------------------------------------------------
# settling time
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("tau,freq", [(0.2, 10.0), (0.3, 25.0), (0.15, 40.0)])
def test_settling_of_decaying_sinusoid_matches_envelope(tau, freq):
    t = _time()
    amplitude = 5.0
    omega = 2 * np.pi * freq
    e = _decaying(t, amplitude, tau, omega)[:, None] * np.ones(N)
    # Pre-impact junk must not matter.
    e[t < T_IMP - 0.01] = 50.0
    # Analytic first (largest) peak of A e^{-s/τ} sin(ωs).
    s_peak = math.atan(omega * tau) / omega
    peak = amplitude * math.exp(-s_peak / tau) * math.sin(omega * s_peak)
    band = 0.05 * peak
    s_envelope = tau * math.log(amplitude / band)  # last time the envelope exceeds the band
    settling, never = settling_time(e, t, T_IMP)
    assert not never.any()
    half_period = math.pi / omega
    assert np.all(settling <= s_envelope + 2 * DT)
    assert np.all(settling >= s_envelope - half_period - 2 * DT)


def test_settling_is_first_sample_of_final_in_band_run():
    t = np.arange(11) * 0.1  # 0.0 ... 1.0
    e = np.array([0.0, 0.0, 10.0, 0.0, 3.0, 0.2, 0.1, 0.0, 0.5, 0.0, 0.0])[:, None]
    # band = max(0.05 * 10, floor) = 0.5; last out-of-band sample is index 4 (3.0);
    # index 8 is exactly on the band, which counts as inside.
    settling, never = settling_time(e, t, 0.2)
    assert not never[0]
    assert settling[0] == pytest.approx(t[5] - 0.2)


def test_undamped_sine_never_settles():
    t = _time()
    # The log ends on a zero crossing (sin(24π) = 0): only the hold time keeps
    # those last few in-band samples from counting as "settled".
    e = 2.0 * np.sin(2 * np.pi * 3.0 * t)[:, None] * np.ones(N)
    assert abs(e[-1, 0]) < 0.1 * 2.0
    settling, never = settling_time(e, t, T_IMP)
    assert never.all()
    np.testing.assert_allclose(settling, T_END - T_IMP)
    _, never = settling_time(e, t, T_IMP, hold_time=0.0)
    assert not never.any()


def test_hold_time():
    t = _time()
    e = np.zeros((t.size, 1))
    e[(t >= T_IMP) & (t < T_END - 0.02)] = 1.0  # back in band 20 ms before the end
    e[t >= T_END - 0.02] = 0.0
    e[0] = 1.0  # before the impact: ignored
    settling, never = settling_time(e, t, T_IMP)
    assert never[0] and settling[0] == pytest.approx(T_END - T_IMP)
    settling, never = settling_time(e, t, T_IMP, hold_time=0.02)
    assert not never[0] and settling[0] == pytest.approx(T_END - T_IMP - 0.02)


def test_small_error_under_floor_settles_at_once():
    t = _time()
    e = 0.5 * SETTLING_ABSOLUTE_FLOOR_NM * np.sin(2 * np.pi * 3.0 * t)[:, None]
    settling, never = settling_time(e, t, T_IMP)
    assert not never[0] and settling[0] == pytest.approx(0.0, abs=1e-9)
    # With the floor removed the 5 % band applies and the sine never settles.
    _, never = settling_time(e, t, T_IMP, absolute_floor=0.0)
    assert never[0]


def test_floor_raises_band():
    t = _time()
    e = _decaying(t, 1.0, 0.2, 2 * np.pi * 10.0)[:, None]
    fine, _ = settling_time(e, t, T_IMP, absolute_floor=0.0)
    coarse, _ = settling_time(e, t, T_IMP, absolute_floor=0.2)
    assert coarse[0] < fine[0]


def test_nan_at_end_never_settles():
    t = _time()
    e = _decaying(t, 1.0, 0.2, 2 * np.pi * 10.0)[:, None] * np.ones(N)
    e[-1, 2] = np.nan
    settling, never = settling_time(e, t, T_IMP)
    assert never[2] and settling[2] == pytest.approx(T_END - T_IMP)
    assert not never[[0, 1, 3, 4, 5]].any()


def test_settling_parameter_validation():
    t = _time(1.0)
    e = np.zeros((t.size, 1))
    with pytest.raises(ValueError, match="absolute_floor"):
        settling_time(e, t, 0.0, absolute_floor=-1.0)
    with pytest.raises(ValueError, match="relative_band"):
        settling_time(e, t, 0.0, relative_band=float("nan"))
    with pytest.raises(ValueError, match="hold_time"):
        settling_time(e, t, 0.0, hold_time=-0.1)


# ----------------------------------------------------------------------------
# tracking, tool, energy
# ----------------------------------------------------------------------------
def test_tracking_errors():
    t = np.arange(0, 2000) * DT
    x_d = np.tile(np.linspace(0, 1, N), (t.size, 1))
    amps = np.linspace(0.001, 0.006, N)
    q = x_d + amps * np.sin(2 * np.pi * 2.0 * t)[:, None]
    out = tracking_errors(q, x_d)
    np.testing.assert_allclose(out["max_rad"], amps, rtol=1e-6)
    np.testing.assert_allclose(out["rms_rad"], amps / np.sqrt(2), rtol=1e-9)


def test_tool_deviation_mm():
    ref = np.zeros((5, 3))
    tool = ref.copy()
    tool[3] = [0.003, 0.004, 0.0]  # 5 mm
    dev, worst = tool_deviation_mm(tool, ref)
    assert dev.shape == (5, 3)
    np.testing.assert_allclose(dev[3], [3.0, 4.0, 0.0])
    assert worst == pytest.approx(5.0)
    with pytest.raises(ValueError):
        tool_deviation_mm(np.zeros((5, 2)), np.zeros((5, 2)))


def test_electrical_energy_constant_power():
    t = np.linspace(0.0, 2.0, 201)
    u = np.full((t.size, N), 2.0)
    i = np.full((t.size, N), -0.5)  # regeneration counts as drawn
    assert electrical_energy(u, i, t) == pytest.approx(2.0 * 0.5 * N * 2.0)


# ----------------------------------------------------------------------------
# envelope settling (the cost's definition)
# ----------------------------------------------------------------------------
def _quiet_then_burst(t, quiet_amp, burst_amp, tau, freq, t_imp, late_burst=None):
    """Steady 20 Hz chatter of quiet_amp, plus a decaying 30 Hz burst from t_imp, plus an optional
    late (start, length, amplitude) burst; a slow 0.5 Hz tracking part is added everywhere."""
    e = quiet_amp * np.sin(2 * np.pi * 20.0 * t) + 3.0 * np.sin(2 * np.pi * 0.5 * t)
    s = np.clip(t - t_imp, 0.0, None)
    e = e + np.where(t >= t_imp, burst_amp * np.exp(-s / tau) * np.sin(2 * np.pi * freq * s), 0.0)
    if late_burst is not None:
        start, length, amp = late_burst
        on = (t >= start) & (t < start + length)
        e = e + np.where(on, amp * np.sin(2 * np.pi * 25.0 * (t - start)), 0.0)
    return e


def test_envelope_settling_of_a_decaying_burst_matches_the_analytic_time():
    t = _time()
    quiet, burst, tau = 0.2, 10.0, 0.1
    e = _quiet_then_burst(t, quiet, burst, tau, 30.0, T_IMP)[:, None]
    settling, never, level = envelope_settling_time(e, t, T_IMP, t_quiet=0.2)
    # RMS of the 20 Hz chatter is quiet/√2; the burst's RMS envelope ≈ burst·e^(−s/τ)/√2, and the
    # threshold 2·L is crossed when burst·e^(−s/τ) ≈ 2·quiet (the chatter adds in quadrature).
    assert level[0] == pytest.approx(quiet / math.sqrt(2), rel=0.02)
    expected = tau * math.log(burst / math.sqrt(4 * quiet ** 2 - quiet ** 2))
    assert settling[0] == pytest.approx(expected, abs=0.04)
    assert not never[0]


def test_envelope_settling_grows_with_the_decay_time_and_ignores_the_slow_part():
    t = _time()
    short = envelope_settling_time(_quiet_then_burst(t, 0.2, 10.0, 0.05, 30.0, T_IMP)[:, None], t, T_IMP, 0.2)[0]
    long = envelope_settling_time(_quiet_then_burst(t, 0.2, 10.0, 0.3, 30.0, T_IMP)[:, None], t, T_IMP, 0.2)[0]
    assert long[0] > 3 * short[0] > 0
    steady = _quiet_then_burst(t, 0.2, 0.0, 0.1, 30.0, T_IMP)[:, None]
    assert envelope_settling_time(steady, t, T_IMP, 0.2)[0][0] == pytest.approx(0.0, abs=2 * DT)


def test_a_late_burst_adds_its_duration_not_the_time_until_it_ends():
    t = _time()
    base = _quiet_then_burst(t, 0.2, 10.0, 0.1, 30.0, T_IMP)[:, None]
    late = _quiet_then_burst(t, 0.2, 10.0, 0.1, 30.0, T_IMP, late_burst=(3.0, 0.1, 5.0))[:, None]
    first = envelope_settling_time(base, t, T_IMP, 0.2)[0][0]
    both = envelope_settling_time(late, t, T_IMP, 0.2)[0][0]
    # The burst lasts 0.1 s; the 50 ms envelope window smears it to about 0.15 s.
    assert 0.08 < both - first < 0.2
    assert both < 3.0 - T_IMP  # a last-crossing definition would give about 2.1 s


def test_envelope_settling_flags_a_run_still_ringing_at_the_end_and_caps_at_the_window():
    t = _time()
    ringing = _quiet_then_burst(t, 0.2, 10.0, 100.0, 30.0, T_IMP)[:, None]
    settling, never, _ = envelope_settling_time(ringing, t, T_IMP, 0.2)
    assert never[0] and settling[0] == pytest.approx(T_END - T_IMP, abs=2 * DT)
    e = ringing.copy()
    e[-5, 0] = np.nan
    settling, never, _ = envelope_settling_time(e, t, T_IMP, 0.2)
    assert never[0] and settling[0] == pytest.approx(T_END - T_IMP)


def test_envelope_settling_bad_input():
    t = _time()
    e = np.zeros((t.size, 1))
    with pytest.raises(ValueError, match="multiple"):
        envelope_settling_time(e, t, T_IMP, 0.2, multiple=0.0)
    with pytest.raises(ValueError, match="quiet window"):
        envelope_settling_time(e, t, T_IMP, t_quiet=T_IMP + 0.5)
    with pytest.raises(ValueError, match="cutoff_hz"):
        vibration_envelope(e, t, cutoff_hz=600.0)


# ----------------------------------------------------------------------------
# cost
# ----------------------------------------------------------------------------
WINDOW = T_END - T_IMP


def _cost(ripple, settling, tracking, a0, t0, q0, weights=None, **kwargs):
    return episode_cost(ripple, settling, tracking, a0, t0, q0, WINDOW, weights, **kwargs)


def _baselines(seed=1):
    rng = np.random.default_rng(seed)
    return rng.uniform(0.5, 5, N), rng.uniform(0.5, 2.5, N), rng.uniform(1e-4, 1e-3, N)


def test_untuned_run_against_itself_costs_one_whatever_the_weights():
    a0, t0, q0 = _baselines(0)
    assert _cost(a0, t0, q0, a0, t0, q0) == pytest.approx(1.0, rel=1e-12)
    for w in (CostWeights(w_ripple=0.5, w_settling=3.0), CostWeights(w_tracking=0.0), CostWeights(w_ripple=7.0)):
        assert _cost(a0, t0, q0, a0, t0, q0, w) == pytest.approx(w.untuned_cost()) == pytest.approx(1.0)


def test_cost_is_the_weighted_mean_of_the_three_terms():
    a0, t0, q0 = _baselines()
    ratio_a = np.linspace(0.2, 1.2, N)           # mean 0.7
    ratio_q = np.array([1, 1, 1, 1, 1, 7.0])     # mean 2
    j = _cost(ratio_a * a0, 0.5 * t0, ratio_q * q0, a0, t0, q0)
    assert j == pytest.approx((0.7 + 0.5 + 2.0) / 3)
    w = CostWeights(w_ripple=2.0, w_settling=1.0, w_tracking=0.0)
    assert _cost(ratio_a * a0, 0.5 * t0, ratio_q * q0, a0, t0, q0, w) == pytest.approx((2 * 0.7 + 0.5) / 3)
    terms = cost_terms(ratio_a * a0, 0.5 * t0, ratio_q * q0, a0, t0, q0, WINDOW)
    assert (terms.ripple, terms.settling, terms.tracking) == pytest.approx((0.7, 0.5, 2.0))


def test_tracking_degradation_raises_the_cost():
    a0, t0, q0 = _baselines()
    smooth_but_drifting = _cost(0.5 * a0, 0.5 * t0, 3.0 * q0, a0, t0, q0)
    assert smooth_but_drifting > 1.0 > _cost(0.5 * a0, 0.5 * t0, q0, a0, t0, q0)


def test_zero_baseline_gives_finite_cost():
    a0 = np.array([1.0, 2.0, 0.0, 3.0, 0.0, 1.0])
    t0 = np.zeros(N)  # the no-PID run "settled" at once on every joint
    q0 = np.zeros(N)
    j_same = _cost(a0, t0, q0, a0, t0, q0)
    assert math.isfinite(j_same) and j_same == pytest.approx((4 / 6) / 3)
    j = _cost(a0 + 0.1, t0 + 0.5, q0 + 1e-4, a0, t0, q0)
    assert math.isfinite(j) and j <= COST_CAP + SATURATION_SPAN
    # The settling baseline is floored at 5% of the window: 0.5 s over a 0.15 s floor.
    assert cost_terms(a0, t0 + 0.5, q0, a0, t0, q0, WINDOW).settling == pytest.approx(0.5 / (0.05 * WINDOW))
    assert _cost(np.zeros(N), np.zeros(N), np.zeros(N), np.zeros(N), np.zeros(N), np.zeros(N)) == 0.0


def test_diverged_gives_penalty():
    a0, t0, q0 = _baselines()
    assert _cost(a0, t0, q0, a0, t0, q0, diverged=True) == COST_CAP + 1.0  # survival unknown: the full penalty
    assert _cost(a0, t0, q0, a0, t0, q0, CostWeights(cost_cap=50.0), diverged=True) == 51.0
    assert _cost(a0, t0, q0, a0, t0, q0, diverged=True, survived_fraction=0.5) == \
        COST_CAP + 1.0 - 0.5 * DIVERGED_SURVIVAL_CREDIT
    with pytest.raises(ValueError, match="survived_fraction"):
        diverged_cost(float("nan"))


def test_a_diverged_draw_costs_more_than_any_finished_one_graded_by_survival():
    a0, t0, q0 = _baselines()
    finished = [_cost(scale * a0, scale * t0, scale * q0, a0, t0, q0, barrier_violations=violations)
                for scale in (0.0, 0.5, 1.0, 3.0, 1e6) for violations in (0, 2, 10 ** 6)]
    survived = np.linspace(1e-3, 1.2, 50)  # a divergence at the last tick lands a tick past T
    diverged = [_cost(a0, t0, q0, a0, t0, q0, diverged=True, survived_fraction=s) for s in survived]
    assert COST_CAP < max(finished) <= COST_CAP + SATURATION_SPAN and min(diverged) > max(finished)
    assert max(diverged) < COST_CAP + 1.0
    assert not any(is_divergence_cost(c) for c in finished) and all(is_divergence_cost(c) for c in diverged)
    assert np.all(np.diff(diverged) <= 0) and diverged[0] > diverged[-1]  # longer survival, lower cost


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("which", [0, 1, 2])
def test_nonfinite_input_is_diverged(bad, which):
    a0, t0, q0 = _baselines()
    values = [a0.copy(), t0.copy(), q0.copy()]
    values[which][3] = bad
    assert _cost(*values, a0, t0, q0) == COST_CAP + 1.0


def test_non_diverged_cost_saturates_below_penalty():
    a0, t0, q0 = _baselines()
    assert _cost(np.full(N, 1e250), t0, q0, a0, t0, q0) == pytest.approx(COST_CAP + SATURATION_SPAN)
    assert COST_CAP < _cost(a0, t0, q0, a0, t0, q0, barrier_violations=10 ** 6) <= COST_CAP + SATURATION_SPAN
    assert _cost(2.0 * a0, t0, q0, a0, t0, q0) == pytest.approx(4.0 / 3.0)  # below the cap J is unchanged
    # Beyond the cap a worse run still costs more (a search keeps its slope), bounded below the penalty.
    beyond = [_cost(scale * a0, t0, q0, a0, t0, q0) for scale in (9.0, 20.0, 100.0, 1e4)]
    assert COST_CAP < beyond[0] and np.all(np.diff(beyond) > 0) and beyond[-1] < COST_CAP + SATURATION_SPAN
    assert saturated_cost(6.0) == pytest.approx(COST_CAP + SATURATION_SPAN * 0.5)


def test_barrier_and_never_settled_penalties():
    a0, t0, q0 = _baselines()
    w = CostWeights(barrier_penalty=2.0, never_settled_penalty=0.5, cost_cap=100.0)
    flags = np.array([True, False, True, False, False, False])
    assert _cost(a0, t0, q0, a0, t0, q0, w, barrier_violations=3, never_settled=flags) == pytest.approx(1 + 6 + 1)
    # Default: one violation is worse than being untuned.
    assert _cost(0.1 * a0, 0.1 * t0, 0.1 * q0, a0, t0, q0, barrier_violations=1) > 1.0
    with pytest.raises(ValueError, match="barrier_violations"):
        _cost(a0, t0, q0, a0, t0, q0, barrier_violations=-1)
    with pytest.raises(ValueError, match="barrier_violations"):
        _cost(a0, t0, q0, a0, t0, q0, barrier_violations=1.5)


def test_bad_baseline_raises():
    a0, t0, q0 = _baselines()
    with pytest.raises(ValueError, match="ripple_baseline"):
        _cost(a0, t0, q0, np.full(N, np.nan), t0, q0)
    with pytest.raises(ValueError, match="settling_baseline"):
        _cost(a0, t0, q0, a0, -t0, q0)
    with pytest.raises(ValueError, match="tracking_baseline"):
        _cost(a0, t0, q0, a0, t0, -q0)
    with pytest.raises(ValueError, match="entries"):
        _cost(a0[:5], t0, q0, a0, t0, q0)
    with pytest.raises(ValueError, match="window_s"):
        episode_cost(a0, t0, q0, a0, t0, q0, 0.0)


@pytest.mark.parametrize("name", ["w_ripple", "w_settling", "w_tracking", "cost_cap",
                                  "barrier_penalty", "never_settled_penalty"])
@pytest.mark.parametrize("value", [-1.0, float("nan"), float("inf"), "1"])
def test_weights_validation_names_field(name, value):
    with pytest.raises(ValueError, match=name):
        CostWeights(**{name: value})


def test_cost_cap_must_be_positive_and_some_weight_nonzero():
    with pytest.raises(ValueError, match="cost_cap"):
        CostWeights(cost_cap=0.0)
    with pytest.raises(ValueError, match="at least one"):
        CostWeights(w_ripple=0, w_settling=0, w_tracking=0)
    assert CostWeights(w_ripple=0, w_settling=0).w_ripple == 0.0


@settings(max_examples=100, deadline=None)
@given(
    a0=st.lists(st.floats(0.0, 1e3), min_size=N, max_size=N),
    t0=st.lists(st.floats(0.0, 10.0), min_size=N, max_size=N),
    q0=st.lists(st.floats(0.0, 1e-2), min_size=N, max_size=N),
    a=st.lists(st.floats(0.0, 1e6), min_size=N, max_size=N),
    ts=st.lists(st.floats(0.0, 10.0), min_size=N, max_size=N),
    q=st.lists(st.floats(0.0, 1.0), min_size=N, max_size=N),
    j=st.integers(0, N - 1),
    bump=st.floats(1e-6, 1e3),
    violations=st.integers(0, 1000),
)
def test_cost_finite_bounded_and_monotone(a0, t0, q0, a, ts, q, j, bump, violations):
    a0, t0, q0, a, ts, q = map(np.array, (a0, t0, q0, a, ts, q))
    cost = _cost(a, ts, q, a0, t0, q0, barrier_violations=violations)
    assert math.isfinite(cost)
    assert 0.0 <= cost <= COST_CAP + SATURATION_SPAN < diverged_cost(1.0)
    for values in ((a, ts, q), ):
        for k in range(3):
            worse = [v.copy() for v in values]
            worse[k][j] += bump
            assert _cost(*worse, a0, t0, q0, barrier_violations=violations) >= cost


def test_cost_strictly_monotone_in_ripple_below_cap():
    a0, t0, q0 = _baselines()
    costs = [_cost(np.full(N, r), t0, q0, a0, t0, q0) for r in np.linspace(0, 2, 9)]
    assert np.all(np.diff(costs) > 0)


@settings(max_examples=60, deadline=None)
@given(
    amplitude=st.floats(0.01, 100.0),
    offset=st.floats(-100.0, 100.0),
    tau=st.floats(0.05, 1.0),
    freq=st.floats(1.0, 50.0),
)
def test_signal_properties(amplitude, offset, tau, freq):
    t = _time(3.0)
    e = _decaying(t, amplitude, tau, 2 * np.pi * freq)[:, None]
    ripple, rms = torque_ripple(e, t, T_IMP)
    shifted, _ = torque_ripple(e + offset, t, T_IMP)
    np.testing.assert_allclose(shifted, ripple, rtol=1e-6, atol=1e-9 * (1 + abs(offset)))
    scaled, scaled_rms = torque_ripple(3.0 * e, t, T_IMP)
    np.testing.assert_allclose(scaled, 3.0 * ripple, rtol=1e-12)
    np.testing.assert_allclose(scaled_rms, 3.0 * rms, rtol=1e-12)
    assert 0.0 <= ripple[0] <= amplitude
    settling, never = settling_time(e, t, T_IMP)
    assert 0.0 <= settling[0] <= 3.0 - T_IMP + 1e-12
    if never[0]:
        assert settling[0] == pytest.approx(3.0 - T_IMP)


# ----------------------------------------------------------------------------
# container
# ----------------------------------------------------------------------------
def _is_plain(value) -> bool:
    if value is None or type(value) in (bool, int, float, str):
        return True
    if type(value) is list:
        return all(_is_plain(v) for v in value)
    if type(value) is dict:
        return all(type(k) is str and _is_plain(v) for k, v in value.items())
    return False


def test_episode_metrics_from_signals_and_to_dict():
    rng = np.random.default_rng(2)
    e0, t = _baseline_like(rng)
    e0 = e0 + 0.05 * np.sin(2 * np.pi * 20 * t)[:, None]  # some pre-impact chatter: a quiet level
    a0, _ = torque_ripple(e0, t, T_IMP)
    t0, _, _ = envelope_settling_time(e0, t, T_IMP, 0.2)
    x_d = np.zeros((t.size, N))
    q = x_d + 1e-3 * np.sin(t)[:, None]
    window = t >= T_IMP
    q0 = np.sqrt(np.mean((q[window] - x_d[window]) ** 2, axis=0))
    tool_ref = np.zeros((t.size, 3))
    tool = tool_ref + 1e-4
    m = EpisodeMetrics.from_signals(0.5 * e0, t, T_IMP, a0, t0, q0, t_quiet=0.2, q=q, x_d=x_d, tool=tool,
                                    tool_reference=tool_ref, barrier_violations=np.int64(0),
                                    peak_contact_force_N=np.arange(N, dtype=float),
                                    contact_events=np.arange(N), energy_J=np.float64(3.5))
    assert not m.diverged
    np.testing.assert_allclose(m.ripple_Nm, 0.5 * a0)
    np.testing.assert_allclose(m.ripple_Nmm, 500.0 * a0)
    np.testing.assert_allclose(m.tracking_window_rms_rad, q0)
    assert m.cost_ripple == pytest.approx(0.5) and m.cost_tracking == pytest.approx(1.0)
    assert m.cost == pytest.approx(episode_cost(m.ripple_Nm, m.settling_s, m.tracking_window_rms_rad, a0, t0, q0,
                                                T_END - T_IMP))
    assert m.cost < 1.0
    assert m.tool_deviation_max_mm == pytest.approx(1e-1 * math.sqrt(3))
    d = m.to_dict()
    assert _is_plain(d)
    json.loads(json.dumps(d, allow_nan=False))
    assert d["ripple_Nmm"] == pytest.approx(list(m.ripple_Nmm))
    assert set(d) >= {"ripple_Nm", "ripple_rms_Nm", "settling_s", "never_settled", "settling_band_s",
                      "tracking_max_rad", "tracking_rms_rad", "tracking_window_rms_rad", "tool_deviation_max_mm",
                      "barrier_violations", "peak_contact_force_N", "contact_events", "cost_ripple",
                      "cost_settling", "cost_tracking", "energy_J", "diverged", "cost", "ripple_Nmm"}
    assert all(type(v) is bool for v in d["never_settled"])


def test_episode_metrics_diverged_run_is_json_safe():
    a0, t0, q0 = np.ones(N), np.ones(N), np.ones(N)
    t = _time(0.5)  # the run blew up before the impact at 1 s
    m = EpisodeMetrics.from_signals(np.zeros((t.size, N)), t, T_IMP, a0, t0, q0)
    assert m.diverged and m.cost == COST_CAP + 1.0 and m.diverged_reason
    t = _time()
    e = np.zeros((t.size, N))
    e[-1, 0] = np.nan
    m = EpisodeMetrics.from_signals(e, t, T_IMP, a0, t0, q0)
    assert m.diverged and m.cost == COST_CAP + 1.0
    d = m.to_dict()
    assert _is_plain(d)
    json.dumps(d, allow_nan=False)
    assert d["ripple_Nm"][0] is None
