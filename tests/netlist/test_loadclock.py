"""``netlist.loadclock``: the CPU time of libraries loaded on first use, counted once."""

import subprocess
import sys
import textwrap
import threading
import time

import pytest

from cnnpath.netlist import loadclock


def spin(seconds):
    t = time.thread_time()
    while time.thread_time() - t < seconds:
        pass


def test_nested_counts_add_once_to_the_outermost_kind():
    before = loadclock.snapshot()
    with loadclock.counted("import"):
        spin(0.02)
        with loadclock.counted("jit"):
            spin(0.02)
    spent = loadclock.since(before)
    assert spent["jit"] == 0.0
    assert 0.04 <= spent["import"] < 1.0


def test_a_failed_import_still_counts():
    before = loadclock.snapshot()
    with pytest.raises(ImportError):
        with loadclock.counted("import"):
            spin(0.01)
            import cnnpath_no_such_module  # noqa: F401
    assert loadclock.since(before)["import"] >= 0.01


def test_threads_count_their_own_loads():
    """Two threads loading at once both count (each its own CPU), none is lost."""
    before = loadclock.snapshot()
    go = threading.Barrier(2)

    def load():
        with loadclock.counted("import"):
            go.wait()
            spin(0.02)

    threads = [threading.Thread(target=load) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert loadclock.since(before)["import"] >= 0.04


def test_numba_compiles_count_as_jit():
    pytest.importorskip("numba")
    nb = loadclock.numba()
    before = loadclock.snapshot()

    @nb.njit  # not cached: compiled at its first call, under numba's compiler lock
    def twice(x):
        return 2 * x

    t = time.thread_time()
    assert twice(3) == 6
    first = time.thread_time() - t
    spent = loadclock.since(before)
    assert spent["import"] == 0.0
    assert 0.5 * first <= spent["jit"] <= first
    before = loadclock.snapshot()
    assert twice(4) == 8  # compiled: no lock taken again
    assert loadclock.since(before)["jit"] == 0.0


# in a fresh process: nothing has imported numba or scipy.linalg there
NUMBA_WITHOUT_LINALG = textwrap.dedent("""
    import sys
    import numpy as np
    from cnnpath.netlist import loadclock

    nb = loadclock.numba()

    @nb.njit
    def twice(x):
        return 2.0 * x

    assert twice(1.5) == 3.0
    heavy = sorted(m for m in sys.modules if m.startswith("scipy.linalg"))
    assert not heavy, heavy
    assert loadclock.BLAS not in sys.modules  # only held there for numba's BLAS check

    import scipy.linalg
    import scipy.linalg.cython_blas
    assert scipy.linalg.cython_blas is sys.modules[loadclock.BLAS]

    @nb.njit
    def square(a):
        return np.dot(a, a)

    a = np.array([[1.0, 2.0], [3.0, 4.0]])
    assert np.array_equal(square(a), a @ a)  # numba's BLAS calls work afterwards
    print("ok")
""")


def test_numba_starts_without_scipy_linalg_and_it_imports_as_usual_after():
    """numba's first compile checks for BLAS by importing ``scipy.linalg.cython_blas``; the
    check passes without the rest of scipy.linalg, which imports in full when asked for."""
    pytest.importorskip("numba")
    out = subprocess.run([sys.executable, "-c", NUMBA_WITHOUT_LINALG], capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"
