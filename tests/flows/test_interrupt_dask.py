"""Ctrl-C to ``cnnpath sweep run`` and ``cnnpath bench run``: SIGINT to the whole process
group, as a terminal sends it, reaches the Dask worker processes too. The workers ignore it,
the parent closes the cluster and exits 130; the rows recorded before stay, the file reads,
no process of the group is left, and a rerun runs exactly the missing rows."""

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest
from literal_maps import ROOMLET as MAP

from cnnpath.flows.bench_db import read_instances
from cnnpath.flows.bench_maps import make_map, write_benchmark
from cnnpath.flows.sweep_db import read_rows, read_runs

pytest.importorskip("distributed")

#: Guard against a hung child, not a measure of speed.
HANG = 120.0
# hardware-mode cases of about a second each: the run is still going after the first rows
SPEC = """\
seed = 3
samples = 3
mode = "hardware"

[[maps]]
path = "m.txt"
pairs = [[4, 0, 0, 0], [0, 8, 4, 8]]

[grid]
ib = [21e-6]
"""
SWEEP_CASES = 6
BENCH_INSTANCES = 8


def default_signals():
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def command(*args):
    exe = Path(sys.executable).with_name("cnnpath")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "cnnpath.flows.cli"]
    return cmd + [str(a) for a in args]


def recorded(db, table):
    """Rows in ``table`` of the results file (0 while it does not exist yet)."""
    if not db.exists():
        return 0
    try:
        conn = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
        try:
            return conn.execute(f"SELECT count(*) FROM {table}").fetchone()[0]
        finally:
            conn.close()
    except sqlite3.OperationalError:  # the table is being created
        return 0


def group_alive(pgid):
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    return True


def interrupt_group(args, cwd, db, table):
    """Start ``cnnpath args`` in a session of its own, wait for its first recorded row, send
    SIGINT to its process group; return (exit status, stderr, rows at the signal)."""
    proc = subprocess.Popen(command(*args), cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=default_signals)
    t0 = time.monotonic()
    while recorded(db, table) < 1:
        assert proc.poll() is None, ("the run ended before it was interrupted",
                                     proc.communicate())
        assert time.monotonic() - t0 < HANG, "the run did not get going"
        time.sleep(0.05)
    before = recorded(db, table)
    os.killpg(proc.pid, signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=HANG)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        raise AssertionError(f"still running {HANG:.0f} s after SIGINT to its group") from None
    t1 = time.monotonic()
    while group_alive(proc.pid) and time.monotonic() - t1 < 10:
        time.sleep(0.05)
    assert not group_alive(proc.pid), "a worker process outlived the run"
    return proc.returncode, err, before


def check_interrupted(rc, err, before, after, total):
    assert rc == 130, (rc, err)
    assert err.endswith("cnnpath: interrupted\n"), err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err  # no worker died
    assert before <= after < total  # kept what was recorded, cut short


def test_sweep_run_interrupted_by_its_group_exits_130_and_resumes(tmp_path):
    (tmp_path / "m.txt").write_text(MAP)
    (tmp_path / "spec.toml").write_text(SPEC)
    db = tmp_path / "r.sqlite"
    rc, err, before = interrupt_group(("sweep", "run", "spec.toml", "-o", db.name,
                                       "--workers", "1", "-q"), tmp_path, db, "cases")
    kept = {tuple(r.values()) for r in read_rows(db)}
    check_interrupted(rc, err, before, len(kept), SWEEP_CASES)
    assert read_runs(db)[-1]["interrupted"] == 1
    done = subprocess.run(command("sweep", "run", "spec.toml", "-o", db.name, "--workers", "1"),
                          cwd=tmp_path, capture_output=True, text=True, timeout=HANG,
                          preexec_fn=default_signals)
    assert done.returncode == 0, done.stderr
    assert f"{SWEEP_CASES - len(kept)} case" in done.stderr
    rows = {tuple(r.values()) for r in read_rows(db)}
    assert len(rows) == SWEEP_CASES and kept <= rows  # resumed; the kept rows untouched
    assert read_runs(db)[-1]["interrupted"] == 0


def test_bench_run_interrupted_by_its_group_exits_130_and_resumes(tmp_path):
    scen = write_benchmark(tmp_path, "random-10x12.map", make_map("random", 10, 12, seed=1),
                           BENCH_INSTANCES, seed=2)[0]
    db = tmp_path / "b.sqlite"
    args = ("bench", "run", scen.name, "-o", db.name, "--workers", "1", "--mode", "hardware")
    rc, err, before = interrupt_group((*args, "-q"), tmp_path, db, "instances")
    kept = {tuple(r.values()) for r in read_instances(db)}
    check_interrupted(rc, err, before, len(kept), BENCH_INSTANCES)
    done = subprocess.run(command(*args), cwd=tmp_path, capture_output=True, text=True,
                          timeout=HANG, preexec_fn=default_signals)
    assert done.returncode == 0, done.stderr
    assert f"{BENCH_INSTANCES - len(kept)} instance" in done.stderr
    rows = {tuple(r.values()) for r in read_instances(db)}
    assert len(rows) == BENCH_INSTANCES and kept <= rows
