"""Ctrl-C (SIGINT) and SIGTERM to a running ``cnnpath``: stop within a second, exit 130.

``simulate --partial`` keeps the points so far in a rawfile titled ``[PARTIAL: interrupted]``;
without it nothing is left (or the previous output stays). ``calibrate`` and ``solve`` leave
no output file.
"""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from cnnpath.flows.cli import main
from cnnpath.mna import read_raw
from cnnpath.netlist.compile_map import write_map_netlist
from cnnpath.netlist.maps import from_free

STOP_WITHIN = 1.0  # seconds from the signal to the process's exit


def cnnpath(*args, cwd):
    exe = Path(sys.executable).with_name("cnnpath")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "cnnpath.flows.cli"]
    return subprocess.Popen(cmd + [str(a) for a in args], cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def wait_for(predicate, timeout=60.0):
    t0 = time.monotonic()
    while not predicate():
        assert time.monotonic() - t0 < timeout, "the run did not get going"
        time.sleep(0.05)


def interrupt(proc, sig=signal.SIGINT):
    """Send ``sig``; return (exit status, seconds to exit, stderr)."""
    assert proc.poll() is None, proc.communicate()
    t0 = time.monotonic()
    proc.send_signal(sig)
    try:
        _, err = proc.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise
    took = time.monotonic() - t0
    print(f"  stopped {took * 1000:.0f} ms after signal {sig}")
    return proc.returncode, took, err


def temporaries(folder):
    return [p.name for p in folder.iterdir() if p.name.endswith(".part")]


@pytest.fixture(scope="module")
def long_netlist(tmp_path_factory):
    """A 30x30 array whose 50 us transient takes far longer than the test waits."""
    path = tmp_path_factory.mktemp("interrupt") / "long.cir"
    with open(path, "w") as f:
        write_map_netlist(from_free(np.ones((30, 30), bool)), (0, 0), f, tstop=50e-6)
    return path


def started_writing(folder):
    """True once a temporary rawfile holds points, not only its header (22 kB for 30x30)."""
    return any((folder / n).stat().st_size > 200_000 for n in temporaries(folder))


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["sigint", "sigterm"])
def test_simulate_partial_keeps_the_points_so_far(tmp_path, long_netlist, sig):
    proc = cnnpath("simulate", long_netlist, "-o", "out.raw", "--partial", "-q", cwd=tmp_path)
    wait_for(lambda: started_writing(tmp_path))
    rc, took, err = interrupt(proc, sig)
    assert rc == 130 and took < STOP_WITHIN, (rc, took, err)
    assert "interrupted" in err
    names, data, header = read_raw(tmp_path / "out.raw")
    assert header["Title"].endswith("[PARTIAL: interrupted]")
    assert names[0] == "time" and len(names) == 1 + 30 * 30 + 0  # time and every node
    assert len(data) >= 2 and np.all(np.diff(data[:, 0]) > 0) and data[-1, 0] < 50e-6
    assert int(header["No. Points"]) == len(data)
    assert temporaries(tmp_path) == []


def test_simulate_without_partial_leaves_the_previous_file(tmp_path, long_netlist):
    (tmp_path / "out.raw").write_bytes(b"previous")
    proc = cnnpath("simulate", long_netlist, "-o", "out.raw", "-q", cwd=tmp_path)
    wait_for(lambda: started_writing(tmp_path))
    rc, took, err = interrupt(proc)
    assert rc == 130 and took < STOP_WITHIN, (rc, took, err)
    assert err == "cnnpath: interrupted\n"
    assert (tmp_path / "out.raw").read_bytes() == b"previous"
    assert temporaries(tmp_path) == []


def test_calibrate_stops_and_writes_nothing(tmp_path):
    proc = cnnpath("calibrate", "-o", "params.json", cwd=tmp_path)
    time.sleep(3.0)  # imports done, fitting under way
    rc, took, err = interrupt(proc)
    assert rc == 130 and took < STOP_WITHIN, (rc, took, err)
    assert sorted(os.listdir(tmp_path)) == []


@pytest.mark.skipif("solve" not in main.commands, reason="cnnpath solve is not registered")
def test_solve_stops_and_writes_nothing(tmp_path):
    free = np.ones((24, 24), np.uint8) * 255
    free[4:20, 11] = 0
    Image.fromarray(free, "L").save(tmp_path / "map.png")
    proc = cnnpath("solve", "map.png", "--start", "12,0", "--target", "12,23", "--mode",
                   "hardware", "--json", "s.json", "--png", "s.png", "-q", cwd=tmp_path)
    time.sleep(3.0)  # imports done, waves under way
    rc, took, err = interrupt(proc)
    assert rc == 130 and took < STOP_WITHIN, (rc, took, err)
    assert sorted(os.listdir(tmp_path)) == ["map.png"]
