"""Fuzzing the readers: random and mutated netlists, mutated map files and rawfiles.

The netlist reader (and the flattener behind it) may only raise NetlistError, with a
``file:line:`` message; the map loader may only raise MapError naming the file, the
rawfile reader only CnnpathError. Small
example counts here; ``benchmarks/fuzz.py`` runs the same targets for minutes.
"""

import pytest
from fuzzing import (IMAGES, SOURCE, any_netlists, check_map, check_netlist, check_raw,
                     map_files, mutated_netlists, raw_files)
from hypothesis import HealthCheck, given, settings

from cnnpath.netlist.errors import MapError, NetlistError
from cnnpath.netlist.maps import load_map
from cnnpath.netlist.reader import read_text

FAST = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@FAST
@given(any_netlists())
def test_reader_raises_only_netlist_errors_with_a_line(text):
    check_netlist(text)


@FAST
@given(mutated_netlists())
def test_mutated_reference_netlists(text):
    check_netlist(text)


@FAST
@given(map_files())
def test_map_loader_raises_only_map_errors(case):
    check_map(*case)


@FAST
@given(raw_files())
def test_rawfile_reader_raises_only_project_errors(data):
    check_raw(data)


# Inputs that escaped (RecursionError) or were accepted as inf before the fixes.
FOUND = {
    "tran-overflow": "t\nr1 a 0 1k\n.tran 1n 1e999\n.end\n",
    "value-overflow": "t\nr1 a 0 1e400\n.end\n",
    "nested-parentheses": "t\n.param p=" + "(" * 2000 + "1" + ")" * 2000 + "\n.end\n",
    "long-sum": "t\nb1 a 0 i=" + "v(a)+" * 5000 + "1\n.end\n",
    "many-minus": "t\n.param p=" + "-" * 5000 + "1\n.end\n",
}


@pytest.mark.parametrize("name", list(FOUND))
def test_found_cases_are_clean_errors(name):
    with pytest.raises(NetlistError, match=rf"^{SOURCE}:\d+: "):
        read_text(FOUND[name], source=SOURCE)


def _bmp_claiming(width, height):
    """A valid 4x4 BMP whose header claims ``width`` x ``height`` pixels."""
    import struct

    b = bytearray(IMAGES[".bmp"])
    b[18:26] = struct.pack("<ii", width, height)
    return bytes(b)


@pytest.mark.parametrize("size", [(20000, 20000), (12000, 14000)], ids=["bomb", "warning"])
def test_image_header_claiming_a_huge_size_is_a_map_error(tmp_path, size, recwarn):
    """A mutated header once escaped as Pillow's DecompressionBombError (and warned on stderr)."""
    path = tmp_path / "huge.bmp"
    path.write_bytes(_bmp_claiming(*size))
    with pytest.raises(MapError, match=f"^{path}: "):
        load_map(path)
    assert not [w for w in recwarn if "decompression" in str(w.message).lower()]


def test_image_larger_than_the_memory_limit_is_refused_before_decoding(tmp_path, monkeypatch):
    monkeypatch.setenv("CNNPATH_MAX_MEMORY", "100meg")
    path = tmp_path / "big.bmp"
    path.write_bytes(_bmp_claiming(3000, 3000))
    with pytest.raises(MapError, match=r"3000x3000 image needs about 288 MB.*limit of 100 MB"):
        load_map(path)


NPY = IMAGES[".npy"]


@pytest.mark.parametrize("data", [
    NPY.replace(b"'shape': (2, 3)", b"'shape': (300000, 400000)"),  # was a MemoryError
    NPY.replace(b"(2, 3)", b"(2, 3"),  # was tokenize.TokenError
    NPY[:-8],
], ids=["huge-shape", "unclosed-header", "truncated"])
def test_mutated_npy_header_is_a_map_error(tmp_path, data):
    path = tmp_path / "m.npy"
    path.write_bytes(data)
    with pytest.raises(MapError, match=f"^{path}: cannot read .npy array"):
        load_map(path)


def test_npy_larger_than_the_memory_limit_is_refused_before_reading(tmp_path, monkeypatch):
    import numpy as np

    np.save(tmp_path / "m.npy", np.ones((400, 500)))
    monkeypatch.setenv("CNNPATH_MAX_MEMORY", "1meg")
    with pytest.raises(MapError, match=r"400x500 array needs about 6.4 MB.*limit of 1 MB"):
        load_map(tmp_path / "m.npy")


# found by the rawfile fuzzing: a broken "Variables:" line gave data with no names
@pytest.mark.parametrize("edit", [(b"\nVariables:", b"\n\x00ariables:"),
                                  (b"No. Points: 3", b"No. Points: -3"),
                                  (b"No. Variables: 3", b"No. Variables: 0")],
                         ids=["variables-line", "negative-points", "no-variables"])
def test_rawfile_header_and_data_must_agree(tmp_path, edit):
    from fuzzing import _raw_bytes

    from cnnpath.mna import read_raw
    from cnnpath.netlist.errors import CnnpathError

    path = tmp_path / "m.raw"
    path.write_bytes(_raw_bytes(False).replace(*edit))
    with pytest.raises(CnnpathError, match=f"^{path}: rawfile header"):
        read_raw(path)


def test_python2_npy_header_loads_without_a_warning(tmp_path):
    """The long fuzz run found numpy warning on stderr about a Python 2 header."""
    data = NPY.replace(b"'shape': (2, 3), }", b"'shape': (2L,3L),}")
    assert data != NPY
    check_map(".npy", data)
