"""`cnnpath sweep`: specs, seeds, Dask runs (resume, killed worker, 1 vs 2 workers), reports."""

import csv
import io
import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from cnnpath.flows.cli import main as cli
from cnnpath.flows.solve import solve
from cnnpath.flows.sweep_db import COLUMNS, read_rows, read_runs
from cnnpath.flows.sweep_report import summarise, wilson
from cnnpath.flows.sweep_run import OVERHEADS, run_sweep
from cnnpath.flows.sweep_spec import SpecError, read_spec
from cnnpath.netlist.couplings import bfs_distances, free_regions
from cnnpath.netlist.maps import from_ascii, load_map
from literal_maps import ROOMLET

SPEC = """\
seed = 7
samples = 2
mode = "one-wave"

[[maps]]
path = "roomlet.txt"
pairs = [[8, 0, 0, 0], [4, 8, 0, 0]]

[[maps]]
path = "roomlet2.txt"
random = 2
min_distance = 6

[grid]
ib = [21e-6]
sigma_j = [0, 0.03]
sigma_g = [0, 0.05]
"""
CASES = (2 + 2) * 4 * 2  # pairs x grid points x samples
TIMES = ("wall_time", *OVERHEADS)


@pytest.fixture
def spec_dir(tmp_path):
    (tmp_path / "roomlet.txt").write_text(ROOMLET)
    (tmp_path / "roomlet2.txt").write_text(ROOMLET.replace("#", ".", 3))
    (tmp_path / "spec.toml").write_text(SPEC)
    return tmp_path


def table(path):
    """The results without the wall times (the case's and its overheads': the only columns
    that may differ between runs)."""
    return [{k: v for k, v in r.items() if k not in TIMES} for r in read_rows(path)]


# ------------------------------------------------------------------ the spec

def test_spec_expands_to_every_case_with_seeds_from_the_spec(spec_dir):
    spec = read_spec(spec_dir / "spec.toml", load_map)
    cases = spec.cases()
    assert len(cases) == CASES
    assert {c["ib"] for c in cases} == {21e-6} and {c["scan_period"] for c in cases} == {1e-9}
    again = read_spec(spec_dir / "spec.toml", load_map).cases()
    assert cases == again
    # chip k is one draw at every grid point; another sample or map is another chip
    seeds = {(c["map"], c["sample"]): c["seed"] for c in cases}
    assert all(c["seed"] == seeds[(c["map"], c["sample"])] for c in cases)
    assert len(set(seeds.values())) == 4


def test_random_pairs_lie_in_one_region_at_the_minimum_distance(spec_dir):
    spec = read_spec(spec_dir / "spec.toml", load_map)
    m = load_map(spec_dir / "roomlet2.txt")
    _, labels = free_regions(m.free)
    for sr, sc, tr, tc in spec.maps[1].pairs:
        assert labels[sr, sc] == labels[tr, tc] >= 0
        assert bfs_distances(m.free, (tr, tc))[sr, sc] >= 6


@pytest.mark.parametrize("edit,word", [
    ("samples = 2", "samples = 0"),
    ('mode = "one-wave"', 'mode = "fast"'),
    ("seed = 7", "seed = 7\ncolour = 3"),
    ("sigma_g = [0, 0.05]", "sigma_q = [0]"),
    ("sigma_g = [0, 0.05]", "sigma_g = [0, -0.05]"),
    ("sigma_g = [0, 0.05]", 'sigma_g = "big"'),
    ("min_distance = 6", "min_distance = 600"),
    ("pairs = [[8, 0, 0, 0], [4, 8, 0, 0]]", "pairs = [[0, 5, 0, 0]]"),
    ("pairs = [[8, 0, 0, 0], [4, 8, 0, 0]]", "pairs = [[8, 0]]"),
    ("random = 2", "random = 2\ncolour = 1"),
    ("samples = 2", "batch = 0\nsamples = 2"),
])
def test_bad_specs_are_one_line_naming_the_key_and_write_nothing(spec_dir, edit, word):
    bad = SPEC.replace(edit, word, 1) if edit != word else SPEC
    (spec_dir / "bad.toml").write_text(bad)
    key = word.split("=")[0].split("\n")[-1].strip()
    out = spec_dir / "r.sqlite"
    r = CliRunner().invoke(cli, ["sweep", "run", str(spec_dir / "bad.toml"), "-o", str(out)])
    assert r.exit_code == 2, r.output
    lines = r.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("cnnpath: error:")
    assert key in lines[0] or "pairs" in lines[0] or "min_distance" in lines[0], lines[0]
    assert not out.exists()


POINTS = """
[[points]]
mode = "hardware"
sigma_j = 0.03
samples = 1
maps = ["roomlet.txt"]
"""


def test_points_add_single_grid_points_in_their_own_mode(spec_dir):
    (spec_dir / "p.toml").write_text(SPEC + POINTS)
    spec = read_spec(spec_dir / "p.toml", load_map)
    extra = [c for c in spec.cases() if c["mode"] == "hardware"]
    assert len(spec.cases()) == CASES + 2  # one chip on each of roomlet's two pairs
    assert {(c["map"], c["sigma_j"], c["sigma_g"], c["ib"], c["sample"]) for c in extra} == {
        ("roomlet.txt", 0.03, 0.0, 21e-6, 0)}
    # the same chip as the grid's one-wave case of that point, solved in hardware mode
    twin = [c for c in spec.cases() if c["mode"] == "one-wave" and c["sigma_j"] == 0.03
            and c["sigma_g"] == 0 and c["map"] == "roomlet.txt" and c["sample"] == 0]
    assert [c["seed"] for c in extra] == [c["seed"] for c in twin]
    from cnnpath.flows.sweep_run import run_case

    row = run_case(extra[0], load_map(spec_dir / "roomlet.txt"))
    assert row["mode"] == "hardware" and row["error"] is None, row
    assert row["reached"] and row["outcome"] == "optimal"


@pytest.mark.parametrize("point,word", [
    ("sigma_j = 0.03", "sigma_j = [0.03]"),
    ('mode = "hardware"', 'mode = "fast"'),
    ('maps = ["roomlet.txt"]', 'maps = ["other.txt"]'),
    ('mode = "hardware"', 'mode = "one-wave"'),  # repeats a case of the grid
])
def test_bad_points_are_refused_naming_the_point(spec_dir, point, word):
    (spec_dir / "p.toml").write_text(SPEC + POINTS.replace(point, word))
    with pytest.raises(SpecError, match=r"points"):
        read_spec(spec_dir / "p.toml", load_map)


def test_a_results_file_of_another_spec_is_refused(spec_dir):
    from cnnpath.flows.sweep_db import ResultsDB

    ResultsDB(spec_dir / "r.sqlite", "another").close()
    with pytest.raises(SpecError, match="another spec"):
        run_sweep(read_spec(spec_dir / "spec.toml", load_map), spec_dir / "r.sqlite", load_map,
                  workers=1)


# ------------------------------------------------------------------ runs on Dask

@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """One uninterrupted 2-worker run of the spec: its table and folder."""
    d = tmp_path_factory.mktemp("sweep")
    (d / "roomlet.txt").write_text(ROOMLET)
    (d / "roomlet2.txt").write_text(ROOMLET.replace("#", ".", 3))
    (d / "spec.toml").write_text(SPEC)
    r = CliRunner().invoke(cli, ["sweep", "run", str(d / "spec.toml"), "-o", str(d / "r.sqlite"),
                                 "--workers", "2", "-q"])
    assert r.exit_code == 0, r.output
    return d, table(d / "r.sqlite")


def test_a_sweep_records_every_case_once_with_its_results(reference):
    d, rows = reference
    assert len(rows) == CASES
    assert all(r["version"] and r["mode"] == "one-wave" for r in rows)
    nominal = [r for r in rows if r["sigma_j"] == 0 and r["sigma_g"] == 0]
    assert all(r["reached"] and r["excess"] == r["steps"] - r["bfs_optimum"] for r in nominal)
    # the all-zero grid point: every sample is the nominal chip, so its rows agree
    for pair in {(r["map"], r["start_row"], r["start_col"]) for r in nominal}:
        same = [r for r in nominal if (r["map"], r["start_row"], r["start_col"]) == pair]
        assert len({(r["steps"], r["chip_time"]) for r in same}) == 1
    # and equal the nominal solve (solved beside its batch: its chip time within a scan
    # period per step, where a crossing falls the other side of a scan instant)
    r0 = next(r for r in nominal if r["map"] == "roomlet.txt" and r["start_row"] == 8)
    res = solve([from_ascii(ROOMLET)], (8, 0), [(0, 0)], mode="one-wave")
    assert (r0["steps"], r0["outcome"]) == (res.steps, res.outcome)
    assert abs(r0["chip_time"] - res.hardware_time["total"]) <= r0["steps"] * r0["scan_period"]
    # rerunning the same command resumes: nothing left, nothing duplicated
    r = CliRunner().invoke(cli, ["sweep", "run", str(d / "spec.toml"), "-o", str(d / "r.sqlite"),
                                 "--workers", "1"])
    assert r.exit_code == 0 and "0 cases run" in r.output
    assert table(d / "r.sqlite") == rows
    # one run recorded (the rerun ran nothing): its workers, cases and time inside them
    (run,) = read_runs(d / "r.sqlite")
    assert (run["workers"], run["cases"], run["interrupted"]) == (2, CASES, 0)
    busy = sum(r["wall_time"] for r in read_rows(d / "r.sqlite"))
    assert busy == pytest.approx(run["busy_time"]) and 0 < busy < 2 * run["wall_time"]


def test_one_worker_gives_the_table_of_two(reference, spec_dir):
    _, rows = reference
    run_sweep(read_spec(spec_dir / "spec.toml", load_map), spec_dir / "one.sqlite", load_map,
              workers=1, say=lambda s: None)
    assert table(spec_dir / "one.sqlite") == rows


def test_a_killed_worker_has_its_case_run_again(reference, spec_dir):
    from distributed import Client, LocalCluster

    _, rows = reference
    killed = []
    with LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1",
                      dashboard_address=None) as cluster, Client(cluster) as client:
        def progress(done, total):
            if not killed:  # cases are running on both workers now: kill one mid-case
                pid = next(iter(client.run(os.getpid).values()))
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)

        run_sweep(read_spec(spec_dir / "spec.toml", load_map), spec_dir / "k.sqlite", load_map,
                  client=client, progress=progress)
    assert killed
    assert table(spec_dir / "k.sqlite") == rows


def test_ctrl_c_keeps_finished_cases_and_a_rerun_completes_them(reference, spec_dir):
    _, rows = reference
    db = spec_dir / "i.sqlite"
    cmd = [sys.executable, "-c", "from cnnpath.flows.cli import main; main()",
           "sweep", "run", str(spec_dir / "spec.toml"), "-o", str(db), "--workers", "1", "-q"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 300
    while _count(db) == 0:  # the event: a first batch of results committed
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)  # (one worker: the other cases take seconds more)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, f"exit {proc.returncode}, not the interrupt's: {err}"
    kept = _count(db)
    assert 0 < kept < CASES
    (run,) = read_runs(db)
    assert (run["cases"], run["interrupted"]) == (kept, 1)
    before = read_rows(db)
    r = CliRunner().invoke(cli, ["sweep", "run", str(spec_dir / "spec.toml"), "-o", str(db),
                                 "--workers", "1", "-q"])
    assert r.exit_code == 0, r.output
    assert table(db) == rows
    # the rerun ran exactly the missing cases: the kept rows as they were, and says so
    after = read_rows(db)
    assert all(row in after for row in before), "a kept row was written again"
    first, second = read_runs(db)
    assert first == run
    assert (second["cases"], second["interrupted"]) == (CASES - kept, 0), (second, kept)


def _count(db):
    if not Path(db).exists():
        return 0
    try:
        with sqlite3.connect(db) as c:
            return c.execute("SELECT count(*) FROM cases").fetchone()[0]
    except sqlite3.OperationalError:  # the table is being created
        return 0


# ------------------------------------------------------------------ reports

def test_wilson_interval_contains_its_estimate_at_the_ends():
    for n in range(1, 200):
        for k in (0, n):
            lo, hi = wilson(k, n)
            assert lo <= k / n <= hi
    assert wilson(40, 40)[1] == 1.0 and wilson(0, 40)[0] == 0.0


def test_a_spurious_wave_that_reached_the_target_is_a_success_but_not_optimal():
    point = dict(ib=21e-6, sigma_j=0.1, sigma_v=0.0, sigma_g=0.0, sigma_ib=0.0,
                 scan_period=1e-9, mode="one-wave", chip_time=1e-6, error=None)
    rows = [dict(point, reached=1, excess=0, outcome="spurious-wave"),
            dict(point, reached=1, excess=0, outcome="optimal"),
            dict(point, reached=1, excess=0, outcome=None),  # a file from before outcomes
            dict(point, reached=0, excess=None, outcome="no-path")]
    (s,) = summarise(rows)
    assert (s["success"], s["optimal"]) == (0.75, 0.5)


def test_wilson_interval_matches_known_values():
    lo, hi = wilson(0, 10)
    assert lo == 0 and hi == pytest.approx(0.2775, abs=1e-4)
    lo, hi = wilson(5, 10)
    assert (lo, hi) == (pytest.approx(0.2366, abs=1e-4), pytest.approx(0.7634, abs=1e-4))


def test_report_writes_table_csv_json_and_png(reference, tmp_path):
    d, rows = reference
    out = {k: tmp_path / f"s.{k}" for k in ("csv", "json", "png")}
    r = CliRunner().invoke(cli, ["sweep", "report", str(d / "r.sqlite"), "--csv", str(out["csv"]),
                                 "--json", str(out["json"]), "--png", str(out["png"])])
    assert r.exit_code == 0, r.output
    # header, rule, one line per grid point; the outcome counts per grid point; the maps
    # (two), the one run and the five overheads, each a table
    assert r.stdout.count("\n") == 2 + 4 + 1 + 2 + 4 + 1 + 2 + 2 + 1 + 2 + 1 + 1 + 2 + 5
    assert "| 21 | 0 | 0 | 0 | 0 | 1 | one-wave | 8 | 8 |" in r.stdout  # 8 cases, 8 optimal
    assert "| roomlet.txt | 2 |" in r.stdout
    lines = r.stdout.splitlines()
    assert "| 2 | %d |" % CASES in lines[-9]
    # every overhead measured in every case (process start: the run's, over its cases)
    assert [ln.split(" | ")[1] for ln in lines[-5:]] == [str(CASES)] * 5, lines[-5:]
    assert r.stderr.splitlines() == [f"wrote {out['csv']}: the summary as CSV",
                                     f"wrote {out['json']}: the summary as JSON",
                                     f"wrote {out['png']}: the summary as a figure (PNG)"]
    parsed = list(csv.DictReader(io.StringIO(out["csv"].read_text())))
    summary = summarise(read_rows(d / "r.sqlite"))
    assert len(parsed) == len(summary) == 4
    assert [int(p["cases"]) for p in parsed] == [8, 8, 8, 8]
    assert json.loads(out["json"].read_text())[0]["cases"] == 8
    assert out["png"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    nominal = summary[0]
    assert (nominal["sigma_j"], nominal["sigma_g"], nominal["success"]) == (0, 0, 1.0)


def test_every_case_has_an_outcome_in_the_results(reference):
    from cnnpath.flows.outcomes import OUTCOMES

    _, rows = reference
    assert all(r["outcome"] in OUTCOMES for r in rows)
    assert all(r["outcome"] == ("optimal" if r["excess"] == 0 else "longer")
               for r in rows if r["reached"])
    nominal = [r for r in rows if r["sigma_j"] == 0 and r["sigma_g"] == 0]
    assert {r["outcome"] for r in nominal} == {"optimal"}


def test_a_results_file_without_outcomes_is_read_and_resumed(reference, tmp_path):
    """A file written before the outcome column: its rows read NULL, the report counts them
    as not recorded, and resuming it adds the column without losing a row."""
    d, rows = reference
    old = tmp_path / "old.sqlite"
    old.write_bytes((d / "r.sqlite").read_bytes())
    with sqlite3.connect(old) as c:
        c.execute("ALTER TABLE cases DROP COLUMN outcome")
    back = table(old)
    assert [r["outcome"] for r in back] == [None] * len(rows)
    assert [{**r, "outcome": None} for r in rows] == back
    r = CliRunner().invoke(cli, ["sweep", "report", str(old)])
    assert r.exit_code == 0, r.output
    assert "| cases | not recorded |" in r.stdout and "| 8 | 8 |" in r.stdout
    spec = read_spec(d / "spec.toml", load_map)
    assert run_sweep(spec, old, load_map) == (0, CASES)  # nothing pending: nothing run
    with sqlite3.connect(old) as c:
        assert "outcome" in {x[1] for x in c.execute("PRAGMA table_info(cases)")}
    assert table(old) == back


def test_results_file_explains_itself(reference):
    """Units of every column, the spec's text and the version, without the spec."""
    from cnnpath import __version__
    from cnnpath.flows.sweep_db import RUN_COLUMNS, read_meta

    d, _ = reference
    meta = read_meta(d / "r.sqlite")
    assert meta["spec_text"] == (d / "spec.toml").read_text() and meta["version"] == __version__
    assert meta["spec"] == read_spec(d / "spec.toml", load_map).digest
    with sqlite3.connect(d / "r.sqlite") as c:
        units = {(t, col): u for t, col, u in c.execute('SELECT "table", "column", unit FROM units')}
    assert {col for t, col in units if t == "cases"} == set(COLUMNS)
    assert {col for t, col in units if t == "runs"} == {n for n, _ in RUN_COLUMNS}
    assert units["cases", "ib"] == "A" and units["cases", "chip_time"] == "s"
    assert units["cases", "sigma_v"] == "V" and units["cases", "sigma_j"] == "1"


def test_report_of_a_missing_or_foreign_file_is_one_line(tmp_path):
    (tmp_path / "x.sqlite").write_text("not a database")
    for path in (tmp_path / "none.sqlite", tmp_path / "x.sqlite"):
        r = CliRunner().invoke(cli, ["sweep", "report", str(path)])
        assert r.exit_code == 2 and len(r.output.strip().splitlines()) == 1, r.output


def test_results_hold_plain_values_only(reference):
    d, _ = reference
    with sqlite3.connect(d / "r.sqlite") as c:
        types = {t for (t,) in c.execute(
            "SELECT DISTINCT typeof(" + ") FROM cases UNION SELECT DISTINCT typeof(".join(COLUMNS)
            + ") FROM cases")}
    assert types <= {"integer", "real", "text", "null"}


@pytest.mark.parametrize("name, cases", [("sweep.toml", 12), ("mismatch-study.toml", 910)])
def test_shipped_specs_read(name, cases):
    spec = read_spec(Path(__file__).resolve().parents[2] / "examples" / name, load_map)
    assert len(spec.cases()) == cases
