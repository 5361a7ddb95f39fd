"""The exact minimum-change problem of the ACA filter (the paper's Eq. 11, plus the command bounds).

    minimise   du^T R du
    subject to A du >= b   (row-wise)   and   lower <= du <= upper

for a small command dimension n (the quadrotor's n = 3).  With R = L L^T and z = L^T du this is the
projection of the origin onto the polyhedron {z : M z >= h} (M = [A; I; -I] L^{-T}).  Its unique solution
satisfies the KKT conditions with a set S of at most n active rows that are linearly independent
(Caratheodory), so the method enumerates every such set, smallest first: the candidate is the projection
of the origin onto {z : M_S z = h_S}, z = M_S^T (M_S M_S^T)^{-1} h_S; the first candidate whose multipliers
are >= 0 and which satisfies every row is optimal.  If none does, the problem is infeasible.  This is an
exact, finite method (at most sum_{k<=n} C(m + 2n, k) small solves, e.g. 988 for 12 rows and n = 3), not an
iterative one; it stops at the first KKT point, usually after a few dozen sets.

One halfspace and no active bound give the paper's closed form (Eq. 10): du = b R^{-1} a / (a^T R^{-1} a).
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = [
    "InfeasibleError",
    "solve_min_change",
    "solve_min_change_unchecked",
    "solve_min_change_into",
    "solve_min_change_warm",
]

_FEAS_TOL = 1e-11  # relative slack when checking a row (scaled by 1 + |h| + |M_i| |z|)
_DUAL_TOL = 1e-12  # multipliers above -tol count as >= 0
_INDEP_TOL = 1e-10  # Gram determinant / product of squared norms below this: dependent rows


class InfeasibleError(ValueError):
    """No command change satisfies the halfspace constraints and the bounds together."""


@njit(cache=True)
def _candidate(
    M: np.ndarray, h: np.ndarray, idx: np.ndarray, k: int, z: np.ndarray, gram: np.ndarray, lam: np.ndarray
) -> bool:
    """Projection of 0 onto {M_S z = h_S} into ``z``; False if rows dependent or a multiplier < 0.

    ``gram`` (>= k, >= k) and ``lam`` (>= k) are scratch space (no allocation per candidate set)."""
    n = M.shape[1]
    for i in range(n):
        z[i] = 0.0
    if k == 0:
        return True
    for a in range(k):
        for c in range(k):
            s = 0.0
            for i in range(n):
                s += M[idx[a], i] * M[idx[c], i]
            gram[a, c] = s
    scale = 1.0
    for a in range(k):
        scale *= gram[a, a]
    # Solve gram lam = h_S by Gaussian elimination with partial pivoting (k <= n, tiny).
    for a in range(k):
        lam[a] = h[idx[a]]
    det = 1.0
    for col in range(k):
        piv = col
        for r in range(col + 1, k):
            if abs(gram[r, col]) > abs(gram[piv, col]):
                piv = r
        if piv != col:
            for c in range(k):
                tmp = gram[col, c]
                gram[col, c] = gram[piv, c]
                gram[piv, c] = tmp
            tmp = lam[col]
            lam[col] = lam[piv]
            lam[piv] = tmp
        det *= gram[col, col]
        if abs(gram[col, col]) <= 1e-300:
            return False
        for r in range(col + 1, k):
            f = gram[r, col] / gram[col, col]
            for c in range(col, k):
                gram[r, c] -= f * gram[col, c]
            lam[r] -= f * lam[col]
    if abs(det) <= _INDEP_TOL * scale:
        return False
    for a in range(k - 1, -1, -1):
        s = lam[a]
        for c in range(a + 1, k):
            s -= gram[a, c] * lam[c]
        lam[a] = s / gram[a, a]
    lam_scale = 0.0
    for a in range(k):
        lam_scale = max(lam_scale, abs(lam[a]))
    for a in range(k):
        if lam[a] < -_DUAL_TOL * (1.0 + lam_scale):
            return False
    for a in range(k):
        for i in range(n):
            z[i] += lam[a] * M[idx[a], i]
    return True


@njit(cache=True)
def _feasible(M: np.ndarray, h: np.ndarray, z: np.ndarray) -> bool:
    n = M.shape[1]
    zn = 0.0
    for i in range(n):
        zn += z[i] * z[i]
    zn = np.sqrt(zn)
    for r in range(M.shape[0]):
        s = 0.0
        mn = 0.0
        for i in range(n):
            s += M[r, i] * z[i]
            mn += M[r, i] * M[r, i]
        if s < h[r] - _FEAS_TOL * (1.0 + abs(h[r]) + np.sqrt(mn) * zn):
            return False
    return True


@njit(cache=True)
def _enumerate(M: np.ndarray, h: np.ndarray, group: np.ndarray, z: np.ndarray, found: np.ndarray) -> int:
    """Find the KKT point; return the size k of its active set (its rows into ``found[:k]``), or -1 if infeasible.

    ``group[r]`` >= 0 marks bound rows of one coordinate: two rows of the same group are never active
    together (a lower and an upper bound of one coordinate).
    """
    m = M.shape[0]
    n = M.shape[1]
    # Rows of zero norm: only their feasibility matters (0 >= h).
    usable = np.empty(m, dtype=np.int64)
    n_use = 0
    for r in range(m):
        nr = 0.0
        for i in range(n):
            nr += M[r, i] * M[r, i]
        if nr > 1e-300:
            usable[n_use] = r
            n_use += 1
        elif h[r] > _FEAS_TOL * (1.0 + abs(h[r])):
            return -1
    idx = np.empty(n, dtype=np.int64)
    pos = np.empty(n, dtype=np.int64)
    gram = np.empty((n, n))
    lam = np.empty(n)
    for k in range(0, min(n, n_use) + 1):
        # Enumerate k-subsets of the usable rows in lexicographic order.
        for a in range(k):
            pos[a] = a
        while True:
            ok = True
            for a in range(k):
                idx[a] = usable[pos[a]]
            for a in range(k):
                ga = group[idx[a]]
                if ga >= 0:
                    for c in range(a + 1, k):
                        if group[idx[c]] == ga:
                            ok = False
            if ok and _candidate(M, h, idx, k, z, gram, lam) and _feasible(M, h, z):
                for c in range(k):
                    found[c] = idx[c]
                return k
            # next combination
            a = k - 1
            while a >= 0 and pos[a] == n_use - k + a:
                a -= 1
            if a < 0:
                break
            pos[a] += 1
            for c in range(a + 1, k):
                pos[c] = pos[c - 1] + 1
    return -1


@njit(cache=True)
def _rows(A: np.ndarray, b: np.ndarray, L: np.ndarray, lower: np.ndarray, upper: np.ndarray):
    """(M, h, group, bound_row): the rows M z >= h of the problem in z = L^T du (halfspaces, then per
    coordinate its finite lower and upper bound), ``group`` as in :func:`_enumerate`, and ``bound_row[2 i]``,
    ``bound_row[2 i + 1]`` the rows of coordinate i's lower and upper bound (-1: none)."""
    n = L.shape[0]
    m = A.shape[0]
    n_low = 0
    n_up = 0
    for i in range(n):
        if np.isfinite(lower[i]):
            n_low += 1
        if np.isfinite(upper[i]):
            n_up += 1
    rows = m + n_low + n_up
    Graw = np.zeros((rows, n))
    h = np.empty(rows)
    group = np.full(rows, -1, dtype=np.int64)
    bound_row = np.full(2 * n, -1, dtype=np.int64)
    for r in range(m):
        for i in range(n):
            Graw[r, i] = A[r, i]
        h[r] = b[r]
    r = m
    for i in range(n):
        if np.isfinite(lower[i]):
            Graw[r, i] = 1.0
            h[r] = lower[i]
            group[r] = i
            bound_row[2 * i] = r
            r += 1
        if np.isfinite(upper[i]):
            Graw[r, i] = -1.0
            h[r] = -upper[i]
            group[r] = i
            bound_row[2 * i + 1] = r
            r += 1
    # M = Graw L^{-T}: each row m solves L m = g (forward substitution).
    M = np.empty((rows, n))
    for rr in range(rows):
        for i in range(n):
            s = Graw[rr, i]
            for c in range(i):
                s -= L[i, c] * M[rr, c]
            M[rr, i] = s / L[i, i]
    return M, h, group, bound_row


@njit(cache=True)
def _back_substitute(L: np.ndarray, z: np.ndarray, du: np.ndarray) -> None:
    """du = L^{-T} z."""
    n = L.shape[0]
    for i in range(n - 1, -1, -1):
        s = z[i]
        for c in range(i + 1, n):
            s -= L[c, i] * du[c]
        du[i] = s / L[i, i]


@njit(cache=True)
def _solve_core(
    A: np.ndarray, b: np.ndarray, L: np.ndarray, lower: np.ndarray, upper: np.ndarray, du: np.ndarray
) -> int:
    """Solve with R = L L^T (L lower triangular); write du; return the active-set size or -1."""
    M, h, group, _ = _rows(A, b, L, lower, upper)
    n = L.shape[0]
    z = np.empty(n)
    k = _enumerate(M, h, group, z, np.empty(n, dtype=np.int64))
    if k < 0:
        return -1
    _back_substitute(L, z, du)
    return k


_WARM_MARGIN = 1e-9  # relative: a warm set counts only if its multipliers and the other rows' slacks exceed this


@njit(cache=True)
def _warm_candidate(M: np.ndarray, h: np.ndarray, group: np.ndarray, idx: np.ndarray, k: int, z: np.ndarray) -> bool:
    """Whether the rows ``idx[:k]`` (ascending) are the active set that :func:`_enumerate` would return, with
    its z written into ``z``: a KKT point (as there) that is not degenerate: every multiplier and every other
    row's slack is clearly positive, so no other set of rows can pass the enumeration's test (the optimum
    is unique and so is its representation by independent, strictly active rows)."""
    n = M.shape[1]
    for a in range(k):
        for c in range(a + 1, k):
            if group[idx[a]] >= 0 and group[idx[a]] == group[idx[c]]:
                return False
    lam = np.empty(n)
    if not _candidate(M, h, idx, k, z, np.empty((n, n)), lam) or not _feasible(M, h, z):
        return False
    lam_scale = 0.0
    for a in range(k):
        lam_scale = max(lam_scale, abs(lam[a]))
    for a in range(k):
        if lam[a] <= _WARM_MARGIN * (1.0 + lam_scale):
            return False
    zn = 0.0
    for i in range(n):
        zn += z[i] * z[i]
    zn = np.sqrt(zn)
    for r in range(M.shape[0]):
        member = False
        for a in range(k):
            if idx[a] == r:
                member = True
        if member:
            continue
        s = 0.0
        mn = 0.0
        for i in range(n):
            s += M[r, i] * z[i]
            mn += M[r, i] * M[r, i]
        if s - h[r] <= _WARM_MARGIN * (1.0 + abs(h[r]) + np.sqrt(mn) * zn):
            return False
    return True


@njit(cache=True)
def solve_min_change_warm(
    A: np.ndarray,
    b: np.ndarray,
    L: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    du: np.ndarray,
    warm: np.ndarray,
    n_warm: int,
) -> int:
    """:func:`solve_min_change_into` that first tries a guessed active set: the same du and active-set
    size, bit for bit (the guess is taken only when it is the set the enumeration would find).

    ``warm[:n_warm]`` names rows: ``r >= 0`` halfspace r, ``-1 - 2 i`` / ``-2 - 2 i`` the lower / upper
    bound of coordinate i.  On return ``warm[:k]`` names the active set found (k the return value; -1:
    infeasible), e.g. for the next solve with one more halfspace.
    """
    M, h, group, bound_row = _rows(A, b, L, lower, upper)
    n = L.shape[0]
    z = np.empty(n)
    idx = np.empty(n, dtype=np.int64)
    k = -1
    if 0 < n_warm <= n:
        ok = True
        for a in range(n_warm):
            w = warm[a]
            r = w if w >= 0 else bound_row[-1 - w]
            if r < 0 or r >= M.shape[0]:
                ok = False
            idx[a] = r
        if ok:
            idx[:n_warm].sort()
            if _warm_candidate(M, h, group, idx, n_warm, z):
                k = n_warm
    if k < 0:
        k = _enumerate(M, h, group, z, idx)
        if k < 0:
            return -1
    for a in range(k):
        r = idx[a]
        warm[a] = r
        for w in range(2 * n):
            if bound_row[w] == r:
                warm[a] = -1 - w
    _back_substitute(L, z, du)
    return k


#: The compiled solver for other compiled code: ``solve_min_change_into(A, b, L, lower, upper, du) -> active``
#: writes du and returns the size of the active set, or -1 if infeasible (no checks; see
#: :func:`solve_min_change_unchecked` for the arguments).
solve_min_change_into = _solve_core


def solve_min_change_unchecked(
    A: np.ndarray, b: np.ndarray, L: np.ndarray, lower: np.ndarray, upper: np.ndarray
) -> tuple[np.ndarray, int]:
    """The solver without input checks, for the filter's inner loop.

    Parameters
    ----------
    A : numpy.ndarray, shape (m, n), float64, C-contiguous
    b : numpy.ndarray, shape (m,)
    L : numpy.ndarray, shape (n, n)
        Lower Cholesky factor of R.
    lower, upper : numpy.ndarray, shape (n,)
        Bounds (+-inf where absent).

    Returns
    -------
    du : numpy.ndarray, shape (n,)
    active : int
        Size of the active set at the solution.

    Raises
    ------
    InfeasibleError
    """
    du = np.empty(L.shape[0])
    k = _solve_core(A, b, L, lower, upper, du)
    if k < 0:
        raise InfeasibleError("no command change satisfies the halfspace constraints and the bounds")
    return du, k


def _as_bound(name: str, value: object, n: int, fill: float) -> np.ndarray:
    if value is None:
        return np.full(n, fill)
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},) or be a scalar, got {arr.shape}")
    if np.any(np.isnan(arr)):
        raise ValueError(f"{name} must not contain NaN, got {arr.tolist()}")
    return np.ascontiguousarray(arr)


def solve_min_change(
    A: np.ndarray, b: np.ndarray, R: np.ndarray, lower: np.ndarray | None = None, upper: np.ndarray | None = None
) -> np.ndarray:
    """Exact minimiser of du^T R du subject to A du >= b (row-wise) and lower <= du <= upper.

    Parameters
    ----------
    A : array_like, shape (m, n)
        Halfspace normals (m >= 0 rows; n <= 6, the method enumerates active sets).
    b : array_like, shape (m,)
        Right-hand sides.
    R : array_like, shape (n, n)
        Symmetric positive-definite weight.
    lower, upper : array_like, shape (n,) or scalar, optional
        Bounds on du (use -inf/inf for none); default unbounded.

    Returns
    -------
    numpy.ndarray, shape (n,)
        The unique minimiser (float64), accurate to about 1e-12 relative on well-conditioned problems.

    Raises
    ------
    InfeasibleError
        If no du satisfies every constraint (a subclass of ValueError).
    ValueError
        On malformed input (shapes, NaN, R not symmetric positive definite, lower > upper).
    """
    R = np.asarray(R, dtype=np.float64)
    if R.ndim != 2 or R.shape[0] != R.shape[1] or R.shape[0] < 1:
        raise ValueError(f"R must be a square (n, n) matrix, got shape {R.shape}")
    n = R.shape[0]
    if n > 6:
        raise ValueError(f"R is {n}x{n}: solve_min_change enumerates active sets and is for n <= 6")
    if not np.all(np.isfinite(R)) or not np.allclose(R, R.T, rtol=1e-12, atol=0.0):
        raise ValueError("R must be finite and symmetric")
    try:
        L = np.linalg.cholesky(R)
    except np.linalg.LinAlgError:
        raise ValueError("R must be positive definite") from None
    A = np.asarray(A, dtype=np.float64)
    if A.size == 0:
        A = A.reshape(0, n)
    if A.ndim != 2 or A.shape[1] != n:
        raise ValueError(f"A must have shape (m, {n}) to match R, got {A.shape}")
    b = np.asarray(b, dtype=np.float64).reshape(-1)
    if b.shape != (A.shape[0],):
        raise ValueError(f"b must have shape ({A.shape[0]},) to match A, got {b.shape}")
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(b))):
        raise ValueError("A and b must be finite")
    lo = _as_bound("lower", lower, n, -np.inf)
    hi = _as_bound("upper", upper, n, np.inf)
    if np.any(lo > hi):
        raise InfeasibleError(f"lower {lo.tolist()} exceeds upper {hi.tolist()}")
    du, _ = solve_min_change_unchecked(np.ascontiguousarray(A), np.ascontiguousarray(b), L, lo, hi)
    return du
