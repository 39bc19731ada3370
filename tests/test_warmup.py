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


def test_a_bench_run_says_so_on_stderr_before_a_cold_compile(monkeypatch, tmp_path, capsys):
    from fj_gym.bench import plans, runner

    monkeypatch.setattr(warmup, "cache_is_warm", lambda: False)
    calls = []
    real = warmup.warm_up
    monkeypatch.setattr(warmup, "warm_up", lambda announce=None: calls.append(1) or real(announce))
    plan = plans.Plan("one", "", scenarios=("short",), seeds=(0,), budgets=(1,), tuners=("random",),
                      references=(), validation_size=2)
    runner.run_plan(runner.plan_cells(plan), tmp_path, workers=1, progress=True)
    assert calls and "compiling the simulator (first run only" in capsys.readouterr().err
    calls.clear()
    runner.run_plan(runner.plan_cells(plans.PLANS["toy"], seeds=[0]), tmp_path / "toy", workers=1, progress=True)
    assert not calls  # the analytic toy needs no simulator


def test_a_second_checkout_of_the_same_sources_is_cold(monkeypatch, tmp_path):
    """The cache folder is shared by source hash, but numba keys entries by the source path too."""
    from fj_gym.sim import closed_loop

    warmup.warm_up()
    assert warmup.cache_is_warm()
    elsewhere = tmp_path / "fj_gym" / "sim" / "closed_loop.py"
    assert warmup.cache_folder(elsewhere) != warmup.cache_folder(closed_loop.__file__)
    monkeypatch.setattr(closed_loop, "__file__", str(elsewhere))
    assert not warmup.cache_is_warm()
