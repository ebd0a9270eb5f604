"""The kept pivot order of a MOS circuit's LU (mna/refactor.py): its refactorisations solve as
SuperLU's do, a pivot that falls below the threshold orders anew, and whole runs on the
compiled path give the NumPy path's points to rounding."""

import importlib.util

import numpy as np
import pytest
from test_mos_kernels import kernel, ring

from cnnpath.devices import mos_kernels
from cnnpath.mna import Simulator, accel, sparse_lu
from cnnpath.mna.refactor import REL, FixedLU, Refactor
from cnnpath.mna.system import System
from cnnpath.netlist.reader import read_text

pytestmark = pytest.mark.skipif(importlib.util.find_spec("numba") is None,
                                reason="numba is not installed (the compiled refactorisation)")

STAGES = 120  # a ring of 120 inverters: 122 unknowns, past DENSE_MAX


def lu_jit():
    from cnnpath.mna import lu_jit
    return lu_jit


def _system():
    s = System(read_text(ring(STAGES)))
    assert s.n > sparse_lu.DENSE_MAX
    return s


def _jacobian(s, rng):
    """Random values on the pattern, the diagonal large enough to be SuperLU's pivots."""
    data = rng.uniform(-1.0, 1.0, s.nnz)
    data[s.diag_slots] = rng.uniform(4.0, 8.0, s.n)
    return data


def test_kept_order_solves_as_superlu():
    s = _system()
    rng = np.random.default_rng(7)
    first = _jacobian(s, rng)
    ref = Refactor.of(lu_jit(), s, sparse_lu.factorize_sparse(s, first), first,
                      sparse_lu.OPTIONS)
    assert ref is not None
    for _ in range(4):
        data = _jacobian(s, rng)
        got = ref.factor(data)
        want = sparse_lu.factorize_sparse(s, data)
        rhs = rng.standard_normal((s.n, 3))
        for b in (rhs[:, 1], np.asfortranarray(rhs)):
            x = got.solve(b)
            assert x.shape == b.shape
            np.testing.assert_allclose(x, want.solve(b), rtol=1e-10, atol=1e-12)


def test_a_failing_pivot_orders_anew(monkeypatch):
    """A kept pivot below REL of its column's largest entry refuses the refactorisation;
    factorize() then takes SuperLU's factors of that Jacobian and keeps their order."""
    s = _system()
    rng = np.random.default_rng(8)
    first = _jacobian(s, rng)
    ref = Refactor.of(lu_jit(), s, sparse_lu.factorize_sparse(s, first), first,
                      sparse_lu.OPTIONS)
    # the pivot of B's first column: the entry of A that Pr A Pc puts at (0, 0)
    i, j = int(np.argmax(ref.perm_r == 0)), int(np.argmax(ref.perm_c == 0))
    cols = np.repeat(np.arange(s.n), np.diff(s.indptr))
    slot = int(np.flatnonzero((s.indices == i) & (cols == j))[0])
    col = np.flatnonzero(cols == j)
    data = first.copy()
    data[col] = 1.0
    data[slot] = 0.5 * REL
    assert ref.factor(data) is None
    data[slot] = 2.0 * REL
    assert ref.factor(data) is not None

    monkeypatch.setattr(sparse_lu, "_refactor_kernels", lambda system: lu_jit())
    calls = []
    superlu = sparse_lu.factorize_sparse
    monkeypatch.setattr(sparse_lu, "factorize_sparse",
                        lambda system, d: calls.append(1) or superlu(system, d))
    sparse_lu.factorize(s, first)
    sparse_lu.factorize(s, _jacobian(s, rng))
    assert len(calls) == 1  # the order of the first is kept for the second
    data[slot] = 0.5 * REL
    lu = sparse_lu.factorize(s, data)
    assert len(calls) == 2
    rhs = rng.standard_normal(s.n)
    np.testing.assert_allclose(lu.solve(rhs), superlu(s, data).solve(rhs), rtol=1e-12)


def test_compiled_path_gives_the_numpy_points_to_rounding(monkeypatch):
    """The compiled MOS load brings the kept order with it: the same accepted points and
    Newton iterations as the NumPy path (SuperLU at every iteration), voltages within 1e-9 V."""
    c = read_text(ring(STAGES).replace(".tran 10p 3n", ".tran 10p 1.5n"))
    calls = []
    superlu = sparse_lu.factorize_sparse
    monkeypatch.setattr(sparse_lu, "factorize_sparse",
                        lambda system, d: calls.append(1) or superlu(system, d))

    def run():
        return Simulator(c).tran(c.tran.tstep, c.tran.tstop, uic=c.tran.uic)
    monkeypatch.setattr(mos_kernels, "_KERNEL", False)
    ref = run()
    numpy_calls = len(calls)
    monkeypatch.setattr(mos_kernels, "_KERNEL", kernel())
    with accel.using(accel.Accel(jit=True)):  # the compiled path even under CNNPATH_JIT=0
        got = run()
    assert numpy_calls == ref.stats["factorizations"] > 100
    assert len(calls) - numpy_calls < got.stats["factorizations"] / 10  # mostly refactorised
    assert ref.stats["points"] == got.stats["points"]
    assert ref.stats["newton_iterations"] == got.stats["newton_iterations"]
    np.testing.assert_allclose(got.time, ref.time, rtol=1e-12)
    assert np.max(np.abs(got.states - ref.states)) < 1e-9


def test_a_refused_order_is_tried_again_later(monkeypatch):
    """When Refactor.of refuses an order, SuperLU factorises the next RETRY Jacobians and
    then keeping an order is tried again."""
    s = _system()
    rng = np.random.default_rng(9)
    monkeypatch.setattr(sparse_lu, "_refactor_kernels", lambda system: lu_jit())
    tries = []
    of = Refactor.of.__func__

    def refuse_first(cls, *args):
        tries.append(1)
        return None if len(tries) == 1 else of(cls, *args)
    monkeypatch.setattr(Refactor, "of", classmethod(refuse_first))
    for _ in range(sparse_lu.RETRY + 1):
        lu = sparse_lu.factorize(s, _jacobian(s, rng))
        assert not isinstance(lu, FixedLU)
    assert len(tries) == 1
    sparse_lu.factorize(s, _jacobian(s, rng))
    assert len(tries) == 2
    assert isinstance(sparse_lu.factorize(s, _jacobian(s, rng)), FixedLU)
