"""The numba kernels of ``sparse_lu.Refactor`` (imported only when the compiled MOS load is in
use): a left-looking sparse LU in a fixed pivot order, and its solve. ``cache=True``, no
fastmath."""

import numpy as np
from numba import njit


@njit(cache=True)
def refactor(data, take, bp, bi, lp, li, up, ui, lx, ux, work, rel):
    """Factorise B = Pr A Pc in the kept pivot order: column j of B is ``data[take[k]]`` at
    rows ``bi[k]``, k in bp[j]:bp[j+1]; L (strictly lower) and U (diagonal last) are written
    into ``lx``, ``ux`` on the kept patterns (rows ascending). ``work``: n zeros, left zero.
    Returns -1, or the first column whose pivot is below ``rel`` of the largest entry at or
    below it (or not finite): the order must be chosen again."""
    n = len(bp) - 1
    for j in range(n):
        for k in range(bp[j], bp[j + 1]):
            work[bi[k]] = data[take[k]]
        for p in range(up[j], up[j + 1] - 1):  # rows above the diagonal, ascending
            r = ui[p]
            u = work[r]
            ux[p] = u
            work[r] = 0.0
            if u != 0.0:
                for q in range(lp[r], lp[r + 1]):
                    work[li[q]] -= lx[q] * u
        pivot = work[j]
        work[j] = 0.0
        ux[up[j + 1] - 1] = pivot
        big = abs(pivot)
        for q in range(lp[j], lp[j + 1]):
            big = max(big, abs(work[li[q]]))
        bad = not (abs(pivot) >= rel * big) or not (abs(pivot) > 0.0) or not np.isfinite(big)
        for q in range(lp[j], lp[j + 1]):
            i = li[q]
            lx[q] = work[i] / pivot if not bad else 0.0
            work[i] = 0.0
        if bad:  # ``work`` is zero again: later columns were not scattered yet
            return j
    return -1


@njit(cache=True)
def solve(perm_r, perm_c, lp, li, lx, up, ui, ux, rhs, out):
    """out[:, c] = A^-1 rhs[:, c] for Pr A Pc = L U (``refactor``'s factors)."""
    n = len(perm_r)
    y = np.empty(n)
    for c in range(rhs.shape[1]):
        for i in range(n):
            y[perm_r[i]] = rhs[i, c]
        for j in range(n):  # L y = Pr b, unit diagonal
            v = y[j]
            if v != 0.0:
                for q in range(lp[j], lp[j + 1]):
                    y[li[q]] -= lx[q] * v
        for j in range(n - 1, -1, -1):  # U z = y, by columns
            last = up[j + 1] - 1
            v = y[j] / ux[last]
            y[j] = v
            if v != 0.0:
                for p in range(up[j], last):
                    y[ui[p]] -= ux[p] * v
        for i in range(n):
            out[i, c] = y[perm_c[i]]
