"""The contract between the generic integrator and the systems it integrates.

A system is a namedtuple of plain arrays (or of named groups of them)
describing

    M(x) ẍ = F(t, x, ẋ)

and provides three functions, registered with `register_system`:

    residual(system, t, x, v, acc)            r = M(x)ẍ − F(t, x, ẋ), shape (n,)
    iteration_matrix(system, t, x, v, acc, beta_prime, gamma_prime)
                                              S = M + γ′C_t + β′K_t, C_t = ∂r/∂ẋ, K_t = ∂r/∂x
    commit(system, t, x, v, acc)              once per accepted step (contact latches)

The residual and the matrix may live in buffers owned by the system (the arm
allocates nothing per call): each is valid only until the next call of the
same function on that system, so a caller that keeps one must copy it.

Registration makes numba overloads of the stubs below, so the integrator is
compiled once per system type and never knows which system it steps. The
same stubs dispatch in plain Python, which is what runs under
NUMBA_DISABLE_JIT=1 (the naive reference of `fj-perf`).
"""
from __future__ import annotations

from numba import types
from numba.core import cgutils
from numba.extending import intrinsic, overload

_PYTHON_IMPLEMENTATIONS: dict = {}


def _dispatch(kind, system):
    try:
        return _PYTHON_IMPLEMENTATIONS[(kind, type(system))]
    except KeyError:
        raise TypeError(f"{type(system).__name__} is not a registered system") from None


def system_residual(system, t, x, v, acc):
    """r = M(x) ẍ − F(t, x, ẋ), shape (n,)."""
    return _dispatch("residual", system)(system, t, x, v, acc)


def system_iteration_matrix(system, t, x, v, acc, beta_prime, gamma_prime):
    """S = M + γ′ C_t + β′ K_t (exact or approximate tangents), (n, n)."""
    return _dispatch("iteration_matrix", system)(system, t, x, v, acc, beta_prime, gamma_prime)


def system_commit(system, t, x, v, acc):
    """Called once per accepted step: update internal state such as contact latches."""
    return _dispatch("commit", system)(system, t, x, v, acc)


def borrowed(value):
    """The same array, or (nested) tuple of arrays, as borrowed references (plain Python: itself).

    Compiled, every array comes back with a null reference-count pointer, so
    the functions it is passed to skip the atomic reference counting of each
    array on entry and exit. A system holds ~60 arrays and is passed to a
    dozen functions per Newton iteration: that counting was about half of an
    integration step. The data are the same memory; only borrow what the
    caller keeps alive for longer (a function's own arguments), and never
    return or store the borrowed copy.
    """
    return value


def _strip_meminfo(context, builder, numba_type, value):
    if isinstance(numba_type, types.Array):
        array = context.make_array(numba_type)(context, builder, value=value)
        array.meminfo = cgutils.get_null_value(array.meminfo.type)
        return array._getvalue()
    if isinstance(numba_type, types.BaseTuple):
        for i, item_type in enumerate(numba_type.types):
            item = _strip_meminfo(context, builder, item_type, builder.extract_value(value, i))
            value = builder.insert_value(value, item, i)
    return value


@intrinsic
def _borrow(typingctx, value):
    def codegen(context, builder, signature, args):
        return _strip_meminfo(context, builder, signature.args[0], args[0])
    return value(value), codegen


@overload(borrowed, jit_options={"cache": True})
def _borrowed(value):
    return lambda value: _borrow(value)


def is_system(numba_type, python_class) -> bool:
    """True when a numba type is the namedtuple `python_class`."""
    return isinstance(numba_type, types.BaseNamedTuple) and numba_type.instance_class is python_class


def register_system(python_class, residual, iteration_matrix, commit) -> None:
    """Register a system type's three functions (plain Python, numba-compilable)."""
    _PYTHON_IMPLEMENTATIONS[("residual", python_class)] = residual
    _PYTHON_IMPLEMENTATIONS[("iteration_matrix", python_class)] = iteration_matrix
    _PYTHON_IMPLEMENTATIONS[("commit", python_class)] = commit

    # Residual and matrix are inlined into the Newton loop: a compiled call taking the system
    # passes every field of its arrays separately (~400 arguments), ~0.2 µs per call. Results
    # are bit-identical either way (checked on closed- and open-loop trajectories). Inlined code
    # avoids conditional expressions and variables reassigned in loops: numba's IR inliner
    # mishandles their merges (it raised NumbaIRAssumptionWarning on the matrix until they were
    # moved out). The commit, once per step, is not inlined: the inliner miscompiled both the
    # arm's and the journal's commit in the step loop (caught by the test suite).
    @overload(system_residual, jit_options={"cache": True}, inline="always")
    def _residual(system, t, x, v, acc):
        if is_system(system, python_class):
            return residual

    @overload(system_iteration_matrix, jit_options={"cache": True}, inline="always")
    def _matrix(system, t, x, v, acc, beta_prime, gamma_prime):
        if is_system(system, python_class):
            return iteration_matrix

    @overload(system_commit, jit_options={"cache": True})
    def _commit(system, t, x, v, acc):
        if is_system(system, python_class):
            return commit
