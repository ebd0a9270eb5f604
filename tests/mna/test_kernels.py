"""The engine's own sparse pieces give SciPy's arrays and products bit for bit (a small circuit
runs on them without importing scipy.sparse)."""

import numpy as np
import pytest
import scipy.sparse as sp

from cnnpath.mna.kernels import Csr, add_matvec, neighbours, unique


@pytest.mark.parametrize("seed", range(6))
def test_csr_from_coo_is_scipys_conversion(seed):
    rng = np.random.default_rng(seed)
    n, m = int(rng.integers(1, 30)), int(rng.integers(1, 30))
    flat = rng.permutation(n * m)[: int(rng.integers(0, n * m + 1))]  # distinct positions
    twice = flat[: len(flat) // 3]  # ... a third of them twice (an element shorted)
    flat = rng.permutation(np.concatenate((flat, twice)))
    rows, cols, k = flat // m, flat % m, len(flat)
    vals = rng.standard_normal(k) * 10.0 ** rng.integers(-8, 8, k)
    at = np.flatnonzero(np.isin(flat, twice[::2]))  # half the pairs cancel: explicit zeros
    pairs = at[np.argsort(flat[at], kind="stable")].reshape(-1, 2)
    vals[pairs[:, 0]], vals[pairs[:, 1]] = 1.0, -1.0
    ref = sp.csr_matrix((vals, (rows, cols)), shape=(n, m))
    got = Csr.from_coo(vals, rows, cols, (n, m))
    assert np.array_equal(got.indptr, ref.indptr) and np.array_equal(got.indices, ref.indices)
    assert np.array_equal(got.data, ref.data)
    x = rng.standard_normal(m)
    assert np.array_equal(got @ x, ref @ x)
    out = rng.standard_normal(n)
    want = out.copy()
    add_matvec(ref, x, want)
    add_matvec(got, x, out)
    assert np.array_equal(out, want)


def test_neighbours_are_the_pattern_of_a_plus_its_transpose():
    rng = np.random.default_rng(3)
    n = 40
    rows, cols = rng.integers(0, n, 150), rng.integers(0, n, 150)
    keep = rows != cols
    rows, cols = rows[keep], cols[keep]
    g = sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    g = (g + g.T).tocsr()
    g.sort_indices()
    indptr, indices = neighbours(n, rows, cols)
    assert np.array_equal(indptr, g.indptr) and np.array_equal(indices, g.indices)
    assert indices.dtype == g.indices.dtype  # the front's compiled dilation reads them


def test_unique_is_numpys():
    a = np.random.default_rng(5).integers(-20, 20, 300)
    assert np.array_equal(unique(a), np.unique(a)) and unique(a).dtype == a.dtype
    assert unique(np.zeros(0, np.int64)).size == 0
