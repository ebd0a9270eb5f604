"""``netlist.loadclock``: the CPU time of libraries loaded on first use, counted once."""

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
