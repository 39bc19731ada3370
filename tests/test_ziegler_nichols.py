"""Ziegler–Nichols autotune of the torque loop (fj_gym.tuning.ziegler_nichols) and the gain box.

The closed-loop tests run the `short` scenario (0.25 s a run once compiled):
one full default autotune (81 runs, ~25 s) and two small identical ones for
determinism (~3 s).
"""

import numpy as np
import pytest

import fj_gym.task.episode as episode
from fj_gym.constants import PID_BOUNDS as BOX
from fj_gym.control.backstepping import ControllerGains
from fj_gym.tuning.ziegler_nichols import RULES, _period_ticks, fit_into_box, ziegler_nichols_autotune, zn_gains


# ---------------------------------------------------------------- the box
def test_box_is_the_papers():
    np.testing.assert_array_equal(BOX, [[-20, 20], [-30, 30], [-30, 30]])
    with pytest.raises(ValueError):
        BOX[0, 0] = 0.0  # read-only


# ----------------------------------------------------------- the rule (pure)
def test_classic_rule_and_per_tick_conversion():
    # K_u = 100, T_u = 8 ticks: Kp = 60, T_i = 4 ticks -> Ki = 15, T_d = 1 tick -> Kd = 60
    np.testing.assert_allclose(zn_gains(100.0, 8.0, "pid"), [60.0, 15.0, 60.0])
    np.testing.assert_allclose(zn_gains(100.0, 12.0, "pi"), [45.0, 45.0 / 10.0, 0.0])
    np.testing.assert_allclose(zn_gains(100.0, 8.0, "p"), [50.0, 0.0, 0.0])
    assert set(RULES) == {"p", "pi", "pid"}
    with pytest.raises(ValueError, match="rule must be one of"):
        zn_gains(1.0, 1.0, "tyreus-luyben")


def test_fit_into_box_coordinate_and_scale():
    inside, changed = fit_into_box(np.array([5.0, -3.0, 2.0]), BOX)
    assert not changed and np.array_equal(inside, [5.0, -3.0, 2.0])
    clipped, changed = fit_into_box(np.array([400.0, 80.0, 15.0]), BOX, "coordinate")
    assert changed and np.array_equal(clipped, [20.0, 30.0, 15.0])
    scaled, changed = fit_into_box(np.array([400.0, 80.0, 15.0]), BOX, "scale")
    assert changed
    np.testing.assert_allclose(scaled, np.array([400.0, 80.0, 15.0]) / 20.0)  # keeps Ki/Kp and Kd/Kp
    scaled, _ = fit_into_box(np.array([10.0, 10.0, -90.0]), BOX, "scale")
    np.testing.assert_allclose(scaled, [10.0 / 3.0, 10.0 / 3.0, -30.0])
    with pytest.raises(ValueError, match="clip must be one of"):
        fit_into_box(np.array([400.0, 0.0, 0.0]), BOX, "squash")


def test_period_from_upward_zero_crossings():
    t = np.arange(1000) * 1e-3
    x = np.sin(2 * np.pi * t / 7.3e-3 + 0.4)[:, None] * np.ones((1, 6))
    assert _period_ticks(x, t, 2, 0.2, 0.9, 1e-3) == pytest.approx(7.3, rel=2e-3)
    assert _period_ticks(np.ones((1000, 6)), t, 0, 0.0, 1.0, 1e-3) is None


@pytest.mark.parametrize(
    "settings, message",
    [
        (dict(rule="pd"), "rule must be one of"),
        (dict(clip="none"), "clip must be one of"),
        (dict(bisections=-1), "bisections must be an integer >= 0"),
        (dict(kp_start=0.0), "kp_start must be a positive finite number"),
        (dict(kp_start=100.0, kp_max=50.0), "kp_max must be >= kp_start"),
        (dict(highpass_hz=600.0), "highpass_hz must be below the Nyquist frequency"),
        (dict(window=(0.9, 0.2)), "window must satisfy"),
        (dict(joints=[6]), "joints must be a non-empty set"),
        (dict(bounds=[[1.0, 20.0], [-30.0, 30.0], [-30.0, 30.0]]), "bounds must contain zero gains"),
        (dict(bounds=[[-20.0, 20.0]]), r"bounds must be the \(3, 2\) box"),
    ],
)
def test_bad_settings_fail_before_any_run(settings, message, monkeypatch):
    calls = []
    monkeypatch.setattr(episode, "run_scenario", lambda *args, **kwargs: calls.append(args))
    with pytest.raises(ValueError, match=message):
        ziegler_nichols_autotune("short", **settings)
    assert calls == []


# ------------------------------------------------------- closed loop (short)
@pytest.fixture(scope="module")
def default_autotune():
    """The default autotune on `short`, with every closed-loop run counted."""
    calls = []
    original = episode.run_scenario

    def counting_run_scenario(scenario, pid_gains=None, *args, **kwargs):
        calls.append((scenario.name, np.array(pid_gains, dtype=float)))
        return original(scenario, pid_gains, *args, **kwargs)

    episode.run_scenario = counting_run_scenario
    try:
        result = ziegler_nichols_autotune("short")
    finally:
        episode.run_scenario = original
    return result, calls


@pytest.mark.slow  # the default autotune runs every joint's gain search
def test_autotune_returns_gains_in_the_box(default_autotune):
    result, _ = default_autotune
    assert result.per_joint.shape == (6, 3) and result.shared.shape == (3,) and result.gains_18.shape == (18,)
    np.testing.assert_array_equal(result.gains_18.reshape(6, 3), result.per_joint)
    for gains in [*result.per_joint, result.shared]:
        assert np.all((gains >= BOX[:, 0]) & (gains <= BOX[:, 1])), gains
    assert result.scenario == "short" and result.control_period_s == 1e-3


@pytest.mark.slow  # the default autotune runs every joint's gain search
def test_autotune_finds_an_ultimate_gain_and_period_per_joint(default_autotune):
    result, _ = default_autotune
    assert any(experiment.ultimate_gain is not None for experiment in result.joints)
    for experiment in result.joints:
        low, high = experiment.bracket
        if experiment.ultimate_gain is None:  # no sustained oscillation up to kp_max: documented, loop off
            assert any("no ultimate gain found" in note for note in experiment.notes)
            assert np.all(experiment.gains == 0.0) and not np.isfinite(high)
            continue
        assert experiment.ultimate_gain == high and low < high
        # the bracket ends are a stable and a sustaining trial of the search
        by_kp = {trial.kp: trial for trial in experiment.trials}
        assert by_kp[high].sustained and (low == 0.0 or not by_kp[low].sustained)
        assert experiment.ultimate_period_ticks is not None and 2.0 < experiment.ultimate_period_ticks < 50.0
        np.testing.assert_allclose(
            experiment.unclipped_gains, zn_gains(experiment.ultimate_gain, experiment.ultimate_period_ticks,
                                                 controller=ControllerGains(), control_period_s=1e-3))
        if experiment.ultimate_gain > BOX[0, 1]:
            assert any("outside the box" in note for note in experiment.notes)
        if not np.array_equal(experiment.unclipped_gains, experiment.gains):
            assert any("fitted into the box" in note for note in experiment.notes)
            np.testing.assert_array_equal(experiment.gains, np.clip(experiment.unclipped_gains, *BOX.T))


@pytest.mark.slow  # the default autotune runs every joint's gain search
def test_autotune_counts_every_closed_loop_run(default_autotune):
    result, calls = default_autotune
    trials = sum(len(experiment.trials) for experiment in result.joints)
    assert result.runs == len(calls) == 1 + trials, "one zero-gain run plus one per trial"
    assert all(name == "short" for name, _ in calls)
    np.testing.assert_array_equal(calls[0][1], np.zeros((6, 3)))
    for _, pid in calls[1:]:  # P-only on one joint, every other gain zero
        assert np.count_nonzero(pid) == 1 and np.count_nonzero(pid[:, 0]) == 1
    for experiment in result.joints:  # no gain is run twice
        kps = [trial.kp for trial in experiment.trials]
        assert len(kps) == len(set(kps))
        for trial in experiment.trials:  # the sustained-oscillation rule at its defaults
            if not (trial.diverged or np.isnan(trial.envelope_ratio)):
                assert not trial.sustained or trial.envelope_ratio >= 0.9, trial


def test_autotune_is_deterministic():
    settings = dict(joints=[5], kp_start=320.0, bisections=2)
    first = ziegler_nichols_autotune("short", **settings)
    again = ziegler_nichols_autotune("short", **settings)
    np.testing.assert_array_equal(first.per_joint, again.per_joint)
    np.testing.assert_array_equal(first.shared, again.shared)
    assert first.runs == again.runs
    for one, other in zip(first.joints, again.joints):
        assert (one.ultimate_gain, one.ultimate_period_ticks, one.bracket, one.notes) == (
            other.ultimate_gain, other.ultimate_period_ticks, other.bracket, other.notes)
        np.testing.assert_array_equal([list(trial) for trial in map(_fields, one.trials)],
                                      [list(trial) for trial in map(_fields, other.trials)])
    # joints left out of the search get zero gains and cost no run
    assert first.runs == 1 + len(first.joints[5].trials)
    assert all(not np.any(first.per_joint[j]) and not first.joints[j].trials for j in range(5))
    np.testing.assert_array_equal(first.shared, first.per_joint[5])


def _fields(trial):
    return (trial.kp, trial.sustained, trial.diverged, trial.envelope_ratio, trial.late_rms)


def test_rule_gains_for_the_scaled_pid_form():
    controller = ControllerGains(kappa_p=0.08, kappa_i=3.0, kappa_d=3e-4)
    # K_u = 100, T_u = 8 ticks of 1 ms: K = 0.08·60, T_i = 4 ms, T_d = 1 ms.
    gains = zn_gains(100.0, 8.0, "pid", controller, 1e-3)
    np.testing.assert_allclose(gains, [60.0, 0.08 * 60.0 / (3.0 * 4e-3), 0.08 * 60.0 * 1e-3 / 3e-4])
    np.testing.assert_allclose(zn_gains(100.0, 8.0, "pid", ControllerGains(pid_form="raw"), 1e-3),
                               zn_gains(100.0, 8.0, "pid"))
