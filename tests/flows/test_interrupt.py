"""Ctrl-C (SIGINT) and SIGTERM to a running ``cnnpath``: it stops, cleans up, exits 130.

``simulate --partial`` keeps the points so far in a rawfile titled ``[PARTIAL: interrupted]``;
without it nothing is left (or the previous output stays). ``calibrate`` and ``solve`` leave
no output file.

Each child starts with the default disposition of both signals, whatever the test process
inherited (a shell runs background jobs with SIGINT ignored, and an ignored SIGINT would
otherwise pass to the child). The signal is sent once the child shows it is under way: its
temporary rawfile holds points, or its progress bar (on a pseudo-terminal) has moved. What is
asserted is behaviour: exit 130 from cnnpath's own handler (a process killed by the signal
reports -2 or -15), the message, the files left, and for ``simulate`` a run cut short.
"""

import os
import re
import pty
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from cnnpath.mna import read_raw
from cnnpath.netlist.compile_map import write_map_netlist
from cnnpath.netlist.maps import from_free

TSTOP = 50e-6
#: Guard against a hung child, not a measure of speed: far longer than any run here takes.
HANG = 300.0


def default_signals():
    """In the child before exec: SIGINT and SIGTERM back to their default actions."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def cnnpath(*args, cwd, stderr=subprocess.PIPE):
    exe = Path(sys.executable).with_name("cnnpath")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "cnnpath.flows.cli"]
    return subprocess.Popen(cmd + [str(a) for a in args], cwd=cwd, stdout=subprocess.PIPE,
                            stderr=stderr, text=True, preexec_fn=default_signals)


def wait_for_file(proc, predicate):
    """Poll the child's files until ``predicate()``; fail if the child ends first."""
    t0 = time.monotonic()
    while not predicate():
        assert proc.poll() is None, ("the run ended before it was interrupted", proc.communicate())
        assert time.monotonic() - t0 < HANG, "the run did not get going"
        time.sleep(0.02)


def wait_for_output(proc, fd, marker):
    """Read the child's terminal output from ``fd`` until it contains ``marker``; return it."""
    seen = b""
    t0 = time.monotonic()
    while marker not in seen:
        assert proc.poll() is None, ("the run ended before it was interrupted", seen)
        assert time.monotonic() - t0 < HANG, f"no {marker!r} in the output: {seen[-500:]!r}"
        if select.select([fd], [], [], 1.0)[0]:
            seen += os.read(fd, 4096)
    return seen


def drain(fd):
    """Everything left on the pseudo-terminal ``fd`` once the child is gone."""
    out = b""
    while select.select([fd], [], [], 0)[0]:
        try:
            chunk = os.read(fd, 4096)
        except OSError:  # EIO: the child side is closed
            break
        if not chunk:
            break
        out += chunk
    return out.decode(errors="replace")


def interrupt(proc, sig=signal.SIGINT):
    """Send ``sig`` to a running child; return (exit status, stderr or None)."""
    assert proc.poll() is None, proc.communicate()
    t0 = time.monotonic()
    proc.send_signal(sig)
    try:
        _, err = proc.communicate(timeout=HANG)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise AssertionError(f"still running {HANG:.0f} s after signal {sig}") from None
    print(f"  stopped {(time.monotonic() - t0) * 1000:.0f} ms after signal {sig}")
    return proc.returncode, err


def temporaries(folder):
    return [p.name for p in folder.iterdir() if p.name.endswith(".part")]


@pytest.fixture(scope="module")
def long_netlist(tmp_path_factory):
    """A 30x30 array whose 50 us transient takes far longer than the test waits."""
    path = tmp_path_factory.mktemp("interrupt") / "long.cir"
    with open(path, "w") as f:
        write_map_netlist(from_free(np.ones((30, 30), bool)), (0, 0), f, tstop=TSTOP)
    return path


def started_writing(folder):
    """True once a temporary rawfile holds points, not only its header (22 kB for 30x30)."""
    return any((folder / n).stat().st_size > 200_000 for n in temporaries(folder))


def test_children_start_with_default_signal_actions(tmp_path):
    """Even when this process ignores SIGINT, the child it starts does not."""
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        exe = [sys.executable, "-c",
               "import signal; print(signal.getsignal(signal.SIGINT) is signal.SIG_IGN)"]
        inherited = subprocess.run(exe, capture_output=True, text=True, check=True).stdout
        reset = subprocess.run(exe, capture_output=True, text=True, check=True,
                               preexec_fn=default_signals).stdout
    finally:
        signal.signal(signal.SIGINT, previous)
    assert inherited.strip() == "True"  # what the reset below is for
    assert reset.strip() == "False"  # Python installed its KeyboardInterrupt handler


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["sigint", "sigterm"])
def test_simulate_partial_keeps_the_points_so_far(tmp_path, long_netlist, sig):
    proc = cnnpath("simulate", long_netlist, "-o", "out.raw", "--partial", "-q", cwd=tmp_path)
    wait_for_file(proc, lambda: started_writing(tmp_path))
    rc, err = interrupt(proc, sig)
    assert rc == 130, (rc, err)
    names, data, header = read_raw(tmp_path / "out.raw")
    assert err == (f"cnnpath: partial result ({len(data)} points) written to out.raw\n"
                   "cnnpath: interrupted\n")
    assert header["Title"].endswith("[PARTIAL: interrupted]")
    assert names[0] == "time" and len(names) == 1 + 30 * 30  # time and every node
    assert len(data) >= 2 and np.all(np.diff(data[:, 0]) > 0)
    assert data[-1, 0] < 0.5 * TSTOP  # cut short by the signal, not run to the end
    assert int(header["No. Points"]) == len(data)
    assert temporaries(tmp_path) == []


def test_simulate_without_partial_leaves_the_previous_file(tmp_path, long_netlist):
    (tmp_path / "out.raw").write_bytes(b"previous")
    proc = cnnpath("simulate", long_netlist, "-o", "out.raw", "-q", cwd=tmp_path)
    wait_for_file(proc, lambda: started_writing(tmp_path))
    rc, err = interrupt(proc)
    assert rc == 130, (rc, err)
    assert err == "cnnpath: interrupted\n"
    assert (tmp_path / "out.raw").read_bytes() == b"previous"
    assert temporaries(tmp_path) == []


def run_on_terminal(tmp_path, marker, *args):
    """Start ``cnnpath *args`` with stderr on a pseudo-terminal (so its progress bar shows),
    wait for ``marker`` in it, interrupt it; return (exit status, the terminal's text)."""
    master, slave = pty.openpty()
    try:
        proc = cnnpath(*args, cwd=tmp_path, stderr=slave)
        os.close(slave)
        slave = None
        shown = wait_for_output(proc, master, marker)
        rc, _ = interrupt(proc)
        return rc, (shown.decode(errors="replace") + drain(master))
    finally:
        if slave is not None:
            os.close(slave)
        os.close(master)


def test_calibrate_stops_and_writes_nothing(tmp_path):
    rc, text = run_on_terminal(tmp_path, b"calibrating [", "calibrate", "-o", "params.json")
    assert rc == 130, (rc, text)
    assert text.rstrip().endswith("cnnpath: interrupted"), text[-300:]
    assert sorted(os.listdir(tmp_path)) == []


def test_solve_stops_and_writes_nothing(tmp_path):
    free = np.ones((24, 24), np.uint8) * 255
    free[4:20, 11] = 0
    Image.fromarray(free, "L").save(tmp_path / "map.png")
    rc, text = run_on_terminal(tmp_path, b"solve [", "solve", "map.png", "--start", "12,0",
                               "--target", "12,23", "--mode", "hardware", "--json", "s.json",
                               "--png", "s.png")
    assert rc == 130, (rc, text)
    assert text.rstrip().endswith("cnnpath: interrupted"), text[-300:]
    assert re.search(r"\b\d+ steps?\b", text)  # the progress bar had moved: iterations done
    assert sorted(os.listdir(tmp_path)) == ["map.png"]
