"""Small dense LU with partial pivoting for the Newton matrix.

The matrix is first permuted symmetrically so that the sparsest rows are
eliminated first (a cheap minimum-degree ordering). For the arm, the motor and
current rows have two or three entries each, so eliminating them first is
exactly the static condensation of the drive onto the links, and the
remaining dense block is the 18x18 link part; zero multipliers are skipped.

With a `profile` array the factorisation also records, per row of the
factor, where its nonzeros lie (first column of L, first and end column of U
right of the diagonal), so that eliminations and the triangular solves skip
the structural zeros of the drive rows. Skipping exact zeros changes no
result: the factor and solutions are bit-identical to the plain loops.

Speed notes (measured, 30x30 arm matrix): indices are cast to uint64 in the
inner loops because numba emits a negative-index wrap-around select for every
signed index, which keeps LLVM from vectorising the row updates and the
permuted copy; the pivot search also collects the rows with a nonzero in the
pivot column, so the elimination does not scan the column a second time.
Neither changes any arithmetic: every entry sees the same operations in the
same order as in the straightforward loops.

`drive_factor` / `drive_solve` (below) are the integrator's fast path for a
matrix with a declared drive pattern (the arm's): they eliminate the motor and
current rows in closed form and then the link block in lu_factor's own row
order, so they are bit-identical to lu_factor / lu_solve, and they decline
(the caller falls back) wherever lu_factor would order or pivot differently.
The arm's factor: 1.8 → 1.15 µs; the solve is unchanged (its back substitution
is one dependency chain whose order the bit-identity fixes).
"""
from __future__ import annotations

import numpy as np
from numba import njit, uint64


@njit(cache=True)
def make_profile(n):
    """Storage for lu_factor's row profile: int64 (n, 4) (the last column is scratch)."""
    return np.zeros((n, 4), dtype=np.int64)


@njit(cache=True, inline="always")
def _order_by_count(counts, n_rows, order, buckets):
    """order[:n_rows] ← rows 0 … n_rows − 1 by increasing counts[i] ≥ 1, ties by index.

    A stable counting sort (the order of a stable argsort of the counts);
    buckets: int scratch with room for the largest count.
    """
    buckets[:] = 0
    for i in range(n_rows):
        buckets[counts[i] - 1] += 1
    start = 0
    for c in range(buckets.shape[0]):
        size = buckets[c]
        buckets[c] = start
        start += size
    for i in range(n_rows):
        c = counts[i] - 1
        order[buckets[c]] = i
        buckets[c] += 1


@njit(cache=True, inline="always")
def _sparsest_first(matrix, order, counts, buckets):
    """order ← the rows by increasing number of nonzeros, ties by index.

    counts (strided view allowed) and buckets are n-int scratch. Returns
    False if a row is all zero (the matrix is singular).
    """
    n = matrix.shape[0]
    for i in range(n):
        c = 0
        for j in range(n):
            c += matrix[i, uint64(j)] != 0.0
        if c == 0:
            return False
        counts[i] = c
    _order_by_count(counts, n, order, buckets)
    return True


@njit(cache=True, inline="always")
def _permuted_copy(matrix, order, n, lu):
    """lu[:n, :n] ← matrix[order[:n]][:, order[:n]]."""
    for i in range(n):
        oi = order[i]
        for j in range(n):
            lu[i, uint64(j)] = matrix[oi, uint64(order[j])]


@njit(cache=True, inline="always")
def _swap_rows(lu, a, b, n):
    """Exchange lu[a, :n] and lu[b, :n]."""
    ua, ub = uint64(a), uint64(b)
    for j in range(n):
        u = uint64(j)
        tmp = lu[ua, u]
        lu[ua, u] = lu[ub, u]
        lu[ub, u] = tmp


@njit(cache=True)
def lu_factor(matrix, lu, pivots, order, profile=None):
    """Factor P·matrix·Pᵀ = L·U (with row pivoting) into lu. Returns False if singular.

    order (int64[n]) receives the symmetric permutation, pivots the row swaps,
    profile (make_profile, optional) the nonzero extent of each factor row.
    matrix is only read (before anything is written to lu), so it may be a
    buffer the caller reuses as soon as this returns.
    """
    n = matrix.shape[0]
    if profile is None:
        rows = make_profile(n)
    else:
        rows = profile
    # rows[:, 3] holds the row counts, then each step's pivot-column rows;
    # pivots is the sort's scratch until step k writes pivots[k].
    if not _sparsest_first(matrix, order, rows[:, 3], pivots):
        return False
    _permuted_copy(matrix, order, n, lu)
    for i in range(n):
        rows[i, 0] = i  # first column of L in row i (i: none)
    for k in range(n):
        uk = uint64(k)
        # Pivot search; the rows below k with a nonzero in column k are the
        # ones to eliminate (a zero never wins: the test is strictly greater).
        best = k
        best_abs = abs(lu[uk, uk])
        m = 0
        for i in range(k + 1, n):
            value = abs(lu[uint64(i), uk])
            if value != 0.0:
                rows[m, 3] = i
                m += 1
                if value > best_abs:
                    best, best_abs = i, value
        pivots[k] = best
        if best_abs == 0.0 or not np.isfinite(best_abs):
            return False
        if best != k:
            _swap_rows(lu, k, best, n)
            first = rows[k, 0]
            rows[k, 0] = rows[best, 0]
            rows[best, 0] = first
        # Row k is final: its nonzeros right of the pivot lie in [lo, hi).
        hi = n
        while hi > k + 1 and lu[uk, uint64(hi - 1)] == 0.0:
            hi -= 1
        lo = k + 1
        while lo < hi and lu[uk, uint64(lo)] == 0.0:
            lo += 1
        rows[k, 1] = lo
        rows[k, 2] = hi
        inv = 1.0 / lu[uk, uk]
        ulo, uhi = uint64(lo), uint64(hi)
        for c in range(m):
            i = uint64(rows[c, 3])
            value = lu[i, uk]
            if value != 0.0:  # after a swap, row `best` holds the old row k, maybe zero here
                factor = value * inv
                lu[i, uk] = factor
                if rows[i, 0] > k:
                    rows[i, 0] = k
                for j in range(ulo, uhi):
                    lu[i, j] -= factor * lu[uk, j]
    return True


@njit(cache=True)
def lu_solve(lu, pivots, order, rhs, out, profile=None, work=None):
    """Solve matrix·out = rhs with a factor from lu_factor; rhs is not modified.

    profile: the one lu_factor filled (skips structural zeros); work: n floats of scratch.
    """
    n = lu.shape[0]
    if work is None:
        vec = np.empty(n)
    else:
        vec = work
    for i in range(n):
        vec[i] = rhs[order[i]]
    for k in range(n):
        p = pivots[k]
        if p != k:
            tmp = vec[k]
            vec[k] = vec[p]
            vec[p] = tmp
    if profile is None:
        for i in range(n):
            acc = vec[i]
            for j in range(i):
                acc -= lu[i, uint64(j)] * vec[uint64(j)]
            vec[i] = acc
        for i in range(n - 1, -1, -1):
            acc = vec[i]
            for j in range(i + 1, n):
                acc -= lu[i, uint64(j)] * vec[uint64(j)]
            vec[i] = acc / lu[i, i]
    else:
        for i in range(n):
            acc = vec[i]
            for j in range(profile[i, 0], i):
                acc -= lu[i, uint64(j)] * vec[uint64(j)]
            vec[i] = acc
        for i in range(n - 1, -1, -1):
            acc = vec[i]
            for j in range(profile[i, 1], profile[i, 2]):
                acc -= lu[i, uint64(j)] * vec[uint64(j)]
            vec[i] = acc / lu[i, i]
    for i in range(n):
        out[order[i]] = vec[i]


# ------------------------------------------------- drive rows condensed out
# A flexible-joint arm's matrix has, per joint j, a motor row m = n_l + j with
# nonzeros only at (m, r_j), (m, m), (m, e) and a current row e = n_l + p + j
# with nonzeros only at (e, m), (e, e); the only other entry of their columns
# is (r_j, m), r_j being the joint's link coordinate. lu_factor orders those
# rows first (2 and 3 nonzeros) and eliminates them one entry at a time, after
# a full sort, a permuted copy and column and row scans of the whole matrix.
# drive_factor does the same arithmetic in closed form, then the same dense
# elimination of the link block in the same row order, so where it applies
# (it checks) its factor and drive_solve's solutions are bit-identical to
# lu_factor and lu_solve; where it does not, it declines and the caller falls
# back to them.
N_DRIVE_FACTORS = 6  # per joint: S_ee, S_em, S_mm′ (after eliminating e), S_mr, f_me, f_rm


@njit(cache=True)
def drive_factor(matrix, links, lu, pivots, order, scratch, factors):
    """Factor `matrix` with its drive rows condensed out; False when it is not in drive form.

    links (p,): link coordinate r_j of each joint; the matrix is n × n with n_l = n − 2p link
    rows, motor rows n_l … n_l + p − 1 and current rows n_l + p … n − 1, and the caller promises
    the drive pattern above (nonzeros elsewhere in drive rows or columns are not checked for).
    Declines (returns False, nothing usable written) unless lu_factor would order and pivot the
    drive rows as the closed form assumes: every drive entry of the pattern nonzero, every link
    row with at least 4 nonzeros, no pivot swap among the drive rows, and all entries read
    finite; lu_factor then gives the same factor. lu[:n_l, :n_l], pivots[:n_l] and order[:n_l]
    receive the link block's factor, pivots and row order; scratch: int64 (n, ≥ 2) (the Newton
    cache's profile); factors (p, N_DRIVE_FACTORS): the drive rows' elimination.
    """
    n = matrix.shape[0]
    p = links.shape[0]
    n_link = n - 2 * p
    total = 0.0
    for j in range(p):
        m = n_link + j
        e = m + p
        r = links[j]
        s_ee, s_em = matrix[e, e], matrix[e, m]
        s_mm, s_me, s_mr, s_rm = matrix[m, m], matrix[m, e], matrix[m, r], matrix[r, m]
        total += abs(s_ee) + abs(s_em) + abs(s_mm) + abs(s_me) + abs(s_mr) + abs(s_rm)
        if s_ee == 0.0 or s_em == 0.0 or s_mm == 0.0 or s_me == 0.0 or s_mr == 0.0 or s_rm == 0.0:
            return False
        if abs(s_me) > abs(s_ee):
            return False  # lu_factor would pivot on the motor row
        # The same operations as lu_factor's steps on e, then m (a multiplier is value · (1/pivot)).
        f_me = s_me * (1.0 / s_ee)
        s_mm_condensed = s_mm - f_me * s_em
        if not abs(s_rm) <= abs(s_mm_condensed):
            return False  # it would pivot on the link row (or the pivot is not finite)
        f_rm = s_rm * (1.0 / s_mm_condensed)
        factors[j, 0], factors[j, 1], factors[j, 2] = s_ee, s_em, s_mm_condensed
        factors[j, 3], factors[j, 4], factors[j, 5] = s_mr, f_me, f_rm
    # Link rows in lu_factor's order: by nonzero count (their one drive entry included), ties by index.
    counts = scratch[:, 0]
    position = scratch[:, 1]
    not_finite = 0  # an integer count, not a float sum: it vectorises (a sum is one long dependency chain)
    for i in range(n_link):
        c = 0
        for j in range(n_link):
            value = matrix[i, uint64(j)]
            c += value != 0.0
            not_finite += not abs(value) < np.inf
        counts[i] = c
    for j in range(p):
        counts[links[j]] += 1
    for i in range(n_link):
        if counts[i] < 4:
            return False  # lu_factor would order it among the drive rows
    if not_finite > 0 or not np.isfinite(total):
        return False
    _order_by_count(counts, n_link, order, pivots)  # pivots: scratch until the elimination writes them
    for a in range(n_link):
        position[order[a]] = a
    _permuted_copy(matrix, order, n_link, lu)
    for j in range(p):
        a = position[links[j]]
        lu[a, a] -= factors[j, 5] * factors[j, 3]
    return _dense_lu(lu, pivots, n_link)


@njit(cache=True)
def _dense_lu(lu, pivots, n):
    """Partial-pivoting LU of lu[:n, :n] in place, with lu_factor's pivot rule (the first of the
    largest) and arithmetic (multiplier value · (1/pivot)); zero multipliers are skipped."""
    for k in range(n):
        uk = uint64(k)
        best = k
        best_abs = abs(lu[uk, uk])
        for i in range(k + 1, n):
            value = abs(lu[uint64(i), uk])
            if value > best_abs:
                best, best_abs = i, value
        pivots[k] = best
        if best_abs == 0.0 or not np.isfinite(best_abs):
            return False
        if best != k:
            _swap_rows(lu, k, best, n)
        inv = 1.0 / lu[uk, uk]
        for i in range(k + 1, n):
            ui = uint64(i)
            value = lu[ui, uk]
            if value != 0.0:
                factor = value * inv
                lu[ui, uk] = factor
                for j in range(k + 1, n):
                    lu[ui, uint64(j)] -= factor * lu[uk, uint64(j)]
    return True


@njit(cache=True)
def drive_solve(links, lu, pivots, order, factors, rhs, out, work):
    """Solve matrix·out = rhs with a drive_factor factor (bit-identical to lu_solve on lu_factor's).

    rhs is not modified and must not overlap out; work: n floats of scratch.
    """
    n = rhs.shape[0]
    p = links.shape[0]
    n_link = n - 2 * p
    for i in range(n_link):
        out[i] = rhs[i]
    for j in range(p):  # forward through the drive rows: e, then m, then m's link row
        m = n_link + j
        condensed = rhs[m] - factors[j, 4] * rhs[m + p]
        out[m] = condensed
        out[links[j]] -= factors[j, 5] * condensed
    vec = work
    for i in range(n_link):
        vec[i] = out[order[i]]
    for k in range(n_link):
        q = pivots[k]
        if q != k:
            tmp = vec[k]
            vec[k] = vec[q]
            vec[q] = tmp
    for i in range(n_link):
        acc = vec[i]
        for j in range(i):
            acc -= lu[i, uint64(j)] * vec[uint64(j)]
        vec[i] = acc
    for i in range(n_link - 1, -1, -1):
        acc = vec[i]
        for j in range(i + 1, n_link):
            acc -= lu[i, uint64(j)] * vec[uint64(j)]
        vec[i] = acc / lu[i, i]
    for i in range(n_link):
        out[order[i]] = vec[i]
    for j in range(p):  # back through the drive rows: m, then e
        m = n_link + j
        motor = (out[m] - factors[j, 3] * out[links[j]]) / factors[j, 2]
        out[m] = motor
        out[m + p] = (rhs[m + p] - factors[j, 1] * motor) / factors[j, 0]
