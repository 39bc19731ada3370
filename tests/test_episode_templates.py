"""`start_episode` hands out copies of a cached, never-run template episode (serial set-up is
~6 ms a candidate otherwise). Copies must be independent and bit-identical to a fresh build."""
from __future__ import annotations

import numpy as np
import pytest
from numba import typeof

from fj_gym.sim.closed_loop import run_episodes, trajectory
from fj_gym.task import episode as episode_module
from fj_gym.task.episode import DEFAULT_CONTROLLER_GAINS, DEFAULT_STEP, start_episode
from fj_gym.task.scenario import make_scenario


def _arrays(value, path="episode"):
    """(path, array) for every array inside an episode's (named) tuples."""
    if isinstance(value, np.ndarray):
        yield path, value
    elif isinstance(value, tuple):
        names = getattr(value, "_fields", range(len(value)))
        for name, item in zip(names, value):
            yield from _arrays(item, f"{path}.{name}")


def _episode_arrays(episode):
    for part in ("system", "nominal", "state"):
        yield from _arrays(getattr(episode, part), part)
    yield "gains", episode.gains


@pytest.fixture(scope="module")
def scenario():
    return make_scenario("short")


def test_copies_share_no_writable_memory_and_keep_numba_types(scenario):
    first = start_episode(scenario)
    second = start_episode(scenario)
    fresh = episode_module._new_episode(scenario, DEFAULT_CONTROLLER_GAINS, DEFAULT_STEP, None)
    pairs = list(zip(_episode_arrays(first), _episode_arrays(second), _episode_arrays(fresh)))
    assert len(pairs) > 100
    for (path, a), (_, b), (_, c) in pairs:
        if a.flags.writeable:
            assert not np.shares_memory(a, b), f"{path} is shared between two started episodes"
        assert typeof(a) == typeof(c), f"{path}: {typeof(a)} != {typeof(c)} (a new compiled specialisation)"
        np.testing.assert_array_equal(a, c, err_msg=path)


def test_a_started_episode_runs_bitwise_like_a_fresh_build_and_leaves_the_template_alone(scenario):
    key = (scenario, DEFAULT_CONTROLLER_GAINS, DEFAULT_STEP, ())
    start_episode(scenario)
    template = episode_module._EPISODE_TEMPLATES.get(key)
    assert template is not None
    before = [(path, array.copy()) for path, array in _episode_arrays(template)]
    pid = np.tile([10.0, 23.0, 25.0], (2, 6, 1))
    copied = start_episode(scenario)
    fresh = episode_module._new_episode(scenario, DEFAULT_CONTROLLER_GAINS, DEFAULT_STEP, None)
    run_episodes([copied, fresh], pid, np.ones(2, dtype=bool))
    a, b = trajectory(copied), trajectory(fresh)
    assert a.steps == b.steps > 0
    for name in ("q", "spring_torque", "voltage", "normal_force", "tool_position"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    for (path, array), (_, saved) in zip(_episode_arrays(template), before):
        np.testing.assert_array_equal(array, saved, err_msg=f"running a copy changed the template's {path}")
    assert template.tick == 0


def test_unhashable_overrides_bypass_the_cache(scenario):
    count = len(episode_module._EPISODE_TEMPLATES)
    episode = start_episode(scenario, plant_overrides={"stiffness": np.full(6, 5.0e3)})
    assert len(episode_module._EPISODE_TEMPLATES) == count
    np.testing.assert_array_equal(episode.system.parameters.stiffness, np.full(6, 5.0e3))


def test_segments_reuse_the_loop_lists_and_match_one_call(scenario):
    """A run advanced segment by segment (the typed lists kept between calls) ends bit-identical
    to the same run in one call, and a call with other episodes builds its own lists."""
    from fj_gym.sim import closed_loop

    pid = np.tile([10.0, 23.0, 25.0], (6, 1))[None]
    whole, segmented = start_episode(scenario), start_episode(scenario)
    run_episodes([whole], pid, np.array([True]))
    first_lists = None
    for tick_end in range(100, whole.n_ticks + 1, 100):
        run_episodes([segmented], pid, np.array([True]), tick_end)
        lists = closed_loop._LAST_LOOP_LISTS[1:]
        if first_lists is None:
            first_lists = lists
        assert all(a is b for a, b in zip(lists, first_lists)), "the same episode reuses its lists"
    run_episodes([segmented], pid, np.array([True]))
    for (path, a), (_, b) in zip(_episode_arrays(whole), _episode_arrays(segmented)):
        assert a.tobytes() == b.tobytes(), path
    other = start_episode(scenario)
    run_episodes([other], pid, np.array([True]), 10)
    assert closed_loop._LAST_LOOP_LISTS[1] is not first_lists[0]
    assert trajectory(other).t[-1] < trajectory(whole).t[-1]  # it advanced its own episode only
