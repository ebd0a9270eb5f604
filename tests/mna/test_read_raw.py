"""cnnpath.read_raw: cnnpath's and ngspice's rawfiles (binary and ASCII), partial runs."""

import shutil
import subprocess

import numpy as np
import pytest
from click.testing import CliRunner

import cnnpath
from cnnpath.flows.cli import main

RC = ("rc\nv1 in 0 pulse(0 1 1n 1n 1n 5n 10n)\nr1 in out 1k\nc1 out 0 1p\n"
      ".tran 0.1n 20n\n.end\n")


def simulate(tmp_path, name, *args):
    (tmp_path / "rc.cir").write_text(RC)
    out = tmp_path / name
    r = CliRunner().invoke(main, ["simulate", str(tmp_path / "rc.cir"), "-o", str(out), "-q",
                                  *args])
    return r, out


@pytest.mark.parametrize("form", [[], ["--ascii"]], ids=["binary", "ascii"])
def test_cnnpath_rawfile(tmp_path, form):
    r, out = simulate(tmp_path, "rc.raw", *form)
    assert r.exit_code == 0, r.output
    raw = cnnpath.read_raw(out)
    assert isinstance(raw, cnnpath.RawData)
    assert raw.names == ["time", "v(in)", "v(out)", "i(v1)"]
    assert raw.types == ["time", "voltage", "voltage", "current"]
    assert raw.complete and raw.partial is None and not raw.truncated
    assert raw.title == "rc" and raw.plotname == "Transient Analysis"
    assert raw.time[-1] == pytest.approx(20e-9) and np.all(np.diff(raw.time) > 0)
    assert raw["out"] is not None and np.array_equal(raw["v(out)"], raw["V(OUT)"])
    assert np.array_equal(raw.vectors["i(v1)"], raw.data[:, 3])
    assert "v(in)" in raw and "in" in raw and "v(nope)" not in raw
    assert 0.5 < raw["v(out)"].max() < 1.0  # the RC charges towards 1 V in 5 ns pulses
    with pytest.raises(KeyError, match="no vector 'v\\(nope\\)'"):
        raw["v(nope)"]
    same = cnnpath.simulate(tmp_path / "rc.cir")
    assert np.allclose(same.voltages["out"], raw["v(out)"], rtol=0, atol=1e-12)


def test_partial_and_truncated_runs_are_flagged(tmp_path):
    r, out = simulate(tmp_path, "cut.raw", "--max-steps", "10", "--partial")
    assert r.exit_code == 2
    raw = cnnpath.read_raw(out)
    assert raw.partial and not raw.complete and raw.title == "rc"
    assert len(raw.time) == 11 and raw.partial == "failed"  # t = 0 and 10 steps
    r, full = simulate(tmp_path, "full.raw")
    whole = full.read_bytes()
    cut = tmp_path / "cut2.raw"
    cut.write_bytes(whole[:len(whole) - 8 * 4 * 3])  # the last three points lost
    raw = cnnpath.read_raw(cut)
    assert raw.truncated and raw.partial is None and not raw.complete
    assert len(raw.time) == raw.announced - 3
    assert "truncated" in repr(raw)


def test_not_a_rawfile_is_one_line(tmp_path):
    (tmp_path / "x.raw").write_text("hello\n")
    with pytest.raises(cnnpath.CnnpathError, match="not an ngspice rawfile"):
        cnnpath.read_raw(tmp_path / "x.raw")
    with pytest.raises(cnnpath.CnnpathError, match="cannot read rawfile"):
        cnnpath.read_raw(tmp_path / "absent.raw")
    with pytest.raises(cnnpath.CnnpathError, match="give a path"):
        cnnpath.read_raw(3)


@pytest.mark.ngspice
@pytest.mark.skipif(shutil.which("ngspice") is None, reason="needs ngspice")
@pytest.mark.parametrize("filetype", ["binary", "ascii"])
def test_ngspice_rawfile(tmp_path, filetype):
    deck = RC.replace(".tran 0.1n 20n\n.end\n",
                      f".control\nset filetype={filetype}\ntran 0.1n 20n\n"
                      f"write {tmp_path / 'ng.raw'}\n.endc\n.end\n")
    (tmp_path / "ng.cir").write_text(deck)
    subprocess.run(["ngspice", "-b", str(tmp_path / "ng.cir")], capture_output=True,
                   timeout=60)
    raw = cnnpath.read_raw(tmp_path / "ng.raw")
    assert raw.complete and raw.names[0] == "time"
    assert {"v(in)", "v(out)", "i(v1)"} <= {n.lower() for n in raw.names}
    mine = cnnpath.simulate(RC)
    ours = np.interp(raw.time, mine.time, mine.voltages["out"])
    assert np.max(np.abs(ours - raw["out"])) < 5e-3  # the same circuit, the same waveform
