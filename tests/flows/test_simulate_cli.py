"""``cnnpath simulate`` end to end: rawfiles ngspice can load, stats JSON, bad input."""

import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from reference.regenerate import CASES

from cnnpath.flows.cli import main
from cnnpath.mna import Simulator, read_raw
from cnnpath.netlist.reader import read_file

RC = next(c for c in CASES if c.name == "rc_pulse_trap").netlist
STATS_KEYS = {"accepted", "rejected", "newton_iterations", "factorizations", "wall_time",
              "setup_time", "setup_cpu_time", "engine_cpu_time", "import_cpu_time",
              "jit_cpu_time", "process_cpu_time"}


def simulate(*args):
    """``cnnpath simulate ARGS`` in process, under the command group as a user runs it (a
    command invoked on its own keeps click's help option for its own context: ``--help``
    without the group's ``-h``, which the CLI reference would then print)."""
    return CliRunner().invoke(main, ["simulate"] + [str(a) for a in args])


def engine(netlist):
    c = read_file(netlist)
    sim = Simulator(c)
    tr = c.tran
    return sim, sim.tran(tr.tstep, tr.tstop, tstart=tr.tstart, tmax=tr.tmax, uic=tr.uic)


@pytest.mark.parametrize("ascii_", [False, True], ids=["binary", "ascii"])
def test_rawfile_holds_the_engine_waveforms(tmp_path, ascii_):
    out = tmp_path / "rc.raw"
    r = simulate(RC, "-o", out, "-q", *(["--ascii"] if ascii_ else []))
    assert r.exit_code == 0, r.output
    names, data, header = read_raw(out)
    assert names == ["time", "v(in)", "v(out)", "i(v1)"]
    assert header["Plotname"] == "Transient Analysis"
    assert (out.read_bytes().find(b"Values:" if ascii_ else b"Binary:")) > 0
    sim, res = engine(RC)
    assert int(header["No. Points"]) == len(res.time) == len(data)
    rtol = 1e-14 if ascii_ else 0.0  # %.15e keeps 16 digits, binary is exact
    np.testing.assert_allclose(data[:, 0], res.time, rtol=rtol, atol=0)
    np.testing.assert_allclose(data[:, 2], res.v("out"), rtol=rtol, atol=1e-15 if ascii_ else 0)
    np.testing.assert_allclose(data[:, 3], res.i("v1"), rtol=rtol, atol=1e-18 if ascii_ else 0)
    assert [p.name for p in tmp_path.iterdir()] == ["rc.raw"]  # no temporary left


@pytest.mark.ngspice
@pytest.mark.parametrize("ascii_", [False, True], ids=["binary", "ascii"])
def test_ngspice_loads_the_rawfile(tmp_path, ascii_, ngspice):
    out = tmp_path / "rc.raw"
    assert simulate(RC, "-o", out, "-q", *(["--ascii"] if ascii_ else [])).exit_code == 0
    _, data, _ = read_raw(out)
    deck = tmp_path / "load.cir"
    deck.write_text(f"load check\n.control\nload {out}\nprint v(out)[500] time[500]\n"
                    "print length(time)\n.endc\n.end\n")
    p = subprocess.run([ngspice, "-b", str(deck)], capture_output=True, text=True, timeout=60)
    text = p.stdout + p.stderr  # exit status is 1 here: no simulation was run
    assert "Loading raw data file" in text and "error" not in text.lower(), text[-2000:]

    def printed(name):
        m = re.search(rf"^{re.escape(name)} = (\S+)", text, re.M)
        assert m, f"{name} not printed by ngspice:\n{text[-2000:]}"
        return float(m.group(1))

    assert printed("length(time)") == len(data)
    assert printed("v(out)[500]") == pytest.approx(data[500, 2], rel=1e-6)
    assert printed("time[500]") == pytest.approx(data[500, 0], rel=1e-6)


def test_stats_json(tmp_path):
    out, st = tmp_path / "rc.raw", tmp_path / "stats.json"
    t0 = time.perf_counter()
    r = simulate(RC, "-o", out, "--stats", st, "-q")
    elapsed = time.perf_counter() - t0
    assert r.exit_code == 0, r.output
    stats = json.loads(st.read_text())
    assert STATS_KEYS <= set(stats)
    _, data, _ = read_raw(out)
    assert stats["accepted"] == len(data) - 1  # plus the t=0 operating point
    _, res = engine(RC)  # the same counters as the engine's own run of the netlist
    for key in ("accepted", "rejected", "newton_iterations", "factorizations"):
        assert stats[key] == res.stats[key], key
    assert stats["newton_iterations"] >= 2 * stats["accepted"]
    assert 0 < stats["wall_time"] <= elapsed  # the run's own time, inside the command's
    # reading, flattening and the MNA system come before the run, inside the same command
    assert 0 < stats["setup_time"] and stats["setup_time"] + stats["wall_time"] <= elapsed
    assert stats["setup_cpu_time"] > 0 and stats["engine_cpu_time"] > 0


def test_console_script_runs_the_whole_process(tmp_path):
    out = tmp_path / "rc.raw"
    exe = Path(sys.executable).with_name("cnnpath")
    cmd = [str(exe)] if exe.exists() else ["cnnpath"]
    p = subprocess.run(cmd + ["simulate", str(RC), "-o", str(out), "-q"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert read_raw(out)[1].shape[1] == 4


def test_stats_count_library_loading_apart(tmp_path):
    """A fresh process whose 150-unknown ladder needs SuperLU: loading SciPy's modules is
    ``import_cpu_time``, not ``engine_cpu_time``; the parts fit inside the process's CPU."""
    lines = ["ladder", "v1 n0 0 PULSE(0 1 1n 1n 1n 20n 50n)"]
    lines += [f"r{k} n{k} n{k + 1} 100\nc{k} n{k + 1} 0 1p" for k in range(150)]
    net = tmp_path / "ladder.cir"
    net.write_text("\n".join(lines + [".tran 1n 40n", ".end"]) + "\n")
    st = tmp_path / "stats.json"
    p = subprocess.run([sys.executable, "-m", "cnnpath", "simulate", str(net), "-o",
                        str(tmp_path / "l.raw"), "-q", "--stats", str(st)],
                       capture_output=True, text=True, timeout=120,
                       env=dict(os.environ, CNNPATH_JIT="0"))
    assert p.returncode == 0, p.stderr
    stats = json.loads(st.read_text())
    assert stats["import_cpu_time"] > 0 and stats["jit_cpu_time"] == 0
    parts = ("setup_cpu_time", "engine_cpu_time", "import_cpu_time")
    assert all(stats[k] > 0 for k in parts)
    assert sum(stats[k] for k in parts) <= stats["process_cpu_time"]


# ----------------------------------------------------------------------------- bad input

BAD = {  # netlist, the start of the one stderr line ({src}: the netlist's path)
    "malformed": ("bad number\nv1 a 0 1\nr1 a 0 abc\n.tran 1n 1u\n.end\n",
                  "cnnpath: error: {src}:3: malformed number 'abc'"),
    "no_tran": ("no analysis\nv1 a 0 1\nr1 a 0 1k\n.end\n",
                "cnnpath: error: {src}: no .tran analysis"),
    "unknown_letter": ("unknown\nv1 a 0 1\nq1 a b c qmod\n.tran 1n 1u\n.end\n",
                       "cnnpath: error: {src}:3: unknown element type 'q'"),
    "source_loop": ("loop\nv1 a 0 1\nv2 a 0 2\nr1 a 0 1k\n.tran 1n 1u\n.end\n",  # engine error
                    "cnnpath: error: no convergence in the DC operating point (gmin stepping, "
                    "source stepping and transient op failed); singular matrix: check node"),
}


@pytest.mark.parametrize("name", list(BAD))
def test_bad_netlist_exit_2_one_line_no_output(tmp_path, name):
    text, start = BAD[name]
    src = tmp_path / "in.cir"
    src.write_text(text)
    out = tmp_path / "out.raw"
    r = simulate(src, "-o", out, "--stats", tmp_path / "s.json", "-q")
    assert r.exit_code == 2
    assert r.stderr.count("\n") == 1, r.stderr
    assert "Traceback" not in r.output
    assert r.stderr.startswith(start.format(src=src)), r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.cir"]  # nothing left behind


def test_missing_file(tmp_path):
    out = tmp_path / "out.raw"
    r = simulate(tmp_path / "absent.cir", "-o", out, "-q")
    assert r.exit_code == 2
    assert r.stderr.count("\n") == 1 and "absent.cir" in r.stderr, r.stderr
    assert not any(tmp_path.iterdir())


def test_simulate_says_what_it_wrote(tmp_path):
    out, cross, stats = tmp_path / "rc.raw", tmp_path / "c.npy", tmp_path / "s.json"
    r = simulate(RC, "-o", out, "--crossings", cross, "--level", "0.5", "--stats", stats)
    assert r.exit_code == 0, r.output
    points = len(read_raw(out)[1])
    n = len(np.load(cross))
    lines = [line for line in r.stderr.splitlines() if line.startswith("wrote ")]
    assert lines == [f"wrote {out}: {points} points of {len(read_raw(out)[0])} vectors",
                     f"wrote {cross}: {n} crossing times, flat (node names in "
                     f"{tmp_path / 'c.names.txt'}); {int(np.isfinite(np.load(cross)).sum())} "
                     "crossed",
                     f"wrote {stats}: run statistics"]
    r = simulate(RC, "-o", out, "-q")
    assert r.exit_code == 0 and "wrote" not in r.stderr
