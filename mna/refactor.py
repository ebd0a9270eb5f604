"""A MOS circuit's sparse LU refactorised in a kept pivot order by a compiled kernel.

SuperLU orders and pivots anew at every call (``sparse_lu.factorize_sparse``); a MOS circuit
refactorises at every Newton iteration, its pattern fixed and its pivots seldom changing.
``Refactor`` keeps SuperLU's row and column permutations and the patterns of its L and U, and
factorises the next Jacobians in that order (``lu_jit.refactor``, left-looking, no pivoting)
while every pivot stays at least ``REL`` of the largest entry at or below it in its column,
SuperLU's own threshold (DiagPivotThresh 0.001) applied to the kept pivot; when one falls
below, SuperLU factorises that Jacobian and its order is kept instead. This is ngspice's
scheme (SMPluFac in the kept order, SMPreorder when a pivot fails), with SuperLU's
relative threshold where ngspice's refactorisation checks only an absolute one.

The kernel eliminates entry by entry where SuperLU works by supernodes: the factors agree
to rounding, not bit for bit, so it is used only where the compiled MOS load is
(``devices.mos_kernels``, switch ``CNNPATH_JIT``); the NumPy path keeps SuperLU's.
"""

import numpy as np

from . import scipy_ext

REL = 1e-3  # a kept pivot must be at least this fraction of its column's largest entry
CHECK = 1e-8  # the first refactorisation must give SuperLU's factors to this (relative)


class FixedLU:
    """The factors of one refactorisation, and their solve (``solve(rhs)``, a vector or an
    (n, k) array, as SuperLU's)."""

    __slots__ = ("_ref", "lx", "ux")

    def __init__(self, ref, lx, ux):
        self._ref, self.lx, self.ux = ref, lx, ux

    def solve(self, rhs):
        r = self._ref
        b = np.asarray(rhs, dtype=float)
        two = b.reshape(len(b), -1)
        out = np.empty(two.shape)
        r.kernels.solve(r.perm_r, r.perm_c, r.lp, r.li, self.lx, r.up, r.ui, self.ux, two, out)
        return out.reshape(b.shape)


class Refactor:
    """SuperLU's pivot order and factor patterns for one system (``of``), and ``factor``."""

    def __init__(self, kernels, n, perm_r, perm_c, take, bp, bi, lp, li, up, ui):
        self.kernels, self.n = kernels, n
        self.perm_r, self.perm_c = perm_r, perm_c
        self.take, self.bp, self.bi = take, bp, bi
        self.lp, self.li, self.up, self.ui = lp, li, up, ui
        self._work = np.zeros(n)

    @classmethod
    def of(cls, kernels, system, lu, data, options):
        """The pivot order of SuperLU's ``lu`` of ``data`` (its row and column permutations,
        ``options`` SuperLU's as ``sparse_lu`` calls it),
        or None when it cannot be kept: the patterns of L and U are those of the permuted
        pattern's elimination in that order (``_patterns``; SuperLU's own leave out entries
        that were zero in ``data``), and refactorising ``data`` must solve as ``lu`` does."""
        n = system.n
        pr, pc = np.asarray(lu.perm_r, np.int64), np.asarray(lu.perm_c, np.int64)
        # B = Pr A Pc: A[i, j] goes to B[pr[i], pc[j]]; B's entries by column, rows ascending
        acols = np.repeat(np.arange(n), np.diff(system.indptr))
        brow, bcol = pr[system.indices], pc[acols]
        take = np.lexsort((brow, bcol))
        bi = brow[take]
        bp = np.concatenate(([0], np.cumsum(np.bincount(bcol, minlength=n))))
        pats = _patterns(n, bp, bi, options)
        if pats is None:
            return None
        ref = cls(kernels, n, pr, pc, take.astype(np.int64), bp.astype(np.int64),
                  bi.astype(np.int64), *pats)
        got = ref.factor(data)
        if got is None:
            return None
        rhs = np.random.default_rng(0).standard_normal(n)
        want = lu.solve(rhs)
        if not np.max(np.abs(got.solve(rhs) - want)) <= CHECK * np.max(np.abs(want)):
            return None
        return ref

    def factor(self, data):
        """A ``FixedLU`` of ``data`` in the kept order, or None when a pivot failed."""
        lx = np.empty(len(self.li))
        ux = np.empty(len(self.ui))
        bad = self.kernels.refactor(np.ascontiguousarray(data, dtype=float), self.take,
                                    self.bp, self.bi, self.lp, self.li, self.up, self.ui,
                                    lx, ux, self._work, REL)
        return None if bad >= 0 else FixedLU(self, lx, ux)


def _patterns(n, bp, bi, options):
    """(lp, li, up, ui): the patterns of L (strictly lower) and U (diagonal last, rows
    ascending) of the permuted matrix's elimination with its diagonal as pivots, from
    SuperLU's factors of the pattern with a dominant diagonal and every entry nonzero (so
    no entry cancels and no row is exchanged); None if SuperLU reorders it all the same."""
    gstrf = scipy_ext.load("scipy.sparse.linalg._dsolve._superlu").gstrf
    rows = bi.astype(np.intc)
    cols = np.repeat(np.arange(n), np.diff(bp))
    vals = np.random.default_rng(1).uniform(0.5, 1.0, len(rows))
    vals[rows == cols] = 4.0 * n
    opts = dict(options, ColPerm="NATURAL")
    lu = gstrf(n, len(rows), vals, rows, bp.astype(np.intc),
                csc_construct_func=_sorted_pattern, ilu=False, options=opts)
    ident = np.arange(n)
    if not (np.array_equal(lu.perm_r, ident) and np.array_equal(lu.perm_c, ident)):
        return None
    (lindptr, lindices), (uindptr, uindices) = lu.L, lu.U
    lcols = np.repeat(ident, np.diff(lindptr))
    low = lindices > lcols  # the unit diagonal is implicit
    lp = np.concatenate(([0], np.cumsum(np.bincount(lcols[low], minlength=n))))
    up, ui = uindptr.astype(np.int64), uindices.astype(np.int64)
    ucols = np.repeat(ident, np.diff(up))
    if np.any(np.diff(up) < 1) or not np.array_equal(ui[up[1:] - 1], ident) or \
            np.any(ui > ucols):
        return None
    held = np.concatenate((lcols[low] * n + lindices[low], ucols * n + ui))
    if not np.all(np.isin(cols * n + bi, held)):
        return None
    return lp.astype(np.int64), lindices[low].astype(np.int64), up, ui


def _sorted_pattern(arrays, shape):
    """SuperLU's ``csc_construct_func`` for a factor whose pattern alone is read: (indptr,
    row indices ascending within each column), as ``csc_array(...).sort_indices()`` leaves
    them, without importing ``scipy.sparse``. SuperLU hands over arrays longer than the
    factor (``indptr[-1]`` entries are its own)."""
    _, indices, indptr = arrays
    indptr = np.asarray(indptr)
    indices = np.asarray(indices)[:indptr[-1]]
    cols = np.repeat(np.arange(shape[1]), np.diff(indptr))
    return indptr, indices[np.lexsort((indices, cols))]
