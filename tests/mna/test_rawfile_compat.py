"""cnnpath's rawfiles in other readers: spicelib tells their dialect without being told, and
ngspice 39 still loads them (its ``load`` runs ``Command:`` lines, ours is a comment there)."""

import re
import subprocess

import numpy as np
import pytest
import spicelib  # the test extra

from cnnpath import __version__
from cnnpath.mna import RawWriter, read_raw

NAMES = ["time", "v(n0_0)", "v(n0_1)", "i(vclamp)"]
TYPES = ["time", "voltage", "voltage", "current"]


def write(path, ascii_, partial=False, points=40):
    rng = np.random.default_rng(7)
    rows = rng.normal(size=(points, len(NAMES)))
    rows[:, 0] = np.cumsum(rng.random(points)) * 1e-9
    w = RawWriter(path, "compat check", NAMES, TYPES, ascii=ascii_)
    w.add_block(rows)
    w.close(partial=partial)
    return rows


@pytest.mark.parametrize("ascii_", [False, True], ids=["binary", "ascii"])
@pytest.mark.parametrize("partial", [False, "failed"], ids=["whole", "partial"])
def test_spicelib_reads_without_a_dialect(tmp_path, ascii_, partial):
    path = tmp_path / "c.raw"
    rows = write(path, ascii_, partial)
    _, _, header = read_raw(path)
    assert header["Command"] == f"* cnnpath {__version__}, ngspice rawfile format"
    raw = spicelib.RawRead(str(path))
    assert raw.dialect == "ngspice"
    assert raw.get_trace_names() == NAMES
    rtol = 1e-14 if ascii_ else 0.0  # ASCII keeps 16 digits
    for k, name in enumerate(NAMES):
        np.testing.assert_allclose(np.asarray(raw.get_trace(name).get_wave()), rows[:, k],
                                   rtol=rtol, atol=0)


@pytest.mark.ngspice
def test_ngspice_rawfile_needs_a_dialect_ours_does_not(tmp_path, ngspice):
    """The reason for the line: ngspice 39's own rawfile has no ``Command:``."""
    deck = tmp_path / "rc.cir"
    deck.write_text("rc\nv1 1 0 pulse(0 1 0 1n 1n 5n 20n)\nr1 1 2 1k\nc1 2 0 1p\n"
                    ".tran 0.1n 10n\n.end\n")
    theirs = tmp_path / "ng.raw"
    subprocess.run([ngspice, "-b", "-r", str(theirs), str(deck)], capture_output=True,
                   timeout=60, check=True)
    with pytest.raises(Exception, match="dialect"):
        spicelib.RawRead(str(theirs))
    assert spicelib.RawRead(str(theirs), dialect="ngspice").get_trace_names()[0] == "time"


def ngspice_load(ngspice, raw, exprs):
    """Load ``raw`` in an ngspice batch run and print ``exprs``: (values by expr, output)."""
    deck = raw.with_suffix(".cir")
    deck.write_text(f"load check\n.control\nload {raw}\n"
                    + "".join(f"print {e}\n" for e in exprs) + ".endc\n.end\n")
    p = subprocess.run([ngspice, "-b", str(deck)], capture_output=True, text=True, timeout=60)
    text = p.stdout + p.stderr  # exit status 1: no simulation was run
    found = dict(re.findall(r"^(\S+) = (\S+)$", text, re.M))
    return {e: float(found[e]) for e in exprs if e in found}, text


@pytest.mark.ngspice
@pytest.mark.parametrize("ascii_", [False, True], ids=["binary", "ascii"])
def test_ngspice_39_loads_it_silently(tmp_path, ascii_, ngspice):
    path = tmp_path / "c.raw"
    rows = write(path, ascii_)
    values, text = ngspice_load(ngspice, path, ["v(n0_1)[17]", "time[39]", "length(time)"])
    assert "Loading raw data file" in text, text[-2000:]
    # the Command: line runs as a comment: no error, no version note, no unknown command
    for word in ("error", "rawfile is version", "no such command", "ngspice rawfile format"):
        assert word not in text.lower(), text[-2000:]
    assert values == pytest.approx({"v(n0_1)[17]": rows[17, 2], "time[39]": rows[39, 0],
                                    "length(time)": len(rows)}, rel=1e-6), text[-2000:]
