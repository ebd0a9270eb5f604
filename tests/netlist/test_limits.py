"""Resource limits: memory refused up front with the estimate and the limit; --max-steps and
--max-wall as clean errors; non-convergence naming time, node and step, partial output kept.
"""

import json
import re
import subprocess
import sys

import numpy as np
import pytest
from click.testing import CliRunner

from cnnpath.flows.cli import main
from cnnpath.mna import Simulator, read_raw
from cnnpath.netlist import compile_map as compile_map_module
from cnnpath.netlist import limits
from cnnpath.netlist.compile_map import compile_map, write_map_netlist
from cnnpath.netlist.errors import CnnpathError, SimulationError
from cnnpath.netlist.limits import ResourceLimitError, check_memory, map_bytes, memory_limit
from cnnpath.netlist.maps import from_free
from cnnpath.netlist.reader import read_text

RC = "rc\nv1 in 0 pulse(0 1 1n 1n 1n 5n 10n)\nr1 in out 1k\nc1 out 0 1p\n.tran 0.1n 20n\n.end\n"
# sqrt(v(a)) has an infinite slope at 0: the engine fails once v(a) ramps down to it (t ~ 5 ns)
LATE_FAILURE = ("late failure\nv1 in 0 pwl(0 1 10n -1)\nr1 in a 1k\nb1 a 0 i=1m*sqrt(v(a))\n"
                "c1 a 0 1p\n.ic v(a)=0.5 v(in)=1\n.tran 0.1n 10n uic\n.end\n")


def run(*argv):
    return CliRunner().invoke(main, [str(a) for a in argv], prog_name="cnnpath")


@pytest.fixture
def folder(tmp_path, monkeypatch):
    (tmp_path / "rc.cir").write_text(RC)
    (tmp_path / "late.cir").write_text(LATE_FAILURE)
    monkeypatch.chdir(tmp_path)
    return tmp_path


# ----------------------------------------------------------------------------- memory

def test_limit_from_environment_or_available_memory(monkeypatch):
    monkeypatch.setenv(limits.ENV, "2g")
    assert memory_limit() == 2_000_000_000
    monkeypatch.setenv(limits.ENV, "lots")
    with pytest.raises(CnnpathError, match="CNNPATH_MAX_MEMORY"):
        memory_limit()
    monkeypatch.delenv(limits.ENV)
    assert memory_limit() > 10_000_000  # this machine has more than 10 MB available


def test_refusal_names_estimate_and_limit():
    with pytest.raises(ResourceLimitError,
                       match=r"^the job needs about 3 GB of memory, more than the limit of "
                             r"500 MB \(available memory\)$"):
        check_memory(3e9, "the job", limit=500e6)
    check_memory(499e6, "the job", limit=500e6)


def test_map_too_large_is_refused_before_any_circuit_is_built(monkeypatch):
    monkeypatch.setenv(limits.ENV, "1g")
    big = from_free(np.ones((1000, 1000), bool))
    built, block = [], compile_map_module.Block
    monkeypatch.setattr(compile_map_module, "Block",
                        lambda *a, **k: built.append(a[0]) or block(*a, **k))
    with pytest.raises(ResourceLimitError, match=r"1000x1000 array circuit needs about 2.2 GB"):
        compile_map(big, (0, 0))
    assert built == []  # refused up front, not after building 5e6 elements' arrays
    compile_map(from_free(np.ones((2, 2), bool)), (0, 0))
    assert built == ["C", "I", "B", "R", "R"]  # what the count above would have seen


def test_simulator_refuses_a_circuit_beyond_the_limit(monkeypatch):
    c = compile_map(from_free(np.ones((10, 10), bool)), (0, 0))
    monkeypatch.setenv(limits.ENV, "100k")
    with pytest.raises(ResourceLimitError, match=r"compiling \d+ elements needs about"):
        Simulator(c)


def test_recording_too_many_points_is_refused_before_the_run(monkeypatch):
    sim = Simulator(read_text(RC))
    monkeypatch.setenv(limits.ENV, "1g")
    with pytest.raises(ResourceLimitError, match=r"recording at least 1000000000 points of 3 "
                                                 r"unknowns needs about 48 GB"):
        sim.tran(1e-15, 1e-6, tmax=1e-15)
    with pytest.raises(SimulationError, match="stopped after 10 time points"):  # not recorded:
        sim.tran(1e-15, 1e-6, tmax=1e-15, record=False, max_points=10)  # runs, until the guard


def test_cli_refusal_is_one_line_exit_2(folder, monkeypatch):
    (folder / "map.txt").write_text("\n".join(["." * 200] * 200) + "\n")
    monkeypatch.setenv(limits.ENV, "50meg")
    r = run("solve", "map.txt", "--start", "0,0", "--target", "199,199", "--mode", "one-wave")
    assert r.exit_code == 2 and r.stderr.count("\n") == 1, r.stderr
    assert "200x200 array circuit needs about 88 MB" in r.stderr
    assert "limit of 50 MB ($CNNPATH_MAX_MEMORY)" in r.stderr
    r = run("simulate", "rc.cir", "-o", "o.raw")  # 83 bytes of netlist: well within the limit
    assert r.exit_code == 0
    monkeypatch.setenv(limits.ENV, "5k")
    r = run("simulate", "rc.cir", "-o", "o.raw")
    assert r.exit_code == 2 and "netlist (83 bytes) needs about" in r.stderr


def test_estimate_tracks_the_measured_peak_memory(tmp_path):
    """Peak RSS of building and simulating a 100x100 array against map_bytes()."""
    # VmHWM (peak RSS) starts afresh at exec; ru_maxrss would carry pytest's own peak
    script = ("import re, numpy as np\n"
              "from cnnpath.netlist.maps import from_free\nfrom cnnpath.netlist.compile_map import compile_map\n"
              "from cnnpath.mna import Simulator\n"
              "def peak():\n"
              "    return int(re.search(r'VmHWM:\\s+(\\d+)', open('/proc/self/status').read())[1])\n"
              "r0 = peak()\n"
              "sim = Simulator(compile_map(from_free(np.ones((100, 100), bool)), (50, 50)))\n"
              "sim.tran(1e-9, 5e-9, tmax=1e-9, record=False)\n"
              "print((peak() - r0) * 1024)\n")
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 0, p.stderr
    measured, estimate = int(p.stdout), map_bytes((100, 100))
    assert 0.5 < estimate / measured < 2.0, (estimate, measured)


# ----------------------------------------------------------------------------- step and wall guards

def test_max_steps_is_a_clean_error_and_partial_keeps_the_points(folder):
    r = run("simulate", "rc.cir", "-o", "o.raw", "--max-steps", "5", "-q")
    assert r.exit_code == 2 and r.stderr.count("\n") == 1
    assert "stopped after 5 time points (--max-steps)" in r.stderr
    assert not (folder / "o.raw").exists()
    r = run("simulate", "rc.cir", "-o", "o.raw", "--max-steps", "5", "--partial", "-q")
    assert r.exit_code == 2 and "--max-steps" in r.stderr
    _, data, header = read_raw(folder / "o.raw")
    assert header["Title"] == "rc  [PARTIAL: failed]" and len(data) == 6  # t=0 and 5 steps


def test_max_wall_stops_a_long_run(folder):
    with open(folder / "long.cir", "w") as f:
        write_map_netlist(from_free(np.ones((30, 30), bool)), (0, 0), f, tstop=50e-6)
    r = run("simulate", "long.cir", "-o", "o.raw", "--max-wall", "500m", "--stats", "s.json", "-q")
    assert r.exit_code == 2 and r.stderr.count("\n") == 1, r.stderr
    assert "stopped after 0.5 s of wall time (--max-wall)" in r.stderr
    assert not (folder / "o.raw").exists() and not (folder / "s.json").exists()
    r = run("simulate", "long.cir", "-o", "o.raw", "--max-wall", "500m", "--partial", "-q")
    assert r.exit_code == 2 and "(--max-wall) at t=" in r.stderr, r.stderr
    stopped_at = float(re.search(r"at t=(\S+) s", r.stderr)[1])
    _, data, header = read_raw(folder / "o.raw")
    assert header["Title"].endswith("[PARTIAL: failed]")
    assert data[-1, 0] == pytest.approx(stopped_at, rel=1e-5)  # kept up to where it stopped
    assert stopped_at < 50e-6  # the guard, not the end of the run, stopped it


# ----------------------------------------------------------------------------- non-convergence

def test_non_convergence_names_time_node_and_step_and_keeps_the_waveform(folder):
    r = run("simulate", "late.cir", "-o", "o.raw", "--partial", "-q")
    assert r.exit_code == 2
    err = r.stderr.splitlines()[-1]
    assert err.startswith("cnnpath: error: timestep too small at t="), err
    assert "(step " in err and "trouble node a" in err
    t_fail = float(err.split("t=")[1].split()[0])
    assert 4e-9 < t_fail < 6e-9  # where v(a), ramping down, reaches sqrt's singular point
    _, data, header = read_raw(folder / "o.raw")
    assert header["Title"] == "late failure  [PARTIAL: failed]"
    assert data[-1, 0] == pytest.approx(t_fail, rel=1e-3)  # every point up to the failure
    assert len(data) > 10 and np.all(data[:, 2] > 0)  # v(a) stayed above the singular point


def test_stats_record_the_guarded_run(folder):
    r = run("simulate", "rc.cir", "-o", "o.raw", "--max-steps", "100000", "--stats", "s.json", "-q")
    assert r.exit_code == 0
    st = json.loads((folder / "s.json").read_text())
    assert 5 < st["accepted"] < 100000
