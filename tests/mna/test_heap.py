"""The heap trimmer of long runs (``mna.heap``): when it trims, and that it can."""

import sys

import pytest

from cnnpath.mna import heap


def test_small_systems_are_never_trimmed():
    t = heap.Trimmer(heap.MIN_UNKNOWNS - 1, every=1)
    assert t.trim is None
    for _ in range(3):
        t.tick()
    assert t.count == 0


def test_big_systems_are_trimmed_every_few_points():
    calls = []
    t = heap.Trimmer(heap.MIN_UNKNOWNS, every=3)
    t.trim = calls.append  # the call the trimmer makes, recorded
    for _ in range(7):
        t.tick()
    assert calls == [0, 0]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's malloc_trim")
def test_glibc_trim_is_found_and_runs():
    fn = heap._malloc_trim()
    assert fn is not None
    assert fn(0) in (0, 1)


def test_the_mmap_threshold_is_fixed_for_a_big_build_and_raised_for_its_run(monkeypatch):
    calls = []
    monkeypatch.setattr(heap, "_FIXED", [])
    monkeypatch.setattr(heap, "_mallopt", lambda param, value: calls.append((param, value)) or 1)
    heap.heap_big_arrays()  # nothing fixed yet: the sliding threshold stays
    assert not heap.map_big_arrays(heap.MIN_ELEMENTS - 1) and calls == []
    assert heap.map_big_arrays(heap.MIN_ELEMENTS)
    heap.heap_big_arrays()
    assert calls == [(heap._M_MMAP_THRESHOLD, heap.MMAP_BYTES),
                     (heap._M_MMAP_THRESHOLD, heap.RUN_MMAP_BYTES),
                     (heap._M_TRIM_THRESHOLD, 2 * heap.RUN_MMAP_BYTES)]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_glibc_mallopt_is_found_and_takes_the_threshold():
    assert heap._mmap_threshold(heap.RUN_MMAP_BYTES)
