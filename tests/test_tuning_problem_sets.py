"""The tuning problem of issue 14: PID form, scale rule, scenario sets, training and validation scoring."""
from __future__ import annotations

import hashlib
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import fj_gym
from fj_gym.constants import PID_HIGH
from fj_gym.control.backstepping import ControllerGains, pid_output
from fj_gym.task.scenario import make_scenario
from fj_gym.task.scenario_sets import SET_SIZES, ScenarioDistribution, scenario_set
from optimizers import BudgetExceededError

DT = 1e-3


def _hand_pid(errors, kp, ki, kd, scales, u_max, scaled=True):
    """The textbook discrete PID with conditional integration, written out for the test."""
    kappa_p, kappa_i, kappa_d, kappa = scales
    outputs, total, previous = [], 0.0, errors[0]
    for e in errors:
        trial = total + e
        if scaled:
            u = kappa_p * kp * e + kappa_i * ki * DT * trial + kappa_d * kd * (e - previous) / DT
        else:
            u = kappa * (kp * e + ki * trial + kd * (e - previous))
        if abs(u) <= u_max:
            total = trial
        else:
            u = np.sign(u) * u_max
        outputs.append(u)
        previous = e
    return np.array(outputs)


@pytest.mark.parametrize("scaled", [True, False])
def test_pid_output_matches_a_hand_computed_discrete_pid(scaled):
    rng = np.random.default_rng(0)
    errors = np.cumsum(rng.normal(0.0, 2.0, 400))  # a wandering torque error [N·m]
    scales = (0.08, 3.4, 3e-4, 0.005)
    kp, ki, kd, u_max = 7.0, 11.0, -4.0, 25.0
    expected = _hand_pid(errors, kp, ki, kd, scales, u_max, scaled)
    total, previous, got = 0.0, errors[0], []
    for e in errors:
        u, total = pid_output(scaled, scales[3], scales[0], scales[1], scales[2], u_max, DT, kp, ki, kd, e, total,
                              previous)
        got.append(u)
        previous = e
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)
    assert np.any(np.abs(expected) == u_max) and np.any(np.abs(expected) < u_max)  # both branches ran


def test_scaled_terms_have_the_documented_units():
    # Each term alone: P is κ_P·Kp·e; I integrates κ_I·Ki·e over time [s]; D is κ_D·Kd·de/dt.
    u, _ = pid_output(True, 0.0, 0.5, 0.0, 0.0, 1e9, DT, 2.0, 0.0, 0.0, 3.0, 0.0, 3.0)
    assert u == pytest.approx(0.5 * 2.0 * 3.0)
    total = 0.0
    for _ in range(1000):  # 1 s of a constant error 2: ∫ = 2 N·m·s
        u, total = pid_output(True, 0.0, 0.0, 1.5, 0.0, 1e9, DT, 0.0, 4.0, 0.0, 2.0, total, 2.0)
    assert u == pytest.approx(1.5 * 4.0 * 2.0)
    u, _ = pid_output(True, 0.0, 0.0, 0.0, 0.01, 1e9, DT, 0.0, 0.0, 3.0, 1.0 + 0.5 * DT, 0.0, 1.0)  # de/dt = 0.5
    assert u == pytest.approx(0.01 * 3.0 * 0.5)


def test_controller_settings_validate_the_pid_choices():
    with pytest.raises(ValueError, match="pid_form"):
        ControllerGains(pid_form="ideal")
    with pytest.raises(ValueError, match="pid_reference"):
        ControllerGains(pid_reference="x_d")
    with pytest.raises(ValueError, match="kappa_i"):
        ControllerGains(kappa_i=-1.0)
    defaults = ControllerGains()
    assert (defaults.pid_form, defaults.pid_reference) == ("scaled", "demand")


def test_scale_derivation_reproduces_the_default_kappas():
    from fj_gym.analysis.pid_scales import DEFAULT_BISECTIONS, DEFAULT_FACTOR, derive_pid_scales

    derived = derive_pid_scales("demand", "paper")
    defaults = ControllerGains()
    default_kappa = np.array([defaults.kappa_p, defaults.kappa_i, defaults.kappa_d])
    # Within the derivation's resolution, one bisection step (2^(1/32), 2.2%): the stability edge
    # is sharp, and on another CPU the rounding can put it one step over (κ_D on znver4: −2.0%)
    # while κ_P and κ_I reproduce to the defaults' 3 digits.
    steps = np.abs(np.log2(derived.kappa / default_kappa)) * 2 ** DEFAULT_BISECTIONS
    assert np.all(steps <= 1.0 + 0.1), (derived.kappa, default_kappa)
    for stable, critical, edge, kappa in zip(derived.stable_gain, derived.critical_gain, PID_HIGH, derived.kappa):
        assert stable < critical <= stable * 2 ** (1 / 32) * (1 + 1e-12)
        assert kappa * DEFAULT_FACTOR * edge == pytest.approx(critical)


# ------------------------------------------------------------------ scenario sets
def _fingerprint(draws) -> str:
    return hashlib.sha256(repr(draws).encode()).hexdigest()


def test_sets_are_disjoint_fixed_and_extend_by_prefix():
    base = make_scenario("paper")
    train, held_out = scenario_set(base, "train"), scenario_set(base, "validation")
    assert len(train) == SET_SIZES["train"] and len(held_out) == SET_SIZES["validation"]
    assert not set(train) & set(held_out)
    assert len(set(train)) == len(train) and len(set(held_out)) == len(held_out)
    assert scenario_set(base, "validation", 10) == held_out[:10]
    assert _fingerprint(scenario_set(base, "train")) == _fingerprint(train)


def test_sets_are_bitwise_identical_in_another_process():
    code = ("import hashlib; from fj_gym.task.scenario import make_scenario; "
            "from fj_gym.task.scenario_sets import scenario_set; b = make_scenario('paper'); "
            "print(hashlib.sha256(repr(scenario_set(b, 'train')).encode()).hexdigest(), "
            "hashlib.sha256(repr(scenario_set(b, 'validation')).encode()).hexdigest())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    base = make_scenario("paper")
    assert out == [_fingerprint(scenario_set(base, "train")), _fingerprint(scenario_set(base, "validation"))]


def test_draws_follow_the_documented_distribution():
    base = make_scenario("paper")
    draws = scenario_set(base, "validation")
    dist = ScenarioDistribution()
    times = np.array([d.impact_time_s for d in draws])
    assert np.all(np.abs(times - base.impact_time_s) <= dist.impact_time_fraction * base.duration_s)
    unit = base.impact_direction / np.linalg.norm(base.impact_direction)
    angles = np.degrees(np.arccos(np.clip([d.impact_direction @ unit for d in draws], -1, 1)))
    assert np.all(angles <= dist.direction_cone_deg + 1e-9) and angles.max() > 10
    factors = np.array([d.clearance_mm / base.clearance_mm for d in draws])
    assert np.all(np.abs(factors - 1) <= dist.clearance_jitter + 1e-12) and factors.std() > 0.05
    ideal = scenario_set(make_scenario("clearance-0"), "train")
    assert all(np.all(d.clearance_mm == 0) for d in ideal)


def test_bad_set_arguments_name_themselves():
    base = make_scenario("short")
    with pytest.raises(ValueError, match="scenario_set"):
        scenario_set(base, "test")
    with pytest.raises(ValueError, match="set size"):
        scenario_set(base, "train", 0)
    with pytest.raises(ValueError, match="direction_cone_deg"):
        ScenarioDistribution(direction_cone_deg=-1.0)
    with pytest.raises(ValueError, match="randomize"):
        gym.make(fj_gym.ENV_ID, scenario="short", scenario_set="train", randomize={"payload_kg": (2, 1)})
    with pytest.raises(ValueError, match="ranges"):
        scenario_set(base, "train", 2, ranges=[("payload_kg", (0, 1))])
    env = gym.make(fj_gym.ENV_ID, scenario="short", scenario_set="train", set_size=2)
    with pytest.raises(ValueError, match="draw"):
        env.reset(options={"draw": 2})
    plain = gym.make(fj_gym.ENV_ID, scenario="short")
    with pytest.raises(ValueError, match="draw"):
        plain.reset(options={"draw": 0})


def test_env_exposes_the_same_draws():
    env = gym.make(fj_gym.ENV_ID, scenario="short", scenario_set="validation", set_size=3)
    draws = scenario_set(make_scenario("short"), "validation", 3)
    for k in range(3):
        env.reset(seed=5, options={"draw": k})
        assert env.unwrapped.scenario == draws[k]
    env.reset(seed=5)
    assert env.unwrapped.scenario in draws


def test_a_set_with_ranges_is_a_fixed_sample_of_them():
    base = make_scenario("short")
    ranges = {"clearance_mm": (0.0, 0.5), "payload_kg": (0.0, 5.0)}
    draws = scenario_set(base, "train", 64, ranges=ranges)
    clearances = np.array([d.clearance_mm for d in draws])
    payloads = np.array([d.payload_kg for d in draws])
    assert np.all((clearances >= 0) & (clearances <= 0.5)) and np.all((payloads >= 0) & (payloads <= 5))
    # the sample spans the ranges (uniform: 64 draws leave no half of a range empty)
    assert clearances.min() < 0.05 and clearances.max() > 0.45 and payloads.min() < 0.5 and payloads.max() > 4.5
    assert len({d.payload_kg for d in draws}) == 64 and len({d.seed for d in draws}) == 64
    # the distribution's jitter of the fields the ranges leave alone is kept
    times = np.array([d.impact_time_s for d in draws])
    assert times.std() > 0 and np.all(np.abs(times - base.impact_time_s) <= 0.08 * base.duration_s)
    assert scenario_set(base, "train", 64, ranges=ranges) == draws  # fixed
    assert scenario_set(base, "train", 8, ranges=ranges) == draws[:8]  # a prefix
    assert scenario_set(base, "validation", 8, ranges=ranges)[0] not in draws
    env = gym.make(fj_gym.ENV_ID, scenario="short", scenario_set="train", set_size=64, randomize=ranges)
    for k in (0, 5):
        env.reset(seed=1, options={"draw": k})
        assert env.unwrapped.scenario == draws[k]
    env.reset(seed=1)
    assert env.unwrapped.scenario in draws
    other = {"payload_kg": (1.0, 2.0)}
    env.reset(seed=1, options={"draw": 3, "randomize": other})  # reset options make their own fixed set
    assert env.unwrapped.scenario == scenario_set(base, "train", 64, ranges=other)[3]



def test_the_envs_keep_a_bounded_number_of_sets_and_rebuild_the_same_draws():
    from fj_gym.task.scenario_sets import _SETS, SET_CACHE_SIZE

    env = gym.make(fj_gym.ENV_ID, scenario="short", scenario_set="train", set_size=2)
    clearances = np.linspace(0.1, 0.4, SET_CACHE_SIZE + 4)
    env.reset(seed=0, options={"draw": 1, "clearance_mm": clearances[0]})
    first = env.unwrapped.scenario
    for clearance in clearances[1:]:  # every reset option makes its own set
        env.reset(seed=0, options={"draw": 1, "clearance_mm": clearance})
    assert len(_SETS) == SET_CACHE_SIZE
    env.reset(seed=0, options={"draw": 1, "clearance_mm": clearances[0]})  # forgotten, built again
    assert env.unwrapped.scenario == first


def _count_builds(monkeypatch):
    """Clear the set cache and record (set, size) of every set built from now on."""
    import fj_gym.task.scenario_sets as module

    built = []
    real = module._build_set
    monkeypatch.setattr(module, "_build_set", lambda *args: built.append(args[1:3]) or real(*args))
    module._SETS.clear()
    return built


def test_envs_share_built_sets_but_not_across_set_name_or_size(monkeypatch):
    built = _count_builds(monkeypatch)
    envs = [gym.make(fj_gym.ENV_ID, scenario="short", scenario_set="train", set_size=3) for _ in range(3)]
    for env in envs:
        env.unwrapped.begin_reset(0, {"draw": 2})
    assert built == [("train", 3)]  # three envs, one build
    assert envs[1].unwrapped.scenario is envs[0].unwrapped.scenario
    other_size = gym.make(fj_gym.ENV_ID, scenario="short", scenario_set="train", set_size=4)
    other_set = gym.make(fj_gym.ENV_ID, scenario="short", scenario_set="validation", set_size=3)
    for env in (other_size, other_set):
        env.unwrapped.begin_reset(0, {"draw": 2})
    assert built == [("train", 3), ("train", 4), ("validation", 3)]
    assert other_size.unwrapped.scenario == scenario_set(make_scenario("short"), "train", 4)[2]
    assert other_set.unwrapped.scenario == scenario_set(make_scenario("short"), "validation", 3)[2]


def test_a_cached_set_is_keyed_by_its_ranges_and_malformed_ranges_still_name_the_field(monkeypatch):
    built = _count_builds(monkeypatch)
    base = make_scenario("short")
    narrow = scenario_set(base, "train", 4, ranges={"payload_kg": (1.0, 2.0)})
    assert scenario_set(base, "train", 4, ranges={"payload_kg": [1.0, 2.0]}) is narrow  # same bounds, one build
    wide = scenario_set(base, "train", 4, ranges={"payload_kg": (1.0, 3.0)})
    assert len(built) == 2 and wide != narrow
    # a scalar bound and a 6-vector of it draw alike but are kept apart, so no shape is mistaken for another
    scalar = scenario_set(base, "train", 2, ranges={"clearance_mm": (0.1, 0.2)})
    vector = scenario_set(base, "train", 2, ranges={"clearance_mm": ([0.1] * 6, [0.2] * 6)})
    assert len(built) == 4 and scalar == vector
    for bad in ({"payload_kg": 3.0}, {"payload_kg": ("a", 2.0)}, {"payload_kg": (2.0, 1.0)}):
        with pytest.raises(ValueError, match="payload_kg"):
            scenario_set(base, "train", 2, ranges=bad)
    assert len(built) == 7  # each malformed set is built (and refused), never served from the cache

# ------------------------------------------------------------------ TuningProblem
GAINS = np.array([[0.0, 0.0, 15.0], [2.0, 3.0, 10.0], [-1.0, 0.5, 5.0]])


@pytest.fixture(scope="module")
def small_problem():
    problem = fj_gym.TuningProblem({"scenario": "short"}, budget=10, seed=3, train_size=2, validation_size=3)
    yield problem
    problem.close()


def test_training_cost_is_the_mean_over_the_draws_and_equals_serial_runs(small_problem):
    costs, infos = small_problem.evaluate(GAINS)
    draws = scenario_set(make_scenario("short"), "train", 2)
    env = gym.make(fj_gym.ENV_ID, scenario="short", scenario_set="train", set_size=2)
    for row, x in enumerate(GAINS):
        serial = []
        for k in range(2):
            env.reset(seed=3, options={"draw": k})
            assert env.unwrapped.scenario == draws[k]
            serial.append(-env.step(x)[1])
        np.testing.assert_array_equal(infos[row]["draw_costs"], serial)  # bitwise: batched = serial
        assert costs[row] == np.mean(serial)
    assert small_problem.evaluations == 3


def test_validate_is_never_charged_and_is_cached(small_problem):
    before = small_problem.evaluations
    result = small_problem.validate(GAINS[:2])
    assert small_problem.evaluations == before
    assert small_problem.validation_evaluations == 2 * 3
    assert result.costs.shape == (2, 3)
    np.testing.assert_array_equal(result.mean, result.costs.mean(axis=1))
    np.testing.assert_allclose(result.se, result.costs.std(axis=1, ddof=1) / np.sqrt(3))
    again = small_problem.validate(GAINS[1])
    assert small_problem.validation_evaluations == 2 * 3
    np.testing.assert_array_equal(again.costs[0], result.costs[1])
    assert set(result.infos[0]) >= {"ripple_Nm", "settling_s", "tracking_window_rms_rad", "diverged_fraction"}
    with pytest.raises(ValueError, match="outside the bounds"):
        small_problem.validate([100.0, 0.0, 0.0])


def test_validation_draws_are_disjoint_from_training_draws(small_problem):
    base = make_scenario("short")
    assert not set(scenario_set(base, "train", 2)) & set(scenario_set(base, "validation", 3))


def test_configuration_errors_raise_before_anything_is_charged():
    with pytest.raises(ValueError, match="impact_time_s"):
        fj_gym.TuningProblem({"scenario": "short", "impact_time_s": 0.999}, budget=5, train_size=2,
                             validation_size=2)
    with pytest.raises(ValueError, match="scenario_set"):
        fj_gym.TuningProblem({"scenario": "short"}, budget=5, scenario_set="validation")


def test_single_scenario_objective_stays_available():
    problem = fj_gym.TuningProblem({"scenario": "short"}, budget=2, seed=0, scenario_set=None, validation_size=2)
    costs, infos = problem.evaluate(GAINS[:1])
    env = gym.make(fj_gym.ENV_ID, scenario="short")
    env.reset(seed=0)
    assert costs[0] == -env.step(GAINS[0])[1]
    assert infos[0]["draw_costs"].shape == (1,)
    with pytest.raises(BudgetExceededError):
        problem.evaluate(GAINS)
    problem.close()
