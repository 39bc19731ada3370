"""fj_gym.task.warmup: the closed loop is compiled once, in the caller, with a word first when cold."""
from __future__ import annotations

from fj_gym.task import warmup


def test_warm_up_announces_only_a_cold_compile(monkeypatch):
    lines = []
    monkeypatch.setattr(warmup, "cache_is_warm", lambda: False)
    assert warmup.warm_up(announce=lines.append) >= 0.0
    assert len(lines) == 1 and lines[0].startswith("compiling the simulator (first run only, about ")
    monkeypatch.setattr(warmup, "cache_is_warm", lambda: True)
    warmup.warm_up(announce=lines.append)
    assert len(lines) == 1


def test_after_a_warm_up_the_cache_holds_the_closed_loop():
    warmup.warm_up()
    assert warmup.cache_is_warm()
