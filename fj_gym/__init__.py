"""fj-gym: a flexible-joint arm with revolute-joint clearance, its adaptive
backstepping + PID torque control, and tuners that compete on it."""
from __future__ import annotations

import hashlib
import os
import re
from pathlib import Path

__version__ = "0.1.0"

#: a module-level numba import marks a module with compiled code (a function-local one, e.g. to
#: set the thread count, does not)
_IMPORTS_NUMBA = re.compile(rb"^(from numba|import numba)", re.MULTILINE)


def _numba_cache_dir() -> None:
    """Key numba's on-disk cache by a hash of this package's sources.

    Numba invalidates a cached function only when its own file changes, not
    when a function it inlines from another file does (our integrator inlines
    each system's overloads). A folder named by a hash of every module that
    imports numba makes stale machine code impossible; editing a module
    without compiled code (the env, the bench) keeps the cache. An explicit
    NUMBA_CACHE_DIR is respected.
    """
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    digest = hashlib.sha1()
    root = Path(__file__).resolve().parent
    for path in sorted(root.rglob("*.py")):
        source = path.read_bytes()
        if not _IMPORTS_NUMBA.search(source):
            continue
        digest.update(str(path.relative_to(root)).encode())
        digest.update(source)
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "fj_gym"
    folder = base / f"numba-{digest.hexdigest()[:16]}"
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return
    import numba

    numba.config.CACHE_DIR = str(folder)


_numba_cache_dir()

from .envs import ENV_ID, register_envs  # noqa: E402

register_envs()


def __getattr__(name):
    if name == "TuningProblem":
        from .tuning.problem import TuningProblem

        return TuningProblem
    raise AttributeError(f"module 'fj_gym' has no attribute {name!r}")
