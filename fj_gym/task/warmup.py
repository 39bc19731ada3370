"""Compile the closed loop once, in the calling process, before workers start.

Numba compiles the closed loop on its first call and writes it to its on-disk cache
(`fj_gym._numba_cache_dir`), after which every process loads it in about a second. On a fresh
install the first call takes minutes, and a pool of workers started cold compiles the same code
in every worker at once, with nothing on screen. `warm_up()` runs the first call here instead:
two episodes of `paper` for one control tick each, through the same `run_episodes` path (and so
the same compiled types) as every tuner, env and bench cell.
"""
from __future__ import annotations

import time
from pathlib import Path

#: Cold compile time of the closed loop on a fresh install (2 cores): 150–210 s measured
#: (docs/performance.md, results/cold_start.md).
COLD_COMPILE_S = 200


def cache_is_warm() -> bool:
    """True when numba's cache already holds the compiled closed loop (or numba does not compile)."""
    import numba

    from ..sim import closed_loop

    if numba.config.DISABLE_JIT:
        return True
    return any(cache_folder(closed_loop.__file__).glob("closed_loop.advance_loops-*.nbi"))


def cache_folder(source) -> Path:
    """Where numba caches the functions of the module file ``source``: beside it (numba's default), or,
    with a cache folder configured (fj_gym configures one per source hash), in that folder's subfolder
    for this source *path*: two checkouts of the same sources share the folder but not the subfolder,
    so the second one compiles cold too."""
    import numba
    from numba.core.caching import _CacheLocator

    if not numba.config.CACHE_DIR:
        return Path(source).parent / "__pycache__"
    return Path(numba.config.CACHE_DIR) / _CacheLocator.get_suitable_cache_subpath(str(source))


def warm_up(announce=None) -> float:
    """Compile (or load) the closed loop here; returns the seconds it took.

    announce: called with one line before a cold compile (e.g. `print`), so a user knows why the
    first run sits still; not called when the cache is warm.
    """
    from ..sim.closed_loop import run_episodes
    from .episode import start_episode
    from .scenario import make_scenario

    if announce is not None and not cache_is_warm():
        announce(f"compiling the simulator (first run only, about {COLD_COMPILE_S // 60 + 1} min on 2 cores) ...")
    started = time.perf_counter()
    scenario = make_scenario("paper")
    episodes = [start_episode(scenario), start_episode(scenario)]
    run_episodes(episodes, [[[0.0] * 3] * 6] * 2, [False, True], tick_end=1)
    return time.perf_counter() - started
