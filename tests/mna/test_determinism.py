"""Same inputs, same bytes: netlists, JSON and rawfiles from two separate processes.

Each process runs the same commands on the same inputs with a different PYTHONHASHSEED (so
set or dict ordering that leaks into an output shows up) and the same SOURCE_DATE_EPOCH
(which fixes the rawfile's Date line).
"""

import json
import os
import subprocess
import sys
import time

import pytest

MAP = "......\n.##...\n...#..\n......\n"
# (output file, argv with OUT for the output folder); run in this order (simulate reads compile's)
JOBS = [
    ("grid.cir", ["compile", "{map}", "--target", "0,0", "--tstop", "60n", "-o", "{out}/grid.cir"]),
    ("grid.raw", ["simulate", "{out}/grid.cir", "-o", "{out}/grid.raw", "-q"]),
    ("grid_ascii.raw", ["simulate", "{out}/grid.cir", "-o", "{out}/grid_ascii.raw", "--ascii", "-q"]),
    ("estimate.json", ["estimate", "--array", "80x80", "--json", "{out}/estimate.json"]),
    ("speed.json", ["speed", "--ib", "20u,21u", "--reference", "--json", "{out}/speed.json"]),
    ("solve.json", ["solve", "{map}", "--start", "3,5", "--target", "0,0", "--mode", "one-wave",
                    "--json", "{out}/solve.json", "-q"]),
]
RUNNER = """
import sys
from cnnpath.flows.cli import main
for argv in {jobs!r}:
    try:
        main.main(argv, prog_name="cnnpath", standalone_mode=False)
    except SystemExit as e:
        assert e.code in (0, None), (argv, e.code)
"""
EPOCH = "1700000000"
ELAPSED = {}  # output folder -> seconds its whole process took


def run_jobs(tmp_path, name, hashseed, epoch=EPOCH, jobs=JOBS):
    out = tmp_path / name
    out.mkdir()
    mapfile = tmp_path / "map.txt"
    mapfile.write_text(MAP)
    argvs = [[a.format(map=mapfile, out=out) for a in argv] for _, argv in jobs]
    env = {**os.environ, "PYTHONHASHSEED": str(hashseed), "SOURCE_DATE_EPOCH": epoch}
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-c", RUNNER.format(jobs=argvs)], capture_output=True,
                       text=True, timeout=300, env=env, cwd=tmp_path)
    ELAPSED[out] = time.perf_counter() - t0
    assert p.returncode == 0, p.stderr[-3000:]
    return out


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("determinism")
    return run_jobs(tmp, "a", 1), run_jobs(tmp, "b", 2)


@pytest.mark.parametrize("name", [j[0] for j in JOBS if j[0] != "solve.json"])
def test_byte_identical_across_processes(two_runs, name):
    a, b = two_runs
    assert (a / name).stat().st_size > 0
    assert (a / name).read_bytes() == (b / name).read_bytes()


def test_solve_json_identical_but_for_wall_time(two_runs):
    """solve's JSON reports its own wall time; everything else must match exactly."""
    docs = []
    for folder in two_runs:
        doc = json.loads((folder / "solve.json").read_text())
        assert 0 < doc.pop("wall_time") < ELAPSED[folder]  # its own time, inside the process
        docs.append(json.dumps(doc, sort_keys=True))
    assert docs[0] == docs[1]


def test_rawfile_date_follows_source_date_epoch(tmp_path, monkeypatch):
    from cnnpath.mna import RawWriter

    def write(epoch, name):
        monkeypatch.setenv("SOURCE_DATE_EPOCH", epoch)
        w = RawWriter(tmp_path / name, "t", ["time", "v(a)"], ["time", "voltage"])
        w.add_block([[0.0, 1.0], [1e-9, 2.0]])
        w.close()
        return (tmp_path / name).read_bytes().split(b"\n")

    la, lb = write("0", "a.raw"), write("86400", "b.raw")
    assert la[1] == b"Date: Thu Jan 01 00:00:00  1970" and lb[1].startswith(b"Date: Fri Jan 02")
    assert la[:1] + la[2:] == lb[:1] + lb[2:]  # only the Date line differs
