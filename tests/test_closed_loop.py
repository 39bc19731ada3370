"""Closed loop (SPEC §3): barrier and Lyapunov claims, clearance effect,
determinism, divergence handling, and the fj-sim contract."""
import json

import numpy as np
import pytest

from fj_gym.control.backstepping import DIAG_LYAPUNOV, DIAG_W1, DIAG_W2, DIAG_Z1, DIAG_Z2, ControllerGains
from fj_gym.sim.closed_loop import BARRIER_BREACH, DIVERGENCE_CAUSES, pid_gain_matrix
from fj_gym.sim.stepping import StepControl
from fj_gym.task.episode import evaluate, run_scenario, torque_error
from fj_gym.task.metrics import COST_CAP, diverged_cost, torque_ripple
from fj_gym.task.scenario import make_scenario
from fj_gym.task.scenario_sets import scenario_set

SHORT = make_scenario("short")


def test_ideal_joints_no_impact_barriers_and_lyapunov():
    scenario = SHORT.replace(clearance_mm=np.zeros(6), impact_peak_N=0.0)
    gains = ControllerGains()
    traj = run_scenario(scenario, None, gains)
    assert not traj.diverged
    z1, z2, lyapunov, w1, w2 = (traj.diagnostics[:, k] for k in (DIAG_Z1, DIAG_Z2, DIAG_LYAPUNOV, DIAG_W1, DIAG_W2))
    # Barriers hold throughout, with margin.
    assert z1.max() < 0.1 * gains.b1 and z2.max() < 0.1 * gains.b2
    assert traj.barrier_violations == 0
    # Tracking converges: the error in the last quarter is well below the transient's.
    quarter = len(z1) // 4
    assert z1[-quarter:].max() < 0.5 * z1.max()
    # V is non-increasing after the transient, up to the σ-modification residual:
    # it never rises above its post-transient start by more than that bound.
    settled = lyapunov[len(lyapunov) // 2:]
    assert settled.max() <= lyapunov[: len(lyapunov) // 2].max()
    assert settled[-1] <= settled[0] + 1e-6
    # The RBF weights stay bounded (σ-modification).
    assert np.all(np.isfinite(w1)) and np.all(np.isfinite(w2))
    assert w1.max() < 10.0 and w2.max() < 10.0


def test_clearance_increases_ripple_and_creates_impacts():
    ripples = {}
    for clearance in (0.0, 0.5):
        traj = run_scenario(SHORT.replace(clearance_mm=np.full(6, clearance)), None)
        assert not traj.diverged
        ripple, _ = torque_ripple(torque_error(traj), traj.t, SHORT.impact_time_s)
        ripples[clearance] = ripple
        if clearance == 0.0:
            assert traj.contact_events.sum() == 0
        else:
            # Journals whose load direction turns (1, 5: near-vertical axes) lift off and re-impact;
            # the shoulder and elbow stay seated under the arm's weight.
            assert traj.contact_events[0] > 0 and traj.contact_events[4] > 0
            assert traj.contact_events[1] == 0 and traj.contact_events[2] == 0
            onsets = traj.contact_onsets
            assert np.any(onsets[:, 0] < SHORT.impact_time_s), "impacts also come from load reversals"
    # Measured: total ripple 3.4x the ideal-joint arm's (joint 2: 8.6x).
    assert ripples[0.5].sum() >= 2.0 * ripples[0.0].sum()


def test_same_inputs_same_bits():
    runs = [evaluate(SHORT, (2.0, 1.0, 2.0)) for _ in range(2)]
    dicts = []
    for metrics, _ in runs:
        record = metrics.to_dict()
        record["extra"].pop("wall_s")  # the only field allowed to differ
        dicts.append(json.dumps(record))
    assert dicts[0] == dicts[1]
    for a, b in zip(runs[0][1].spring_torque.ravel(), runs[1][1].spring_torque.ravel()):
        assert a == b


def test_exploding_adaptation_is_a_flagged_finite_penalty():
    metrics, traj = evaluate(SHORT, None, gains=ControllerGains(gamma1=6e4))
    assert traj.diverged and metrics.diverged
    assert COST_CAP < metrics.cost < COST_CAP + 1.0 and np.isfinite(metrics.cost)
    assert traj.diverged_cause in DIVERGENCE_CAUSES[1:] and f"({traj.diverged_cause})" in metrics.diverged_reason


def test_a_failing_finest_step_is_rescued_and_a_genuine_blow_up_still_diverges_with_its_cause():
    # Held-out draw 65 of `paper` at Kd = 1 (scripts/integrator_failures.py): Newton fails at the
    # finest step just after the impact (3.14 s); the failure path finishes it, close to a run
    # with two more step halvings allowed everywhere.
    draw = scenario_set(make_scenario("paper"), "validation", None)[65]
    rescued, traj = evaluate(draw, (0.0, 0.0, 1.0))
    assert not traj.diverged and traj.rescued_steps >= 1 and traj.diverged_cause == ""
    finer, finer_traj = evaluate(draw, (0.0, 0.0, 1.0), step=StepControl(max_level=8))
    assert not finer.diverged and finer_traj.rescued_steps == 0
    assert abs(rescued.cost - finer.cost) < 0.05 * finer.cost
    # Kd = −30 destabilises the loop: it diverges with every step control, and says why.
    for step in (StepControl(), StepControl(base_step=1e-5, max_level=8, max_newton=60)):
        blown, traj = evaluate(SHORT, (0.0, 0.0, -30.0), step=step)
        assert blown.diverged and blown.cost == diverged_cost(traj.diverged_at_s / SHORT.duration_s) \
            and traj.diverged_at_s < 0.3
        assert traj.diverged_cause == DIVERGENCE_CAUSES[BARRIER_BREACH]
        assert blown.diverged_reason.endswith(f"({DIVERGENCE_CAUSES[BARRIER_BREACH]})")
    finished, traj = evaluate(SHORT, (2.0, 1.0, 2.0))
    assert not traj.diverged and traj.diverged_cause == "" and finished.diverged_reason == ""


@pytest.mark.parametrize("gains", [(np.nan, 1, 1), (1, np.inf, 1), (1, 2), np.zeros((2, 3))])
def test_bad_pid_gains_raise_clear_errors(gains):
    with pytest.raises(ValueError, match="PID gains"):
        pid_gain_matrix(gains)


def test_fj_sim_json_contract(capsys):
    from fj_gym.cli.sim import main

    assert main(["--scenario", "short", "--clearance-mm", "0.25", "--gains", "10,23,25", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    for key in ("cost", "ripple_Nm", "settling_s", "diverged", "wall_s"):
        assert key in result
    assert len(result["ripple_Nm"]) == 6 and len(result["settling_s"]) == 6
    assert np.isfinite(result["cost"]) and result["diverged"] is False


def test_fj_sim_says_what_untuned_scores(capsys):
    """The text line's "(1 = untuned)" is what the untuned run scores (J is normalised by it)."""
    from fj_gym.cli.sim import main

    assert main(["--scenario", "short", "--no-pid"]) == 0
    line = capsys.readouterr().out.splitlines()[0]
    claimed = float(line.split("(")[1].split(" = untuned")[0])
    assert f"cost J = {claimed:.4f} ({claimed:g} = untuned)" in line, line


def test_every_controller_setting_has_a_named_place_in_the_compiled_array():
    from dataclasses import fields

    from fj_gym.control import backstepping

    assert sorted(backstepping.GAIN_LAYOUT) == sorted(f.name for f in fields(backstepping.ControllerGains))
    gains = backstepping.ControllerGains(c1=3.5, kappa_d=1e-4, pid_form="raw", adapt=False)
    array = gains.array()
    assert array[backstepping.GAIN_C1] == 3.5 and array[backstepping.GAIN_KAPPA_D] == 1e-4
    assert array[backstepping.GAIN_PID_FORM] == backstepping.PID_FORMS.index("raw")
    assert array[backstepping.GAIN_ADAPT] == 0.0
