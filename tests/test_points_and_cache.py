"""The shared point key, best-so-far tracker and LRU cache."""
from __future__ import annotations

import math

import numpy as np
import pytest

from fj_gym.task.cache import LRUCache
from optimizers.points import BestSoFar, point_key, point_keys


def test_point_key_makes_signed_zeros_one_point_and_matches_the_batch_form():
    assert point_key([0.0, 1.0]) == point_key([-0.0, 1.0])
    assert point_key([1.0, 2.0]) != point_key([2.0, 1.0])
    X = np.array([[-0.0, 3.0], [1.5, -2.0]])
    assert point_keys(X) == [point_key(row) for row in X]
    assert point_key(np.array([1, 2])) == point_key([1.0, 2.0])  # integers are the same float points


def test_best_so_far_keeps_the_first_of_equal_costs_and_ignores_nan():
    best = BestSoFar()
    assert best.x is None and best.cost == math.inf
    point = np.array([1.0, 2.0])
    assert best.offer(point, 3.0)
    point[0] = 99.0  # the tracker holds a copy
    assert best.x.tolist() == [1.0, 2.0]
    assert not best.offer([5.0, 5.0], 3.0)
    assert not best.offer([6.0, 6.0], math.nan)
    assert best.offer_batch(np.array([[7.0, 7.0], [8.0, 8.0], [9.0, 9.0]]), [2.0, 1.0, 1.0])
    assert best.x.tolist() == [8.0, 8.0] and best.cost == 1.0
    assert not best.offer_batch(np.empty((0, 2)), [])


def test_lru_cache_forgets_the_least_recently_used():
    cache = LRUCache(2)
    cache.put("a", 1)
    cache.put("b", 2)
    assert cache.get("a") == 1  # "a" is now the most recent
    cache.put("c", 3)
    assert "b" not in cache and "a" in cache and "c" in cache and len(cache) == 2
    assert cache.get("b", "missing") == "missing"
    with pytest.raises(ValueError, match="maxsize"):
        LRUCache(0)


def test_lru_cache_get_or_build_builds_once_and_stores_nothing_for_a_failed_build():
    cache = LRUCache(2)
    builds = []

    def build(value):
        builds.append(value)
        return value

    assert cache.get_or_build("a", lambda: build(1)) == 1
    assert cache.get_or_build("a", lambda: build(99)) == 1  # served, not rebuilt
    assert builds == [1]
    cache.put("b", 2)
    cache.get_or_build("a", lambda: build(99))  # a hit marks "a" as just used
    cache.put("c", 3)
    assert "b" not in cache and "a" in cache

    def refuse():
        raise ValueError("bad input")

    with pytest.raises(ValueError, match="bad input"):
        cache.get_or_build("d", refuse)
    assert "d" not in cache and len(cache) == 2
    assert cache.get_or_build("none", lambda: None) is None and "none" in cache  # None is a value
