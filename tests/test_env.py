"""FlexJointClearance-v0: checkers, determinism, vector env, bad input, wrappers (issue 4)."""
from __future__ import annotations

import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest

import fj_gym
from fj_gym.task.scenario import make_scenario
from fj_gym.task.metrics import COST_CAP, is_divergence_cost

# A 0.3 s task (impact at 0.2 s) keeps checker and PPO runs cheap; the physics is the full model.
TINY = make_scenario("short").replace(name="tiny", duration_s=0.3, impact_time_s=0.2, ramp_s=0.1)
CONFIGS = [dict(mode="tuning"), dict(mode="tuning", per_joint=True),
           dict(mode="scheduling"), dict(mode="scheduling", per_joint=True)]
FJ_SPECS = [spec_id for spec_id, spec in gym.registry.items()
            if str(spec.entry_point).startswith("fj_gym.")]


def same(a, b) -> bool:
    """Exact equality of nested obs/info structures (arrays bitwise, NaN never expected)."""
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return isinstance(b, (list, tuple)) and len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and a.dtype == b.dtype and a.shape == b.shape and \
            (a.tobytes() == b.tobytes() if a.dtype != object else all(same(x, y) for x, y in zip(a, b)))
    return type(a) is type(b) and a == b


def test_registered_on_import():
    assert fj_gym.ENV_ID in FJ_SPECS
    spec = gym.spec(fj_gym.ENV_ID)
    assert spec.vector_entry_point is not None


@pytest.mark.parametrize("spec_id", FJ_SPECS)
@pytest.mark.parametrize("config", CONFIGS, ids=lambda c: "-".join(f"{k}={v}" for k, v in c.items()))
def test_checkers_pass_without_warnings(spec_id, config):
    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        gym_check(gym.make(spec_id, scenario=TINY, normalize_actions=True, render_mode="rgb_array",
                           **config).unwrapped)
        sb3_check(gym.make(spec_id, scenario=TINY, normalize_actions=True, **config))
    assert [str(w.message) for w in caught] == []


def test_raw_gain_box_only_draws_the_normalisation_advice():
    """Without normalize_actions the action space is the paper's gain box; both checkers then
    warn exactly one thing, that they recommend a [-1, 1] box (which normalize_actions gives)."""
    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    for check, env in ((gym_check, gym.make(fj_gym.ENV_ID, scenario=TINY).unwrapped),
                       (sb3_check, gym.make(fj_gym.ENV_ID, scenario=TINY))):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            check(env)
        messages = {str(w.message) for w in caught}
        assert len(messages) == 1 and "normalized" in messages.pop()


@pytest.mark.parametrize("mode", ["tuning", "scheduling"])
def test_same_seed_same_actions_same_everything(mode):
    actions = [np.array([8.0, 5.0, -3.0]), np.array([-4.0, 20.0, 10.0]), np.array([1.0, 1.0, 1.0])]
    runs = []
    for _ in range(2):
        env = gym.make(fj_gym.ENV_ID, scenario=TINY, mode=mode, randomize={"clearance_mm": (0.05, 0.5)})
        obs, info = env.reset(seed=7)
        record = [(obs, info)]
        for action in actions:
            out = env.step(action)
            record.append(out)
            if out[2]:
                record.append(env.reset())
        runs.append(record)
    assert same(runs[0], runs[1])


@pytest.mark.parametrize("mode", ["tuning", "scheduling"])
def test_vector_env_is_bitwise_serial(mode):
    n = 3
    actions = np.array([[10.0, 23.0, 25.0], [0.0, 0.0, 0.0], [-15.0, 4.0, 28.0]], dtype=np.float32)
    kwargs = dict(scenario=TINY, mode=mode, randomize={"clearance_mm": (0.05, 0.5), "payload_kg": (0.0, 2.0)})
    vec = gym.make_vec(fj_gym.ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
    v_obs, v_info = vec.reset(seed=11)
    v_steps = [vec.step(actions) for _ in range(2)]
    for i in range(n):
        env = gym.make(fj_gym.ENV_ID, **kwargs)
        obs, info = env.reset(seed=11 + i)
        assert obs.tobytes() == v_obs[i].tobytes()
        assert same(info["baseline_ripple_Nm"], v_info["baseline_ripple_Nm"][i])
        out = env.step(actions[i])
        assert out[0].tobytes() == v_steps[0][0][i].tobytes()
        assert out[1] == v_steps[0][1][i] and out[2] == v_steps[0][2][i]
        key = "cost" if mode == "tuning" else "segment_cost"
        assert out[4][key] == v_steps[0][4][key][i]
        if mode == "tuning":
            assert same(out[4]["ripple_Nm"], v_steps[0][4]["ripple_Nm"][i])
            assert v_steps[1][1][i] == 0.0 and not v_steps[1][2][i]  # NEXT_STEP autoreset
            assert v_steps[1][0][i].tobytes() == env.reset()[0].tobytes()
        else:
            out = env.step(actions[i])
            assert out[0].tobytes() == v_steps[1][0][i].tobytes() and out[1] == v_steps[1][1][i]


def test_pickled_env_behaves_the_same():
    env = gym.make(fj_gym.ENV_ID, scenario=TINY, mode="scheduling")
    env.reset(seed=1)
    env.step([5.0, 5.0, 5.0])
    clone = pickle.loads(pickle.dumps(env))
    a, b = env.step([3.0, -2.0, 7.0]), clone.step([3.0, -2.0, 7.0])
    assert same(list(a), list(b))


@pytest.mark.parametrize("action, match", [
    ([np.nan, 1.0, 1.0], "finite"), ([np.inf, 1.0, 1.0], "finite"), ([1.0, 2.0], "shape"),
    (np.zeros((1, 3)), "shape"), (np.array(["a", "b", "c"]), "numeric"),
    (np.array([1 + 1j, 0, 0]), "numeric"), (np.array([True, False, True]), "numeric"),
])
def test_bad_actions_raise_clear_errors(action, match):
    env = gym.make(fj_gym.ENV_ID, scenario=TINY)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(action)


def test_out_of_box_actions_are_clipped_and_flagged():
    env = gym.make(fj_gym.ENV_ID, scenario=TINY)
    env.reset(seed=0)
    _, reward_in, _, _, info_in = env.step(np.array([20.0, 30.0, -30.0]))
    assert not info_in["action_clipped"]
    env.reset(seed=0)
    _, reward_out, _, _, info_out = env.step(np.array([50, 31, -1e6]))  # ints accepted and cast
    assert info_out["action_clipped"] and np.array_equal(info_out["gains"], [20.0, 30.0, -30.0])
    assert reward_out == reward_in
    normalized = gym.make(fj_gym.ENV_ID, scenario=TINY, normalize_actions=True)
    normalized.reset(seed=0)
    _, reward_norm, _, _, info_norm = normalized.step(np.array([3.0, 1.0, -1.0]))
    assert info_norm["action_clipped"] and np.array_equal(info_norm["gains"], [20.0, 30.0, -30.0])
    assert reward_norm == reward_in


@pytest.mark.parametrize("options, key", [
    ({"clearance_mm": -0.1}, "clearance_mm"), ({"clearance_mm": 6.0}, "clearance_mm"),
    ({"clearance_mm": [0.1, 0.2]}, "clearance_mm"), ({"clearance_mm": np.nan}, "clearance_mm"),
    ({"payload_kg": -1}, "payload_kg"), ({"impact_time_s": 0.3}, "impact_time_s"),
    ({"impact_peak_N": "big"}, "impact_peak_N"), ({"friction_scale": -1}, "friction_scale"),
    ({"randomize": {"payload_kg": (2.0, 1.0)}}, "randomize"), ({"randomize": {"mass": (0, 1)}}, "randomize"),
    ({"randomize": [1, 2]}, "randomize"), ({"gravity": 1.0}, "gravity"),
])
def test_bad_reset_options_name_the_key(options, key):
    env = gym.make(fj_gym.ENV_ID, scenario=TINY)
    with pytest.raises(ValueError, match=f"^{key}"):
        env.reset(seed=0, options=options)


def test_bad_constructor_arguments():
    for kwargs, match in [({"mode": "fast"}, "mode"), ({"segment_s": 0.0105}, "segment_s"),
                          ({"segment_s": -1}, "segment_s"), ({"per_joint": 1}, "per_joint"),
                          ({"scenario": "nope"}, "scenario"), ({"render_mode": "ascii"}, "render_mode"),
                          ({"clearance_mm": 25.0}, "clearance_mm")]:
        with pytest.raises(ValueError, match=match), warnings.catch_warnings():
            warnings.simplefilter("ignore")  # gym.make's own note on an unknown render_mode
            gym.make(fj_gym.ENV_ID, scenario=kwargs.pop("scenario", TINY), **kwargs)
    with pytest.raises(ValueError, match="num_envs"):
        gym.make_vec(fj_gym.ENV_ID, num_envs=0, vectorization_mode="vector_entry_point")


def test_options_reach_the_scenario():
    env = gym.make(fj_gym.ENV_ID, scenario=TINY)
    obs, _ = env.reset(seed=0, options={"clearance_mm": [0.1, 0.2, 0.3, 0.4, 0.5, 0.6], "payload_kg": 1.5,
                                        "impact_time_s": 0.15, "impact_peak_N": 300.0, "friction_scale": 0.5})
    scenario = env.unwrapped.scenario
    assert np.allclose(scenario.clearance_mm, [0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    assert (scenario.payload_kg, scenario.impact_time_s, scenario.impact_peak_N) == (1.5, 0.15, 300.0)
    assert np.allclose(obs[:10], [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 1.5, 0.5, 0.3, 0.5])
    env.reset(seed=0)  # options apply to one reset only
    assert env.unwrapped.scenario == TINY
    env.reset(seed=4, options={"randomize": {"clearance_mm": (0.1, 0.4), "impact_peak_N": (100, 400)}})
    drawn = env.unwrapped.scenario
    assert np.all((drawn.clearance_mm >= 0.1) & (drawn.clearance_mm <= 0.4))
    assert 100 <= drawn.impact_peak_N <= 400 and len(set(drawn.clearance_mm)) == 6


def test_fifty_random_actions_in_and_beyond_the_box_stay_finite():
    rng = np.random.default_rng(0)
    vec = gym.make_vec(fj_gym.ENV_ID, num_envs=10, vectorization_mode="vector_entry_point", scenario="short")
    low, high = np.array([-20.0, -30.0, -30.0]), np.array([20.0, 30.0, 30.0])
    diverged = 0
    for _ in range(5):
        actions = rng.uniform(2 * low, 2 * high, size=(10, 3))
        vec.reset(seed=0)
        obs, rewards, terminated, _, infos = vec.step(actions)
        assert np.all(np.isfinite(obs)) and np.all(np.isfinite(rewards)) and np.all(terminated)
        assert all(vec.single_observation_space.contains(o) for o in obs)
        outside = np.any((actions < low) | (actions > high), axis=1)
        assert np.array_equal(infos["action_clipped"], outside)
        flagged = infos["diverged"]
        assert all(is_divergence_cost(-r) for r in rewards[flagged])
        assert not any(is_divergence_cost(-r) for r in rewards[~flagged])
        diverged += int(flagged.sum())
    assert 0 <= diverged < 50


def test_tuning_problem_counts_and_refuses_past_budget():
    from optimizers.problem import BudgetExceededError

    problem = fj_gym.TuningProblem({"scenario": TINY}, budget=3, seed=0, scenario_set=None, validation_size=2)
    assert problem.dim == 3 and problem.bounds.tolist() == [[-20, 20], [-30, 30], [-30, 30]]
    costs, infos = problem.evaluate(np.array([[10.0, 23.0, 25.0], [0.0, 0.0, 0.0]]))
    assert problem.evaluations == 2 and np.all(np.isfinite(costs))
    assert infos[0]["cost"] == costs[0] and not infos[0]["cached"]
    again, infos = problem.evaluate(np.array([[10.0, 23.0, 25.0]]))
    assert again[0] == costs[0] and infos[0]["cached"] and problem.evaluations == 2
    with pytest.raises(BudgetExceededError, match="budget"):
        problem.evaluate(np.array([[1.0, 1.0, 1.0], [2.0, 2.0, 2.0]]))
    assert problem.evaluations == 2
    single = gym.make(fj_gym.ENV_ID, scenario=TINY)
    single.reset(seed=0)
    assert -single.step([0.0, 0.0, 0.0])[1] == costs[1]  # same number through either path


def test_tuning_problem_per_joint_and_bad_settings():
    problem = fj_gym.TuningProblem({"scenario": TINY, "per_joint": True}, budget=2, train_size=1, validation_size=2)
    assert problem.dim == 18
    with pytest.raises(ValueError, match="mode"):
        fj_gym.TuningProblem({"scenario": TINY, "mode": "scheduling"}, budget=2)
    with pytest.raises(ValueError, match="budget"):
        fj_gym.TuningProblem({"scenario": TINY}, budget=0)


@pytest.mark.rl
@pytest.mark.parametrize("mode", ["tuning", "scheduling"])
def test_wrappers_and_a_tiny_ppo_run(mode, tmp_path, monkeypatch):
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    env = gym.make(fj_gym.ENV_ID, scenario=TINY, mode=mode, normalize_actions=True)
    env = gym.wrappers.NormalizeObservation(gym.wrappers.RecordEpisodeStatistics(
        gym.wrappers.TimeLimit(env, max_episode_steps=4)))
    env.reset(seed=0)
    steps, done, info = 0, False, {}
    while not done:
        _, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert np.isfinite(reward)
        steps, done = steps + 1, terminated or truncated
    assert "episode" in info and steps <= 4

    def make():
        return gym.make(fj_gym.ENV_ID, scenario=TINY, mode=mode, normalize_actions=True)

    monkeypatch.setenv("SB3_LOGDIR", str(tmp_path))  # SB3 otherwise leaves an empty log folder in /tmp
    venv = VecNormalize(DummyVecEnv([make]))
    # two rollouts and updates: enough to show SB3 trains through the plain env and its wrappers
    model = PPO("MlpPolicy", venv, n_steps=50, batch_size=25, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=100)
    assert model.num_timesteps >= 100
    action, _ = model.predict(venv.reset(), deterministic=True)
    assert action.shape == (1, 3) and np.all(np.abs(action) <= 1)


def test_rgb_array_render():
    env = gym.make(fj_gym.ENV_ID, scenario=TINY, render_mode="rgb_array")
    env.reset(seed=0)
    before = env.render()
    env.step([10.0, 23.0, 25.0])
    after = env.render()
    for image in (before, after):
        assert image.dtype == np.uint8 and image.ndim == 3 and image.shape[2] == 3
    assert not np.array_equal(before, after)  # the torque curves appear


def test_per_joint_gains_equal_to_shared_ones_give_the_same_run():
    shared = gym.make(fj_gym.ENV_ID, scenario=TINY)
    per_joint = gym.make(fj_gym.ENV_ID, scenario=TINY, per_joint=True)
    shared.reset(seed=0)
    per_joint.reset(seed=0)
    gains = np.array([6.0, 12.0, -4.0])
    a, b = shared.step(gains), per_joint.step(np.tile(gains, 6))
    assert a[1] == b[1] and same(a[4]["ripple_Nm"], b[4]["ripple_Nm"])
    per_joint.reset(seed=0)
    only_first = np.zeros(18)
    only_first[:3] = gains  # PID on joint 1 only: a different run
    assert per_joint.step(only_first)[1] != a[1]


def test_scheduling_with_constant_gains_reproduces_the_tuning_episode():
    """Segments of 50 ms with unchanged gains are the whole episode, bit for bit."""
    gains = np.array([10.0, 23.0, 25.0])
    tuning = gym.make(fj_gym.ENV_ID, scenario=TINY)
    tuning.reset(seed=0)
    _, reward, _, _, info = tuning.step(gains)
    scheduling = gym.make(fj_gym.ENV_ID, scenario=TINY, mode="scheduling")
    scheduling.reset(seed=0)
    steps, terminated = 0, False
    while not terminated:
        _, _, terminated, _, last = scheduling.step(gains)
        steps += 1
    assert steps == 6  # 0.3 s in 50 ms segments
    assert last["episode_metrics"]["cost"] == -reward
    assert same(last["episode_metrics"]["ripple_Nm"], info["ripple_Nm"])


def test_a_scheduling_episode_returns_minus_its_cost_finished_or_diverged():
    # Constant gains at the bottom of the box but for the top Ki diverge on `tiny` in the 9th of
    # 15 segments: well before the end, since the moment of divergence moves with the CPU's
    # rounding (near the end it did: 0.263 s of 0.3 s for (1, 1, -1) on znver3, 0.3 s on znver4).
    # The top of the box runs every segment.
    def run(action):
        env = gym.make(fj_gym.ENV_ID, scenario=TINY, mode="scheduling", segment_s=0.02,
                       normalize_actions=True)
        env.reset(seed=0)
        rewards, terminated = [], False
        while not terminated:
            _, reward, terminated, _, info = env.step(np.array(action, dtype=np.float32))
            rewards.append(reward)
        env.close()
        return rewards, info

    finished_rewards, finished = run([1.0, 1.0, 1.0])
    diverged_rewards, diverged = run([-1.0, 1.0, -1.0])
    assert not finished["diverged"] and len(finished_rewards) == 15
    assert sum(finished_rewards) == pytest.approx(-finished["episode_metrics"]["cost"], rel=1e-12)
    assert 1.0 < finished["episode_metrics"]["cost"] < 100.0
    assert diverged["diverged"] and len(diverged_rewards) < 15
    assert sum(diverged_rewards) == pytest.approx(-diverged["episode_metrics"]["cost"], rel=1e-12)
    assert COST_CAP < diverged["episode_metrics"]["cost"] < COST_CAP + 1.0
    # every segment but the last pays a share of the ripple term only: small while the arm is calm
    assert all(-0.1 < r < 0.0 for r in finished_rewards[:-1])
    assert all(r < 0.0 for r in diverged_rewards)
