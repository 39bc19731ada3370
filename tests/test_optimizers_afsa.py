"""AFSA: the 1-D reference result, each behaviour, the schedules, and honest counting."""

import numpy as np
import pytest

import optimizers
from optimizers import FunctionProblem, make, minimize_problem
from optimizers import afsa_behaviours as fish
from optimizers.benchmarks import LI_1D_BOUNDS, LI_1D_MAXIMUM, li_1d_cost, rastrigin, sphere

#: the reference code's settings for this function (Shi Feng et al. 2011):
#: 50 fish, visual 1, step 0.1 (absolute units on the box [-1, 2]), try_number 100, delta 0.618
LITERATURE = dict(n_fish=50, visual=1.0, step=0.1, try_number=100, crowding=0.618, scale="absolute")
REFERENCE_BUDGET = 20000


def settings_2d(**overrides):
    values = dict(visual=1.0, step=0.1, try_number=3, crowding=0.618, food="rank",
                  lower=np.array([-5.0, -5.0]), upper=np.array([5.0, 5.0]), unit=np.ones(2))
    values.update(overrides)
    return fish.FishSettings(**values)


def finish(program, cost):
    with pytest.raises(StopIteration) as done:
        program.send(cost)
    return done.value.value


# ---------------------------------------------------------- reference result
@pytest.mark.parametrize("food", ["rank", "negated_cost"])
def test_reference_function_reaches_3_850_in_all_seeds(food):
    """max x sin(10 pi x) + 2 on [-1, 2] = 3.85027 at x = 1.8505: >= 3.850 in 10/10 seeds."""
    for seed in range(10):
        result = optimizers.minimize("afsa", li_1d_cost, LI_1D_BOUNDS, REFERENCE_BUDGET, seed,
                                     food=food, **LITERATURE)
        assert -result.best_cost >= 3.850, (seed, -result.best_cost)
        assert -result.best_cost <= LI_1D_MAXIMUM + 1e-9
        assert abs(result.best_x[0] - 1.8505) < 1e-3


# --------------------------------------------------------------- behaviours
def test_prey_moves_toward_a_better_probe():
    settings = settings_2d()
    x = np.array([0.0, 0.0])
    program = fish.prey(x, 1.0, settings, np.random.default_rng(0))
    kind, probe = next(program)
    assert kind == fish.PROBE and np.max(np.abs(probe - x)) <= settings.visual
    kind, move = program.send(0.5)  # the probe is better than the fish (cost 1.0)
    assert kind == fish.MOVE
    travel = move - x
    assert 0.0 < np.linalg.norm(travel) <= settings.step + 1e-12
    direction = (probe - x) / np.linalg.norm(probe - x)
    assert travel @ direction == pytest.approx(np.linalg.norm(travel)), "moves straight toward the probe"
    outcome = finish(program, 0.7)
    assert outcome.behaviour == "prey" and outcome.cost == 0.7
    np.testing.assert_array_equal(outcome.position, move)


def test_prey_without_a_better_probe_moves_at_random_within_a_step():
    settings = settings_2d(try_number=4)
    x = np.array([1.0, -1.0])
    program = fish.prey(x, 1.0, settings, np.random.default_rng(1))
    request = next(program)
    probes = 0
    while request[0] == fish.PROBE:
        probes += 1
        request = program.send(2.0)  # never better
    assert probes == settings.try_number
    move = request[1]
    assert np.max(np.abs(move - x)) <= settings.step
    assert finish(program, 3.0).behaviour == "random"


def test_random_move_and_probes_stay_in_bounds_from_a_corner():
    settings = settings_2d(try_number=5, step=2.0, visual=3.0)
    corner = settings.upper.copy()
    for seed in range(50):
        program = fish.prey(corner, 0.0, settings, np.random.default_rng(seed))
        request = next(program)
        while True:
            kind, point = request
            assert np.all(point >= settings.lower) and np.all(point <= settings.upper)
            if kind == fish.MOVE:
                break
            request = program.send(1.0)  # worse: keep probing, then move at random


def test_crowding_test_is_lis_inequality():
    assert fish.crowding_allows(food_target=0.5, n_neighbours=2, food_self=0.3, crowding=0.618)  # 0.25 > 0.185
    assert not fish.crowding_allows(food_target=0.5, n_neighbours=4, food_self=0.3, crowding=0.618)  # 0.125


def _school(costs):
    # fish 0 at the origin, partners within visual 1 at (0.5, 0) and (0, 0.5), one fish far away
    positions = np.array([[0.0, 0.0], [0.5, 0.0], [0.0, 0.5], [4.0, 4.0]])
    return fish.School(positions, np.array(costs, dtype=float))


def test_swarm_moves_to_the_centre_when_not_crowded():
    school = _school([3.0, 2.0, 2.0, 4.0])
    program = fish.swarm(school, 0, settings_2d(), np.random.default_rng(0))
    kind, centre = next(program)
    assert kind == fish.PROBE
    np.testing.assert_allclose(centre, [0.25, 0.25])  # mean of the two partners in sight
    # centre cost 1.0: Y_c = 1, Y_0 = 2/4, n_f = 2 -> 0.5 > 0.618 * 0.5
    kind, move = program.send(1.0)
    assert kind == fish.MOVE
    assert np.linalg.norm(move) <= 0.1 + 1e-12 and move[0] == pytest.approx(move[1]) and move[0] >= 0
    assert finish(program, 2.5).behaviour == "swarm"


def test_swarm_falls_back_to_prey_when_crowded():
    school = _school([1.0, 2.0, 3.0, 4.0])
    program = fish.swarm(school, 0, settings_2d(), np.random.default_rng(0))
    kind, _ = next(program)
    assert kind == fish.PROBE
    # centre cost 2.5: Y_c = 2/4, Y_0 = 1, n_f = 2 -> 0.25 < 0.618: crowded, so the fish preys
    kind, point = program.send(2.5)
    assert kind == fish.PROBE, "after a failed crowding test the next request is a prey probe"
    assert np.max(np.abs(point)) <= 1.0
    # with a tiny crowding factor the same school is not crowded
    program = fish.swarm(school, 0, settings_2d(crowding=1e-3), np.random.default_rng(0))
    next(program)
    assert program.send(2.5)[0] == fish.MOVE


def test_follow_moves_to_the_best_partner_when_not_crowded():
    school = _school([3.0, 2.0, 1.0, 0.0])  # fish 3 is best but out of sight
    program = fish.follow(school, 0, settings_2d(), np.random.default_rng(0))
    kind, move = next(program)
    assert kind == fish.MOVE, "the best partner's cost is known: following needs no probe"
    assert move[0] == pytest.approx(0.0) and 0.0 <= move[1] <= 0.1  # toward (0, 0.5)
    assert finish(program, 2.0).behaviour == "follow"


def test_follow_falls_back_to_prey_when_crowded():
    school = _school([1.0, 1.5, 2.0, 0.0])
    # best partner (cost 1.5): Y = 2/4, Y_0 = 3/4, n_f = 2 -> 0.25 < 0.618 * 0.75
    program = fish.follow(school, 0, settings_2d(), np.random.default_rng(0))
    assert next(program)[0] == fish.PROBE


def test_a_fish_without_partners_preys():
    school = _school([3.0, 2.0, 2.0, 4.0])
    for behaviour in (fish.swarm, fish.follow):
        program = behaviour(school, 3, settings_2d(), np.random.default_rng(0))
        kind, probe = next(program)
        assert kind == fish.PROBE and np.max(np.abs(probe - [4.0, 4.0])) <= 1.0 + 1e-12


def test_rank_food_ignores_sign_and_scale_of_costs():
    costs = np.array([-3.0, 1.0, 7.0, 7.0])
    for value in (-3.0, 1.0, 7.0, 20.0, np.inf):
        plain = fish.food_concentration(value, costs, "rank")
        transformed = fish.food_concentration(5.0 * value - 2.0, 5.0 * costs - 2.0, "rank")
        assert plain == transformed
    assert fish.food_concentration(-3.0, costs, "rank") == 1.0
    assert fish.food_concentration(np.inf, costs, "rank") == 0.0
    assert fish.food_concentration(-2.0, costs, "negated_cost") == 2.0
    with pytest.raises(ValueError):
        fish.food_concentration(0.5, costs, "negated_cost")


def test_box_scale_measures_visual_and_step_in_box_widths():
    # In a 100-wide box a fish 5 units away is out of sight in absolute units (visual 1)
    # but in sight in box units (visual 0.1 = 10 units).
    positions = np.array([[0.0, 0.0], [5.0, 0.0]])
    school = fish.School(positions, np.array([2.0, 1.0]))
    lower, upper = np.array([-50.0, -50.0]), np.array([50.0, 50.0])
    absolute = settings_2d(lower=lower, upper=upper)
    box = settings_2d(lower=lower, upper=upper, visual=0.1, step=0.01, unit=upper - lower)
    assert fish.neighbours(school, 0, absolute).size == 0
    assert fish.neighbours(school, 0, box).tolist() == [1]
    move = fish.step_toward(positions[0], positions[1], 1.0, box)
    np.testing.assert_allclose(move, [1.0, 0.0])  # a full step is 0.01 * 100


# ------------------------------------------------------- schedules, counting
def _run_afsa(schedule, objective, bounds, budget, **settings):
    seen = []

    def recording(X):
        seen.extend(map(tuple, X))
        return objective(X)

    tuner = make("afsa", bounds=bounds, seed=3, budget=budget, schedule=schedule, **settings)
    result = minimize_problem(tuner, FunctionProblem(recording, bounds, budget))
    return tuner, result, seen


def test_batched_and_sequential_agree_when_no_fish_sees_another():
    """Claim: with no partner in sight both schedules give the same school, points and best."""
    bounds = [[-5.12, 5.12]] * 3
    runs = {
        schedule: _run_afsa(schedule, rastrigin, bounds, 10**6, visual=1e-9, n_fish=10,
                            try_number=5, max_generations=6)
        for schedule in ("batched", "sequential")
    }
    (batched, r_batched, seen_batched), (sequential, r_sequential, seen_sequential) = (
        runs["batched"], runs["sequential"])
    np.testing.assert_array_equal(batched.positions, sequential.positions)
    np.testing.assert_array_equal(batched.costs, sequential.costs)
    assert sorted(seen_batched) == sorted(seen_sequential)
    assert r_batched.evaluations == r_sequential.evaluations
    assert r_batched.best_cost == r_sequential.best_cost
    assert r_batched.stop == r_sequential.stop == {"max_generations": 6}


def test_schedules_differ_once_fish_see_each_other():
    bounds = [[-5.12, 5.12]] * 2
    runs = [_run_afsa(s, sphere, bounds, 10**6, n_fish=10, visual=3.0, try_number=5, max_generations=4)
            for s in ("batched", "sequential")]
    assert not np.array_equal(runs[0][0].positions, runs[1][0].positions)


def test_batched_schedule_asks_all_fish_moves_in_one_batch():
    tuner = make("afsa", bounds=[[-5.0, 5.0]] * 2, seed=0, n_fish=8, try_number=3, max_generations=1)
    batches = []
    while not tuner.stop():
        X = tuner.ask()
        batches.append(len(X))
        tuner.tell(X, sphere(X))
    assert batches[0] == 8, "the initial school is one batch"
    assert batches[-1] <= 2 * 8 and len(batches) <= 1 + (3 + 1) + 1
    assert tuner.generation == 1


def test_padding_regroups_evaluations_and_changes_nothing_else():
    """Claim: padding probe rounds with decided moves evaluates the same points (each once) and
    leaves every fish where it would be; it only removes rounds of an odd number of points."""
    bounds = [[-5.12, 5.12]] * 3
    runs = {}
    for pad in (1, 2, 3):
        tuner = make("afsa", bounds=bounds, seed=5, n_fish=12, visual=1.5, step=0.3, try_number=8,
                     max_generations=8, pad_multiple=pad)
        sizes, seen = [], []
        while not tuner.stop():
            X = tuner.ask()
            sizes.append(len(X))
            seen.extend(map(tuple, X))
            tuner.tell(X, rastrigin(X))
        runs[pad] = (tuner, np.array(sizes), seen)
    plain, _, seen_plain = runs[1]
    assert len(seen_plain) == len(set(seen_plain))
    for pad in (2, 3):
        tuner, sizes, seen = runs[pad]
        assert sorted(seen) == sorted(seen_plain), "padding changed which points are evaluated"
        np.testing.assert_array_equal(tuner.positions, plain.positions)
        np.testing.assert_array_equal(tuner.costs, plain.costs)
        assert tuner.result.best_cost == plain.result.best_cost
        assert len(sizes) <= len(runs[1][1])
    odd = lambda sizes: int(np.sum(sizes % 2 == 1))
    assert odd(runs[1][1]) > 10, "the unpadded schedule should have odd rounds to remove"
    assert odd(runs[2][1]) < odd(runs[1][1]) / 4


@pytest.mark.parametrize("schedule", ["batched", "sequential"])
def test_never_asks_a_known_point_and_never_exceeds_the_budget(schedule):
    # A 1-D box whose walls are hit often: clipped points repeat and must not be re-asked.
    bounds = [[-1.0, 2.0]]
    tuner = make("afsa", bounds=bounds, seed=4, budget=777, schedule=schedule, n_fish=12, try_number=10)
    asked = []
    original_ask = tuner.ask

    def recording_ask():
        batch = original_ask()
        asked.extend(map(tuple, batch))
        return batch

    tuner.ask = recording_ask
    problem = FunctionProblem(li_1d_cost, bounds, 777)
    result = minimize_problem(tuner, problem)
    assert len(asked) == len(set(asked)), "AFSA re-asked a point it already knew"
    assert result.evaluations == problem.evaluations == 777
    assert tuner.generation > 1


def test_behaviour_counts_cover_every_fish_move():
    tuner = make("afsa", bounds=[[-5.12, 5.12]] * 2, seed=2, n_fish=20, visual=2.0, try_number=3,
                 max_generations=5)
    minimize_problem(tuner, FunctionProblem(lambda X: rastrigin(X), [[-5.12, 5.12]] * 2, 10**6))
    assert sum(tuner.behaviour_counts.values()) == 20 * 5
    assert set(tuner.behaviour_counts) <= {"swarm", "follow", "prey", "random"}


# ----------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "settings",
    [dict(try_number=0), dict(crowding=0.0), dict(scale="relative"), dict(schedule="async"),
     dict(food="raw"), dict(max_generations=0), dict(pad_multiple=0)],
)
def test_bad_settings_raise_value_error(settings):
    # n_fish, visual, step, budget and bounds: tests/test_optimizers_bad_input.py
    (setting,) = settings
    with pytest.raises(ValueError, match=setting):
        make("afsa", bounds=[[-1.0, 1.0]], seed=0, budget=10, **settings)


def test_afsa_run_survives_failing_candidates():
    def fragile(X):
        if np.any(X[:, 0] > 1.0):
            raise RuntimeError("simulation diverged")
        return li_1d_cost(X)

    result = optimizers.minimize("afsa", fragile, LI_1D_BOUNDS, 3000, seed=0, **LITERATURE)
    assert result.evaluations == 3000 and result.failed_evaluations > 0
    assert result.best_x[0] <= 1.0 and np.isfinite(result.best_cost)
