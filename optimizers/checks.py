"""Argument checks shared by tuners and problems (not held-out validation: that is
``validate`` on a tuning problem).

Every check raises ``ValueError`` with a message that names the bad argument,
so that a misconfigured benchmark plan fails before any evaluation is spent.
"""

from __future__ import annotations

import numbers

import numpy as np


def as_bounds(bounds) -> np.ndarray:
    """Return ``bounds`` as a float array of shape (d, 2): column 0 lower, column 1 upper.

    Each row must be finite with lower < upper (a zero-width or inverted box
    leaves nothing to search), and its width upper - lower must be finite too:
    every tuner draws points as lower + u * width, which overflows otherwise.
    """
    array = _float_array("bounds", bounds)
    if array.ndim != 2 or array.shape[1] != 2 or array.shape[0] < 1:
        raise ValueError(f"bounds must have shape (d, 2) with d >= 1, got shape {array.shape}")
    not_finite = np.flatnonzero(~np.all(np.isfinite(array), axis=1))
    if not_finite.size:
        raise ValueError(
            f"bounds must be finite (no NaN or inf); rows {not_finite.tolist()} are not: "
            f"{array[not_finite].tolist()}"
        )
    inverted = np.flatnonzero(array[:, 0] >= array[:, 1])
    if inverted.size:
        raise ValueError(
            f"bounds must satisfy lower < upper in every row; rows {inverted.tolist()} do not: "
            f"{array[inverted].tolist()}"
        )
    with np.errstate(over="ignore"):
        width = array[:, 1] - array[:, 0]
    too_wide = np.flatnonzero(~np.isfinite(width))
    if too_wide.size:
        raise ValueError(
            f"bounds must have a finite width upper - lower in every row; rows {too_wide.tolist()} "
            f"overflow float64 (max {np.finfo(float).max:.3g}): {array[too_wide].tolist()}"
        )
    return array


def _float_array(name: str, value) -> np.ndarray:
    """``value`` as a float array, or a ValueError naming ``name`` (strings, booleans, complex, ragged lists).

    ``None`` entries become NaN here and are refused by the callers' finiteness checks.
    """
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):  # ragged nested lists
        raise ValueError(f"{name} must be an array of numbers, got {_short_repr(value)}") from None
    if raw.dtype.kind in "bcSU":  # numpy would cast these (complex with only a warning)
        raise ValueError(f"{name} must be an array of real numbers, got {_short_repr(value)}")
    try:
        return raw.astype(float)
    except (TypeError, ValueError):  # objects that are not numbers
        raise ValueError(f"{name} must be an array of numbers, got {_short_repr(value)}") from None


def _short_repr(value, limit: int = 120) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def as_budget(budget) -> int:
    """Return ``budget`` (a number of objective evaluations) as a positive int."""
    if isinstance(budget, bool) or not isinstance(budget, numbers.Integral):
        raise ValueError(f"budget must be a positive integer, got {budget!r}")
    if budget <= 0:
        raise ValueError(f"budget must be a positive integer, got {budget!r}")
    return int(budget)


def as_seed(seed) -> int:
    """Return ``seed`` as a non-negative int (the root of every random stream)."""
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    return int(seed)


def positive_int(name: str, value, minimum: int = 1) -> int:
    """Return ``value`` as an int >= ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def positive_float(name: str, value) -> float:
    """Return ``value`` as a finite float > 0."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive number, got {value!r}") from None
    if not np.isfinite(number) or number <= 0:
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return number


def float_in(name: str, value, low: float, high: float, *, high_open: bool = False) -> float:
    """Return ``value`` as a float in [low, high] (or [low, high) with ``high_open``)."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    upper_ok = number < high if high_open else number <= high
    if not (np.isfinite(number) and number >= low and upper_ok):
        interval = f"[{low:g}, {high:g}{')' if high_open else ']'}"
        raise ValueError(f"{name} must lie in {interval}, got {value!r}")
    return number


def one_of(name: str, value, choices) -> str:
    """Return ``value`` if it is one of ``choices``."""
    if value not in choices:
        raise ValueError(f"{name} must be one of {sorted(choices)}, got {value!r}")
    return value


def as_batch(points, dim: int) -> np.ndarray:
    """Return ``points`` as a float array of shape (n, dim); a single point (dim,) becomes (1, dim)."""
    array = _float_array("points", points)
    if array.ndim == 1 and array.shape[0] == dim:
        array = array[None, :]
    if array.ndim != 2 or array.shape[1] != dim:
        raise ValueError(f"points must have shape (n, {dim}), got shape {array.shape}")
    return array


def as_points_in_box(points, bounds: np.ndarray) -> np.ndarray:
    """`as_batch` of ``points`` for a (d, 2) box, each finite and inside it; ValueError otherwise."""
    array = as_batch(points, bounds.shape[0])
    if not np.all(np.isfinite(array)):
        raise ValueError("points must be finite")
    outside = ~np.all((array >= bounds[:, 0]) & (array <= bounds[:, 1]), axis=1)
    if np.any(outside):
        raise ValueError(f"{int(outside.sum())} point(s) lie outside the bounds")
    return array


def sanitize_costs(costs, n: int, name: str = "costs") -> np.ndarray:
    """Return ``costs`` as a float array of shape (n,) with NaN replaced by +inf.

    NaN means "this evaluation produced no usable number" (a diverged or
    failed run); +inf ranks it behind every real cost, which is what every
    tuner here needs. -inf is left as it is (a genuine, if odd, minimum).
    Anything that is not an array of real numbers (None from a forgotten
    ``return``, strings, booleans, objects) raises ValueError naming ``name``:
    it would otherwise turn silently into NaN and then +inf.
    """
    if costs is None:
        raise ValueError(f"{name} returned None instead of {n} cost(s); is a `return` missing?")
    raw = np.asarray(costs)
    if raw.dtype.kind not in "iuf":
        raise ValueError(f"{name} must give {n} real number(s), got {_short_repr(costs)} (dtype {raw.dtype})")
    array = raw.astype(float).reshape(-1)
    if array.shape[0] != n:
        raise ValueError(f"{name} must give {n} cost(s), got {array.shape[0]}")
    return np.where(np.isnan(array), np.inf, array)
