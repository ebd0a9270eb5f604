"""In-place sparse products (out += A @ x without the allocation and dispatch of ``A @ x``)
and the finiteness test of the Newton loop.

The products are SciPy's compiled kernels (``csr_matvec``, ``dia_matvec``; about 1.5x faster
than ``A @ x`` on 6400 unknowns), taken without importing ``scipy.sparse`` (``scipy_ext``);
``Csr`` holds a CSR matrix's arrays for them, so a small circuit never builds a SciPy matrix.
"""

import math

import numpy as np

from . import scipy_ext

_csr_matvec = _dia_matvec = None  # SciPy's kernels, loaded by ``_kernels`` on first use
_LOADED = False


def _kernels():
    """True when SciPy's ``csr_matvec`` and ``dia_matvec`` are loaded (first call loads)."""
    global _csr_matvec, _dia_matvec, _LOADED
    if not _LOADED:
        try:
            tools = scipy_ext.load("scipy.sparse._sparsetools")
            _csr_matvec, _dia_matvec = tools.csr_matvec, tools.dia_matvec
        except (ImportError, AttributeError):  # pragma: no cover - other SciPy layouts
            _csr_matvec = _dia_matvec = None
        _LOADED = True
    return _csr_matvec is not None


class Csr:
    """A CSR matrix's arrays (sorted columns in each row), for ``add_matvec`` and ``adder``:
    the product SciPy's ``csr_matrix`` computes, without building one."""

    format = "csr"
    __slots__ = ("shape", "data", "indices", "indptr")

    def __init__(self, data, indices, indptr, shape):
        self.data, self.indices, self.indptr, self.shape = data, indices, indptr, shape

    @classmethod
    def from_coo(cls, vals, rows, cols, shape):
        """``csr_matrix((vals, (rows, cols)), shape)``: each row's columns sorted, duplicate
        entries summed (kept when they cancel), as SciPy's conversion does; the same numbers
        where no position occurs more than twice (SciPy's sort may sum three in any order)."""
        rows, cols = np.asarray(rows, np.int64), np.asarray(cols, np.int64)
        order = np.lexsort((cols, rows))
        r, c, v = rows[order], cols[order], np.asarray(vals, float)[order]
        new = np.ones(len(r), bool)
        new[1:] = (r[1:] != r[:-1]) | (c[1:] != c[:-1])
        first = np.flatnonzero(new)
        data = v[first]
        np.add.at(data, np.cumsum(new)[~new] - 1, v[~new])  # one by one, in order
        counts = np.bincount(r[first], minlength=shape[0])
        indptr = np.concatenate(([0], np.cumsum(counts))).astype(np.int32)
        return cls(data, c[first].astype(np.int32), indptr, shape)

    def __matmul__(self, x):
        out = np.zeros(self.shape[0])  # as SciPy's product: zeros, then csr_matvec
        add_matvec(self, np.ascontiguousarray(x, dtype=np.float64), out)
        return out


def add_matvec(m, x, out):
    """out += m @ x for a sparse matrix (``Csr``, ``DiagonalMatrix`` or SciPy's) m and float64
    vectors x, out."""
    if isinstance(m, DiagonalMatrix):
        return m.add(x, out)
    if m.format == "csr" and (_csr_matvec is not None or _kernels()):
        return _csr_matvec(m.shape[0], m.shape[1], m.indptr, m.indices, m.data, x, out)
    out += m @ x


def adder(m):
    """A function ``f(x, out)`` doing out += m @ x for the CSR matrix m (its arrays bound now:
    m's data may change in place, not be replaced)."""
    if m.format != "csr" or not _kernels():
        def f(x, out):
            out += m @ x
        return f
    nr, nc, ip, ix, data = m.shape[0], m.shape[1], m.indptr, m.indices, m.data

    def f(x, out):
        _csr_matvec(nr, nc, ip, ix, data, x, out)
    return f


MAX_DIAGONALS = 8  # a matrix on at most this many diagonals may be stored by diagonals


def index_dtype(size):
    """The integer dtype of indices into ``size`` entries: int32 while they fit, else int64
    (an index array kept for a run costs half as much)."""
    return np.int32 if size < 2 ** 31 else np.int64


def compact_index(a, size):
    """``a`` (indices into ``size`` entries, ground -1) as ``index_dtype(size)``."""
    return np.asarray(a).astype(index_dtype(size), copy=False)


def compact_signs(coef):
    """``coef`` as int8 when every entry is -1, 0 or 1 (a stamp's sign: the products with it
    are the same floats), else unchanged."""
    coef = np.asarray(coef)
    small = coef.astype(np.int8)
    return small if np.array_equal(small, coef) else coef


class DiagonalLayout:
    """Where the entries (rows, cols) of a ``shape`` matrix go when it is stored by its
    diagonals (SciPy's DIA layout, C order): data[k, j] = A[j - offsets[k], j], ascending
    offsets, one spare column past the last that the product never reads.

    ``pos``: flat position of each entry. ``of(rows, cols, shape)`` is None unless the
    entries lie on at most ``MAX_DIAGONALS`` diagonals that they fill at least half of
    (a grid's 5-point pattern fills nearly all of its 5).
    """

    def __init__(self, rows, cols, shape, offsets):
        self.shape, self.offsets = shape, offsets.astype(np.int32)
        self.width = shape[1] + 1
        k = np.searchsorted(offsets, cols.astype(np.int64) - rows)
        self.pos = compact_index(k * self.width + cols, len(offsets) * self.width)

    @classmethod
    def of(cls, rows, cols, shape):
        if not _kernels() or not len(rows):
            return None
        offsets = unique(cols.astype(np.int64) - rows)
        if len(offsets) > MAX_DIAGONALS or len(offsets) * (shape[1] + 1) > 2 * len(rows):
            return None
        return cls(rows, cols, shape, offsets)

    def zeros(self):
        """A data array (len(offsets), width) of zeros."""
        return np.zeros((len(self.offsets), self.width))

    def adder(self, data):
        """``f(x, out)`` doing out += A @ x for the matrix whose data array is ``data`` (kept:
        it may change in place). Each row's products are added in ascending column order, as
        a column-sorted CSR product adds them: the same sums, bit for bit (the positions no
        entry fills hold zeros)."""
        (nr, nc), nd, width, offsets = self.shape, len(self.offsets), self.width, self.offsets
        flat = data.reshape(-1)

        def f(x, out):
            _dia_matvec(nr, nc, nd, width, offsets, flat, x, out)
        return f


class DiagonalMatrix:
    """A matrix stored by diagonals (``DiagonalLayout``), for ``add_matvec``; ``values`` in
    the layout's entry order, or ``data``: the whole stored array (kept, not copied)."""

    def __init__(self, layout, values=None, data=None):
        self.layout = layout
        self.offsets = layout.offsets  # ascending, int32
        if data is None:
            data = layout.zeros()
            data.reshape(-1)[layout.pos] = values
        self.data = data
        self.add = layout.adder(self.data)


def ranges(starts, ends):
    """Concatenation of ``arange(starts[k], ends[k])`` over k, in one vectorised gather."""
    counts = ends - starts
    offs = np.repeat(starts - np.concatenate(([0], np.cumsum(counts)[:-1])), counts)
    return offs + np.arange(offs.size)


def unique(a):
    """The distinct entries of the 1-d array ``a``, sorted: ``np.unique(a)``, whose hash
    table imports ``numpy.ma`` (about 15 ms) on first use."""
    s = np.sort(a)
    return s[np.concatenate(([True], s[1:] != s[:-1]))] if len(s) else s


def neighbours(n, rows, cols):
    """(indptr, indices): each unknown's neighbours in the graph of the edges (rows, cols),
    either direction, once each in ascending order: the pattern of A + A^T, as SciPy's
    ``(A + A.T).tocsr()`` gives it (``index_dtype`` indices), without importing
    ``scipy.sparse``. One sort of the edges' keys row * n + column."""
    keys = np.concatenate((np.asarray(rows, np.int64), np.asarray(cols, np.int64)))
    keys *= n
    keys[:len(rows)] += cols
    keys[len(rows):] += rows
    keys.sort()
    new = np.empty(len(keys), bool)
    new[:1] = True
    np.not_equal(keys[1:], keys[:-1], out=new[1:])
    keys = keys[new]
    indptr = np.searchsorted(keys, np.arange(n + 1, dtype=np.int64) * n)
    np.remainder(keys, n, out=keys)
    return indptr, keys.astype(index_dtype(n))


def distinct(a, mark):
    """The entries of the int array ``a`` once each, in no particular order, in work
    proportional to its length: each entry keeps the last position it is written at in
    ``mark`` (a scratch array as long as the largest entry allows)."""
    k = np.arange(a.size)
    mark[a] = k
    return a[mark[a] == k]


_SUM = np.add.reduce  # ``a.sum()`` of a vector without its Python-level wrapper


def finite(a):
    """True when every entry of the vector ``a`` is finite (a sum is; a huge finite sum
    falls back to the test)."""
    return math.isfinite(_SUM(a, axis=None)) or bool(np.isfinite(a).all())
