"""Name -> tuner class registry.

Tuner modules register themselves with ``@register(name)``. This package does
not know them: the modules to import are listed in one place, the entry-point
group ``optimizers.tuners`` of the installed distributions (fj-gym lists
``optimizers.afsa``, ``optimizers.afsa_adaptive``, ``baselines`` and
``baselines.rl.tuner`` in its pyproject.toml). ``make`` and ``available``
import them on first use (``load_builtins``), so ``import optimizers`` stays
cheap and ``optimizers`` never imports ``baselines``. Tuners kept out of the
default list (the bench's plugins: ``fj-bench``'s ``FJ_BENCH_PLUGINS``) are
modules of the same kind, imported by ``load_modules``.
"""

from __future__ import annotations

import importlib
import importlib.util
from importlib import metadata
from pathlib import Path
from typing import Callable

ENTRY_POINT_GROUP = "optimizers.tuners"

_TUNERS: dict[str, Callable] = {}
_builtins_loaded = False


def register(name: str):
    """Class decorator: register a tuner class under ``name`` (lower-case, unique)."""
    if not isinstance(name, str) or not name or name != name.lower():
        raise ValueError(f"tuner names must be non-empty lower-case strings, got {name!r}")

    def decorator(factory):
        existing = _TUNERS.get(name)
        if existing is not None and existing is not factory:
            raise ValueError(f"a tuner named {name!r} is already registered ({existing!r})")
        _TUNERS[name] = factory
        try:
            factory.name = name
        except (AttributeError, TypeError):  # plain functions may refuse attributes
            pass
        return factory

    return decorator


def make(name: str, bounds, seed: int, budget: int | None = None, **settings):
    """Build the tuner registered as ``name`` for the box ``bounds``.

    ``settings`` go to the tuner's constructor (see its docstring); unknown
    settings raise TypeError, bad values ValueError.
    """
    load_builtins()
    try:
        factory = _TUNERS[name]
    except KeyError:
        raise ValueError(f"unknown tuner {name!r}; available: {available()}") from None
    return factory(bounds=bounds, seed=seed, budget=budget, **settings)


def factory(name: str) -> Callable | None:
    """The factory registered as ``name`` (a tuner class or function: its defaults, `requires`,
    `anytime_from`, `reported_points`), or None when no tuner has that name."""
    load_builtins()
    return _TUNERS.get(name)


def setting_names(name: str) -> tuple[str, ...]:
    """The settings (keyword-only constructor arguments) tuner ``name`` accepts, e.g. CMA-ES's ``x0``."""
    import inspect

    known = available()
    if name not in known:
        raise ValueError(f"unknown tuner {name!r}; available: {known}")
    parameters = inspect.signature(_TUNERS[name]).parameters.values()
    return tuple(p.name for p in parameters if p.kind is inspect.Parameter.KEYWORD_ONLY)


def missing_packages(name: str) -> tuple[str, ...]:
    """The modules tuner ``name`` declares in its ``requires`` attribute that are not installed
    (its optional extra, e.g. ``fj-gym[strong]``); () when it needs nothing beyond the core."""
    load_builtins()
    required = getattr(_TUNERS[name], "requires", ())
    return tuple(module for module in required if importlib.util.find_spec(module) is None)


def available() -> list[str]:
    """Sorted names of all registered tuners."""
    load_builtins()
    return sorted(_TUNERS)


def load_builtins() -> None:
    """Import every module named in the ``optimizers.tuners`` entry-point group (once)."""
    global _builtins_loaded
    if _builtins_loaded:
        return
    for module in tuner_modules():
        importlib.import_module(module)
    _builtins_loaded = True


def load_modules(modules) -> None:
    """Import the tuner modules ``modules`` (dotted names), beyond the entry points: each registers
    its tuners with ``@register``, as an entry point's module does."""
    for module in modules:
        importlib.import_module(module)


def tuner_modules() -> list[str]:
    """Module names in the ``optimizers.tuners`` group, installed or in this source checkout.

    The checkout's pyproject.toml is read too, so a checkout that runs from
    its own folder (or whose editable install predates an entry) finds its tuners.
    """
    modules = [entry.value for entry in metadata.entry_points(group=ENTRY_POINT_GROUP)]
    for module in _checkout_entry_points():
        if module not in modules:
            modules.append(module)
    return modules


def _checkout_entry_points() -> list[str]:
    pyproject = Path(__file__).resolve().parents[1] / "pyproject.toml"
    try:
        import tomllib
    except ImportError:  # Python 3.10: installed metadata only
        return []
    try:
        config = tomllib.loads(pyproject.read_text())
    except (OSError, tomllib.TOMLDecodeError):
        return []
    return list(config.get("project", {}).get("entry-points", {}).get(ENTRY_POINT_GROUP, {}).values())
