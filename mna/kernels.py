"""In-place sparse products (out += A @ x without the allocation and dispatch of ``A @ x``)
and the finiteness test of the Newton loop."""

import math

import numpy as np

try:  # SciPy's compiled kernels; about 1.5x faster than ``A @ x`` on 6400 unknowns
    from scipy.sparse._sparsetools import csr_matvec as _csr_matvec
    from scipy.sparse._sparsetools import dia_matvec as _dia_matvec
except ImportError:  # pragma: no cover - other SciPy layouts
    _csr_matvec = _dia_matvec = None


def add_matvec(m, x, out):
    """out += m @ x for a sparse matrix m and float64 vectors x, out."""
    if _csr_matvec is not None and m.format == "csr":
        return _csr_matvec(m.shape[0], m.shape[1], m.indptr, m.indices, m.data, x, out)
    out += m @ x


def adder(m):
    """A function ``f(x, out)`` doing out += m @ x for the CSR matrix m (its arrays bound now:
    m's data may change in place, not be replaced)."""
    if _csr_matvec is None or m.format != "csr":
        def f(x, out):
            out += m @ x
        return f
    nr, nc, ip, ix, data = m.shape[0], m.shape[1], m.indptr, m.indices, m.data

    def f(x, out):
        _csr_matvec(nr, nc, ip, ix, data, x, out)
    return f


def diagonal_adder(shape, offsets, data):
    """``f(x, out)`` doing out += A @ x for A (``shape``) stored by diagonals: ``data``
    (len(offsets), L), C order, with data[k, j] = A[j - offsets[k], j] (SciPy's DIA layout;
    columns j >= shape[1] are never read). Each row's products are added in the order of
    ``offsets``: ascending offsets add them as a column-sorted CSR product does, bit for bit.
    None when SciPy's kernel is not at hand."""
    if _dia_matvec is None:  # pragma: no cover - other SciPy layouts
        return None
    nr, nc = shape
    nd, width = data.shape
    flat = data.reshape(-1)

    def f(x, out):
        _dia_matvec(nr, nc, nd, width, offsets, flat, x, out)
    return f


def finite(a):
    """True when every entry is finite (a sum is; a huge finite sum falls back to the test)."""
    return math.isfinite(float(a.sum())) or bool(np.isfinite(a).all())
