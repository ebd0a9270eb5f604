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


def test_linear_part_from_the_last_one_is_built_afresh():
    """A new step's G + ag0 C on a cell array (C on the diagonal) is the last step's matrix
    with the diagonal replaced (``System.matvec_form``'s ``like``): the same stored array
    bit for bit as one built from G's entries, the last one left as it was."""
    import cnnpath
    from cnnpath.mna.kernels import DiagonalMatrix
    from cnnpath.mna.linsolve import LinearSolver
    from cnnpath.mna.system import System

    system = System(cnnpath.compile_map(np.ones((8, 8), dtype=bool), (4, 4), tstop=1e-7))
    assert system.c_diag is not None
    kept = LinearSolver(system)
    steps = (0.0, 1e-12 / 1e-9, 2e-12 / 3e-10, -0.0)
    for ag0 in steps:
        before = kept._jlin
        old = None if before is None else before[1].data.copy()
        data, m = kept.linear_part(ag0)
        fresh_data, fresh = LinearSolver(system).linear_part(ag0)
        assert isinstance(m, DiagonalMatrix) and data is fresh_data is system.g_data
        assert np.array_equal(m.data.view(np.int64), fresh.data.view(np.int64))
        if before is not None:
            assert np.array_equal(before[1].data.view(np.int64), old.view(np.int64))
            assert m.data is not before[1].data
