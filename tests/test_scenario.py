"""The closed-loop task scenario: reference trajectory, τ_pre, registry, randomization."""
import dataclasses
import pickle

import numpy as np
import pytest

from fj_gym.dynamics.rigid import rigid_bias, rigid_gravity, rigid_mass_matrix
from fj_gym.task.scenario import (SCENARIOS, Reference, Scenario, desired_state, journal_loads,
                                  make_scenario, randomized, reference, reversal_report, sign_changes)

SWEEP = {"clearance-0": 0.0, "clearance-0.1": 0.1, "clearance-0.25": 0.25, "clearance-0.5": 0.5}


@pytest.fixture(scope="module")
def paper():
    return make_scenario("paper")


@pytest.fixture(scope="module")
def paper_ref(paper):
    return reference(paper)


# ------------------------------------------------------------------ registry
def test_registry_names_and_clearances(paper):
    assert {"paper", "short", *SWEEP} <= set(SCENARIOS)
    np.testing.assert_array_equal(paper.clearance_mm, np.full(6, 0.25))
    assert paper.duration_s == 5.0 and paper.impact_time_s == 3.0 and paper.control_period_s == 1e-3
    for name, c in SWEEP.items():
        s = make_scenario(name)
        assert s.name == name
        np.testing.assert_array_equal(s.clearance_mm, np.full(6, c))
        # same task: only the name and the clearance differ from `paper`
        assert s.replace(name="paper", clearance_mm=0.25) == paper
    short = make_scenario("short")
    assert short.duration_s == 1.0 and short.impact_time_s == 0.5


def test_make_scenario_errors_and_overrides():
    with pytest.raises(ValueError, match="valid names: .*paper.*clearance-0.5"):
        make_scenario("nope")
    s = make_scenario("paper", payload_kg=2.0, seed=7)
    assert s.payload_kg == 2.0 and s.seed == 7 and s.name == "paper"
    with pytest.raises(ValueError, match="unknown Scenario fields"):
        make_scenario("paper", clearance=1.0)


def test_sweep_shares_the_reference(paper_ref):
    # τ_pre comes from the clearance-free nominal model, so it does not depend on the clearance.
    other = reference(make_scenario("clearance-0.5"))
    np.testing.assert_array_equal(other.tau_pre, paper_ref.tau_pre)
    np.testing.assert_array_equal(other.x_d, paper_ref.x_d)


# ---------------------------------------------------------------- validation
@pytest.mark.parametrize("field, value", [
    ("duration_s", float("nan")), ("duration_s", float("inf")), ("duration_s", 0.0), ("duration_s", -1.0),
    ("control_period_s", 0.0), ("control_period_s", -1e-3), ("control_period_s", 7e-4),
    ("control_period_s", float("nan")),
    ("clearance_mm", -0.1), ("clearance_mm", [0.1] * 5), ("clearance_mm", [0.1] * 5 + [float("nan")]),
    ("payload_kg", -1.0), ("payload_kg", float("inf")), ("nominal_payload_kg", -0.5),
    ("impact_time_s", 0.0), ("impact_time_s", 5.0), ("impact_time_s", 6.0), ("impact_time_s", float("nan")),
    ("impact_duration_s", 0.0), ("impact_duration_s", float("inf")),
    ("impact_peak_N", -1.0), ("impact_peak_N", float("nan")),
    ("impact_direction", [0.0, 0.0, 0.0]), ("impact_direction", [1.0, 0.0]),
    ("impact_direction", [1.0, float("nan"), 0.0]),
    ("q0", [0.0] * 5), ("q0", [0.0] * 5 + [float("inf")]),
    ("amplitudes_rad", [0.1] * 5 + [-0.1]), ("amplitudes_rad", 1.5), ("amplitudes_rad", [0.1] * 7),
    ("periods_s", [1.0] * 5 + [0.0]), ("periods_s", [1.0] * 5 + [float("nan")]),
    ("phases_rad", [0.0] * 4),
    ("ramp_s", 0.0), ("ramp_s", 3.5), ("ramp_s", float("nan")),
    ("seed", -1), ("seed", 1.5), ("name", ""),
])
def test_validation_names_the_field(paper, field, value):
    with pytest.raises(ValueError, match=field):
        paper.replace(**{field: value})


def test_impact_pulse_must_end_in_the_episode(paper):
    with pytest.raises(ValueError, match="impact_duration_s"):
        paper.replace(impact_time_s=4.995, impact_duration_s=0.01)
    paper.replace(impact_time_s=4.99, impact_duration_s=0.01)


def test_amplitude_with_phase_stays_within_one_radian(paper):
    with pytest.raises(ValueError, match="amplitudes_rad"):
        paper.replace(amplitudes_rad=0.6, phases_rad=np.pi / 2)
    s = paper.replace(amplitudes_rad=0.5, phases_rad=np.pi / 2)
    x, _, _, _ = desired_state(s, np.linspace(0, 5, 2001))
    assert np.abs(x - s.q0).max() <= 1.0 + 1e-12
    np.testing.assert_allclose(x[0], s.q0, atol=1e-15)


def test_frozen_readonly_hashable(paper):
    with pytest.raises(dataclasses.FrozenInstanceError):
        paper.duration_s = 1.0
    with pytest.raises(ValueError):
        paper.q0[0] = 1.0
    assert paper == make_scenario("paper") and hash(paper) == hash(make_scenario("paper"))
    assert paper != paper.replace(seed=1)
    hash(paper)  # the key is kept once built: a copy made after it still tells every field apart
    assert hash(paper.replace(payload_kg=1.0)) != hash(paper) and paper.replace(payload_kg=1.0) != paper
    copy = pickle.loads(pickle.dumps(paper))
    assert "_identity" not in copy.__dict__  # the kept key does not travel
    assert copy == paper and hash(copy) == hash(paper)
    np.testing.assert_allclose(np.linalg.norm(paper.impact_direction), 1.0)
    assert paper.replace(impact_direction=[0, 0, -3]).impact_direction.tolist() == [0, 0, -1]
    assert "Scenario(name='paper'" in repr(paper)


def test_plant_and_nominal_arms(paper):
    s = paper.replace(clearance_mm=[0.1, 0.2, 0.3, 0.4, 0.5, 0.0], payload_kg=3.0)
    plant, nominal = s.arm(), s.nominal_arm()
    np.testing.assert_allclose(plant.clearance, [1e-4, 2e-4, 3e-4, 4e-4, 5e-4, 0.0])
    assert plant.payload_kg == 3.0
    np.testing.assert_array_equal(nominal.clearance, np.zeros(6))
    assert nominal.payload_kg == 0.0
    np.testing.assert_array_equal(nominal.mass, plant.mass)
    np.testing.assert_array_equal(nominal.inertia, plant.inertia)
    assert s.replace(nominal_payload_kg=3.0).nominal_arm().payload_kg == 3.0
    assert s.arm(restitution=0.5).restitution[0] == 0.5
    with pytest.raises(ValueError, match="clearance_mm"):
        s.arm(clearance_mm=0.1)


def test_impact_definition(paper):
    t0, duration, peak, direction = paper.impact()
    assert (t0, duration, peak) == (3.0, 0.01, 200.0)
    np.testing.assert_allclose(np.linalg.norm(direction), 1.0)
    force = paper.impact_force([2.99, 3.0, 3.005, 3.01, 3.02])
    np.testing.assert_allclose(np.linalg.norm(force, axis=1), [0.0, 0.0, 200.0, 0.0, 0.0], atol=1e-9)
    assert paper.replace(impact_peak_N=0.0).impact() is None


# ----------------------------------------------------------------- reference
def test_reference_grid(paper, paper_ref):
    assert isinstance(paper_ref, Reference)
    n = paper.n_ticks
    assert n == 5000 and paper_ref.n_ticks == n
    np.testing.assert_allclose(paper_ref.t, np.arange(n + 1) * 1e-3, rtol=0, atol=1e-12)
    for name in ("x_d", "xd_dot", "xd_ddot", "xd_dddot", "tau_pre"):
        array = getattr(paper_ref, name)
        assert array.shape == (n + 1, 6) and np.all(np.isfinite(array))
        assert not array.flags.writeable
    assert paper_ref.xd is paper_ref.x_d
    assert reference(paper) is paper_ref  # cached


def test_starts_at_rest_on_q0(paper_ref, paper):
    np.testing.assert_array_equal(paper_ref.x_d[0], paper.q0)
    np.testing.assert_array_equal(paper_ref.xd_dot[0], 0.0)
    np.testing.assert_array_equal(paper_ref.xd_ddot[0], 0.0)
    np.testing.assert_array_equal(paper_ref.xd_dddot[0], 0.0)


def _central(scenario, t, h, order):
    xs = [desired_state(scenario, t + k * h)[order - 1] for k in (-1, 1)]
    return (xs[1] - xs[0]) / (2 * h)


@pytest.mark.parametrize("order", [1, 2, 3])
def test_derivatives_match_finite_differences_to_second_order(paper, order):
    rng = np.random.default_rng(0)
    # random times, plus times straddling the ends of the ramp-in window
    t = np.concatenate([rng.uniform(0.01, 4.99, 40), [0.002, paper.ramp_s - 0.004, paper.ramp_s + 0.004]])
    exact = desired_state(paper, t)[order]
    errors = [np.abs(_central(paper, t, h, order) - exact).max() for h in (2e-3, 1e-3)]
    assert errors[1] < 1e-4 * max(1.0, np.abs(exact).max())
    assert 3.0 < errors[0] / errors[1] < 5.0  # O(h²)


def test_sampled_derivatives_consistent_with_ticks(paper, paper_ref):
    h = paper.control_period_s
    ref = paper_ref
    vel = (ref.x_d[2:] - ref.x_d[:-2]) / (2 * h)
    acc = (ref.x_d[2:] - 2 * ref.x_d[1:-1] + ref.x_d[:-2]) / h ** 2
    jerk = (ref.xd_ddot[2:] - ref.xd_ddot[:-2]) / (2 * h)
    np.testing.assert_allclose(vel, ref.xd_dot[1:-1], atol=2e-5)
    np.testing.assert_allclose(acc, ref.xd_ddot[1:-1], atol=2e-4)
    np.testing.assert_allclose(jerk, ref.xd_dddot[1:-1], atol=5e-3)


def test_ramp_joins_smoothly(paper):
    eps = 1e-9
    before = desired_state(paper, paper.ramp_s - eps)
    after = desired_state(paper, paper.ramp_s + eps)
    for b, a in zip(before, after):
        np.testing.assert_allclose(b, a, atol=1e-6)


def test_motion_limits_and_all_joints_move():
    for name in ("paper", "short"):
        s = make_scenario(name)
        ref = reference(s)
        assert np.abs(ref.xd_dot).max() <= 1.0
        assert np.abs(ref.xd_ddot).max() <= 5.0
        assert np.abs(ref.x_d - s.q0).max() <= 1.0
        swing = ref.x_d.max(axis=0) - ref.x_d.min(axis=0)
        assert np.all(swing > 0.1), swing  # multi-joint: every joint moves
    # after the ramp the speed bound A·ω is reached, not exceeded
    s = make_scenario("paper")
    bound = s.amplitudes_rad * 2 * np.pi / s.periods_s
    assert np.all(np.abs(reference(s).xd_dot).max(axis=0) <= bound + 1e-12)


def test_tau_pre_is_nominal_rigid_inverse_dynamics(paper, paper_ref):
    """Independent path: rigid_mass_matrix and rigid_bias of the nominal model."""
    nominal = paper.nominal_arm()
    rng = np.random.default_rng(1)
    for k in rng.choice(paper.n_ticks + 1, size=12, replace=False):
        q, qd, qdd = paper_ref.x_d[k], paper_ref.xd_dot[k], paper_ref.xd_ddot[k]
        expected = rigid_mass_matrix(nominal, q) @ qdd + rigid_bias(nominal, q, qd)
        np.testing.assert_allclose(paper_ref.tau_pre[k], expected, rtol=1e-10, atol=1e-9)
    # the nominal payload enters τ_pre; the plant payload does not
    np.testing.assert_array_equal(reference(paper.replace(payload_kg=5.0)).tau_pre, paper_ref.tau_pre)
    assert not np.allclose(reference(paper.replace(nominal_payload_kg=5.0)).tau_pre, paper_ref.tau_pre)


# ------------------------------------------------------------- load reversal
def test_tau_pre_reverses_in_every_joint_before_and_after_the_impact(paper, paper_ref):
    for j in range(6):
        tau = paper_ref.tau_pre[:, j]
        hysteresis = 0.05 * np.abs(tau).max()
        times = sign_changes(paper_ref.t, tau, after=paper.ramp_s, hysteresis=hysteresis)
        assert np.any(times < paper.impact_time_s), f"joint {j + 1}: no reversal before the impact"
        assert np.any(times > paper.impact_time_s), f"joint {j + 1}: no reversal after the impact"


def test_shoulder_and_elbow_gravity_torques_cross_zero(paper, paper_ref):
    nominal = paper.nominal_arm()
    rows = np.arange(0, paper.n_ticks + 1, 10)
    gravity = np.array([rigid_gravity(nominal, paper_ref.x_d[k]) for k in rows])
    for j in (1, 2):
        after = paper_ref.t[rows] >= paper.ramp_s
        assert gravity[after, j].max() > 5.0 and gravity[after, j].min() < -5.0, f"joint {j + 1}"


def test_journal_load_directions(paper, paper_ref):
    loads = journal_loads(paper, paper_ref)
    assert loads.shape == (paper.n_ticks + 1, 6, 2) and np.all(np.isfinite(loads))
    # at rest the bearing carries gravity: total weight on the base bearing is axial (vertical axis),
    # so joint 1's in-plane load vanishes at t = 0
    np.testing.assert_allclose(loads[0, 0], 0.0, atol=1e-9)
    report = reversal_report(paper, paper_ref)
    turn = {r["joint"]: r["load_turn_deg"] for r in report}
    # base (1) and wrist-2 (5) journal loads swing all the way round: the journals cross the clearance
    assert turn[1] >= 180.0 and turn[5] >= 180.0
    # documented: shoulder and elbow journal loads stay gravity-dominated (they turn < 90°);
    # there the reversal is of the torque, not of the bearing load
    assert turn[2] < 90.0 and turn[3] < 90.0
    for r in report:
        assert len(r["tau_sign_changes"]) >= 2


def test_sign_changes_hysteresis():
    t = np.linspace(0, 1, 11)
    signal = np.array([1, 0.5, 0.01, -0.01, 0.01, -1, -1, 0.02, 1, 1, 1.0])
    np.testing.assert_allclose(sign_changes(t, signal), [0.3, 0.4, 0.5, 0.7])
    np.testing.assert_allclose(sign_changes(t, signal, hysteresis=0.1), [0.5, 0.8])
    np.testing.assert_allclose(sign_changes(t, signal, after=0.6, hysteresis=0.1), [0.8])


# -------------------------------------------------------------- randomization
RANGES = {"clearance_mm": (0.0, 0.5), "payload_kg": (0.0, 5.0), "impact_peak_N": (100.0, 300.0),
          "impact_time_s": (2.0, 4.0)}


def test_randomized_deterministic_per_seed(paper):
    a = randomized(paper, np.random.default_rng(42), RANGES)
    b = randomized(paper, np.random.default_rng(42), dict(reversed(list(RANGES.items()))))
    c = randomized(paper, np.random.default_rng(43), RANGES)
    assert a == b
    assert a != c
    assert not np.array_equal(a.clearance_mm, c.clearance_mm)
    assert len(set(a.clearance_mm.tolist())) == 6  # independent per joint
    assert a.name == "paper~random" and randomized(a, np.random.default_rng(0), {}).name == "paper~random"


def test_randomized_respects_ranges(paper):
    rng = np.random.default_rng(5)
    for _ in range(50):
        s = randomized(paper, rng, RANGES)
        for key, (lo, hi) in RANGES.items():
            value = np.asarray(getattr(s, key))
            assert np.all((lo <= value) & (value <= hi)), key
        # fields not listed are untouched
        assert s.impact_duration_s == paper.impact_duration_s
        np.testing.assert_array_equal(s.q0, paper.q0)
    s = randomized(paper, rng, {"clearance_mm": ([0.0] * 5 + [0.4], [0.0] * 5 + [0.5])})
    assert np.all(s.clearance_mm[:5] == 0.0) and 0.4 <= s.clearance_mm[5] <= 0.5
    assert randomized(paper, rng, {"payload_kg": (2.0, 2.0)}).payload_kg == 2.0


@pytest.mark.parametrize("ranges, match", [
    ({"stiffness": (1.0, 2.0)}, "stiffness"),
    ({"payload_kg": (5.0, 1.0)}, "payload_kg"),
    ({"payload_kg": (0.0, float("inf"))}, "payload_kg"),
    ({"payload_kg": 3.0}, "payload_kg"),
    ({"clearance_mm": ([0.0] * 4, [0.5] * 4)}, "clearance_mm"),
    ({"impact_time_s": (4.0, 6.0)}, "impact_time_s"),
])
def test_randomized_errors(paper, ranges, match):
    with pytest.raises(ValueError, match=match):
        # (4, 6) for impact_time_s: draws beyond the episode are refused by the Scenario itself
        for seed in range(20):
            randomized(paper, np.random.default_rng(seed), ranges)


def test_randomized_rejects_non_generator(paper):
    with pytest.raises(ValueError, match="rng"):
        randomized(paper, 3, RANGES)


def test_scenario_rng_is_seeded(paper):
    assert paper.rng().integers(1 << 30) == paper.rng().integers(1 << 30)
    assert Scenario() == paper
