"""`cnnpath bench`: scenario files, generated maps, runs on Dask (resume, --max-side), reports."""

import json
import sqlite3

import networkx as nx
import numpy as np
import pytest
from click.testing import CliRunner

from cnnpath.flows.bench_db import NAMES, read_instances, read_meta
from cnnpath.flows.bench_maps import (KINDS, make_map, make_scenario, maze_map, write_benchmark,
                                      write_map)
from cnnpath.flows.bench_report import by_size, crossing, crossing_line, summarise
from cnnpath.flows.bench_run import load_instances, options_digest, plan, run_instance, select
from cnnpath.flows.cli import main as cli
from cnnpath.flows.controller import DIAG_DELAY, DIAG_DELAY_4, TIE_WINDOW, TIE_WINDOW_8
from cnnpath.flows.outcomes import OUTCOMES, outcome
from cnnpath.flows.solve import grid_graph, optimum_8
from cnnpath.flows.sweep_db import read_runs
from cnnpath.netlist.compile_map import IB_8
from cnnpath.netlist.couplings import bfs_distances, free_regions
from cnnpath.netlist.doors import DOOR_GAIN_8
from cnnpath.netlist.maps import from_free, from_movingai
from cnnpath.netlist.scen import ScenError, format_scen, parse_scen

# the columns the results must hold (issue: one row per instance)
ISSUE_COLUMNS = ("scen", "map", "index", "bucket", "start_row", "start_col", "target_row",
                 "target_col", "optimal", "scen_optimal", "length", "steps", "excess",
                 "reached", "outcome", "chip_time", "planner_time", "wall_time", "error")

TINY = """type octile
height 5
width 7
map
.......
.@@@@..
.....@.
@@@@.@.
.......
"""


def write_set(d, sides=((8, 10),), count=3):
    """Generated maps (random and maze) with their scenario files in folder ``d``."""
    scens = []
    for h, w in sides:
        for kind in ("random", "maze"):
            name = f"{kind}-{h}x{w}.map"
            scens.append(write_benchmark(d, name, make_map(kind, h, w, seed=1), count, seed=2)[0])
    return scens


# ------------------------------------------------------------------ scenario files

def test_scenario_lines_read_x_as_column_and_y_as_row():
    text = ("version 1\n"
            "0\tmaps/dao/arena.map\t49\t49\t1\t11\t1\t12\t1.00000000\n"
            "3  my maps/arena two.map 49 49 2 3 40 30 45.32455532\n\n")
    a, b = parse_scen(text, "t.scen")
    assert (a.index, a.bucket, a.map, a.width, a.height) == (0, 0, "maps/dao/arena.map", 49, 49)
    assert (a.start, a.goal, a.optimal, a.line) == ((11, 1), (12, 1), 1.0, 2)
    assert (b.index, b.map, b.start, b.goal) == (1, "my maps/arena two.map", (3, 2), (30, 40))
    assert b.optimal == pytest.approx(45.32455532)


def test_written_scenarios_read_back_the_same():
    free = make_map("rooms", 19, 19, seed=3, room=4)
    insts = make_scenario(free, "rooms.map", 6, seed=4)
    assert parse_scen(format_scen(insts)) == [
        type(i)(**{**i.__dict__, "line": k + 2, "optimal": round(i.optimal, 8)})
        for k, i in enumerate(insts)]


@pytest.mark.parametrize("text, message", [
    ("", "empty scenario file"),
    ("version 2\n0\ta.map\t7\t5\t0\t0\t1\t0\t1\n", "expected 'version 1'"),
    ("0\ta.map\t7\t5\t0\t0\t1\t0\t1\n", "not a Moving AI scenario file"),
    ("version 1\n", "holds no instance"),
    ("version 1\n0\ta.map\t7\t5\t0\t0\t1\t0\n", ":2: an instance has 9 fields"),
    ("version 1\n0\ta.map\t7\tfive\t0\t0\t1\t0\t1\n", "height 'five' is not an integer"),
    ("version 1\n0\ta.map\t7\t5\t0\t0\t1\t0\tfar\n", "optimal length 'far' is not a number"),
    ("version 1\n0\ta.map\t7\t5\t7\t0\t1\t0\t1\n", "start x=7, y=0 lies outside the 7x5 map"),
    ("version 1\n0\ta.map\t7\t5\t0\t0\t1\t0\t-1\n", "not a non-negative number"),
])
def test_malformed_scenarios_name_the_line(text, message):
    with pytest.raises(ScenError, match=message):
        parse_scen(text, "t.scen")


@pytest.mark.parametrize("scen, message", [
    ("version 1\n0\tgone.map\t7\t5\t0\t0\t1\t0\t1\n", "map gone.map not found beside the scenario"),
    ("version 1\n0\ttiny.map\t5\t7\t0\t0\t1\t0\t1\n", "is 5x7 (width x height), it is 7x5"),
    ("version 1\n0\ttiny.map\t7\t5\t1\t1\t0\t0\t1\n", "start x=1, y=1 is an obstacle"),
    ("version one\n", "expected 'version 1'"),
])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path, scen, message):
    (tmp_path / "tiny.map").write_text(TINY)
    (tmp_path / "t.scen").write_text(scen)
    out = tmp_path / "r.sqlite"
    r = CliRunner().invoke(cli, ["bench", "run", str(tmp_path / "t.scen"), "-o", str(out),
                                 "--workers", "1"])
    assert r.exit_code == 2, r.output
    assert len(r.output.strip().splitlines()) == 1 and message in r.output, r.output
    assert not out.exists()


def test_every_and_instances_select_across_the_file():
    insts = list(range(10))
    assert select(insts) == insts
    assert select(insts, every=3) == [0, 3, 6, 9]
    assert select(insts, count=4) == [0, 2, 5, 7]
    assert select(insts, count=20) == insts
    r = CliRunner().invoke(cli, ["bench", "run", "x.scen", "-o", "r.sqlite", "--every", "2",
                                 "--instances", "3"])
    assert r.exit_code == 2 and "not both" in r.output


def test_maps_are_found_beside_the_scenario_or_in_maps_dir(tmp_path):
    (tmp_path / "maps").mkdir()
    (tmp_path / "maps" / "tiny.map").write_text(TINY)
    scen = tmp_path / "s" / "t.scen"
    scen.parent.mkdir()
    scen.write_text("version 1\n0\tsome/where/tiny.map\t7\t5\t0\t0\t6\t4\t10.0\n")
    with pytest.raises(ScenError, match="--maps-dir"):
        load_instances([scen])
    rows, maps = load_instances([scen], maps_dir=tmp_path / "maps")
    assert rows[0]["map"] == "some/where/tiny.map" and maps[(str(scen), rows[0]["map"])].shape \
        == (5, 7)


# ------------------------------------------------------------------ generated maps

@pytest.mark.parametrize("kind", KINDS)
def test_generated_maps_have_one_large_region_and_read_as_movingai(kind):
    free = make_map(kind, 33, 41, seed=5)
    assert free.shape == (33, 41)
    n, labels = free_regions(free)
    assert np.bincount(labels[labels >= 0]).max() > 0.5 * free.sum()
    np.testing.assert_array_equal(from_movingai(write_map(free), "g.map").free, free)


def test_a_maze_is_perfect():
    free = maze_map(21, 31, corridor=1, seed=2)
    g = grid_graph(free, 4)
    assert nx.is_connected(g) and g.number_of_edges() == g.number_of_nodes() - 1


def test_scenario_optima_are_octile_without_corner_cutting():
    free = make_map("random", 16, 16, seed=7, density=0.3)
    m = from_free(free)
    for inst in make_scenario(free, "r.map", 5, seed=1):
        assert inst.optimal == pytest.approx(optimum_8(m, inst.start, inst.goal))
        assert inst.bucket == int(inst.optimal // 4)
        assert plan(free, inst.start, inst.goal, 8)[0] == pytest.approx(inst.optimal)


# ------------------------------------------------------------------ one instance

def test_outcome_words():
    assert set(OUTCOMES) >= {"optimal", "longer", "no-path", "too-large", "timeout", "error"}
    assert outcome(True, None, 10.0, 10.0 + 1e-9) == "optimal"
    assert outcome(True, None, 12.0, 10.0) == "longer"
    assert outcome(False, "no path") == "no-path"
    assert outcome(False, "iteration limit") == "timeout"
    assert outcome(True, None, 9.0, 10.0) == "error"
    assert outcome(True, None, 10.0, 10.0, error="boom") == "error"


OPTIONS = dict(mode="one-wave", neighbours=4, ib=None, params=None, reset=None,
               timing=dict(t_row=1e-8, scan_period=1e-9, diag_delay=0.0), mismatch=None,
               diag_ron=None, gates={})


def instance_row(inst, scen="t.scen"):
    return dict(scen=scen, map=inst.map, index=inst.index, bucket=inst.bucket,
                start_row=inst.start[0], start_col=inst.start[1], target_row=inst.goal[0],
                target_col=inst.goal[1], height=inst.height, width=inst.width,
                scen_optimal=inst.optimal)


def test_hardware_mode_follows_one_wave_and_8_neighbours_use_the_scenario_optimum():
    free = from_movingai(TINY, "tiny.map").free
    inst = make_scenario(free, "tiny.map", 1, seed=3, min_optimal=6)[0]
    row = instance_row(inst)
    one = run_instance(row, free, OPTIONS)
    hard = run_instance(row, free, {**OPTIONS, "mode": "hardware"})
    assert one["path"] == hard["path"] and one["outcome"] == hard["outcome"] == "optimal"
    assert one["optimal"] == int(bfs_distances(free, inst.goal)[inst.start])
    assert one["scen_optimal"] == inst.optimal
    eight = run_instance(row, free, {**OPTIONS, "neighbours": 8})
    assert eight["optimal"] == inst.optimal and eight["outcome"] in ("optimal", "longer")
    assert eight["excess"] == pytest.approx(eight["length"] / inst.optimal - 1, abs=1e-6)
    # a scenario whose optimum this map does not give is flagged, not scored
    wrong = run_instance({**row, "scen_optimal": inst.optimal + 1}, free,
                         {**OPTIONS, "neighbours": 8})
    assert wrong["outcome"] == "error" and "not A*'s" in wrong["error"]


# ------------------------------------------------------------------ runs on Dask

@pytest.fixture(scope="module")
def bench(tmp_path_factory):
    """One run of a small generated set with one worker: its folder, scenario files, rows."""
    d = tmp_path_factory.mktemp("bench")
    scens = write_set(d, sides=((8, 10), (12, 14)), count=3)
    out = d / "r.sqlite"
    r = CliRunner().invoke(cli, ["bench", "run", *map(str, scens), "-o", str(out),
                                 "--workers", "1", "--max-side", "12", "-q"])
    assert r.exit_code == 0, r.output
    return d, scens, out, read_instances(out)


def test_a_run_records_every_instance_once_with_its_results(bench):
    d, scens, out, rows = bench
    assert set(ISSUE_COLUMNS) <= set(NAMES)
    assert len(rows) == 4 * 3 and len({(r["scen"], r["index"]) for r in rows}) == 12
    assert {r["outcome"] for r in rows} <= set(OUTCOMES)
    small = [r for r in rows if r["width"] == 10]
    assert len(small) == 6 and all(r["outcome"] != "too-large" for r in small)
    for r in small:
        free = read_free(d / r["map"])
        bfs = int(bfs_distances(free, (r["target_row"], r["target_col"]))[
            r["start_row"], r["start_col"]])
        assert r["optimal"] == bfs and r["scen_optimal"] >= 0
        assert r["reached"] and r["length"] == r["steps"]
        assert r["excess"] == pytest.approx(r["length"] / r["optimal"] - 1)
        assert r["outcome"] == ("optimal" if r["length"] == r["optimal"] else "longer")
        assert r["chip_time"] > 0 and r["planner_time"] > 0 and r["wall_time"] > 0
        path = json.loads(r["path"])
        assert path[0] == [r["start_row"], r["start_col"]]
        assert path[-1] == [r["target_row"], r["target_col"]]
    meta = read_meta(out)
    assert meta["planner"].startswith("networkx A*") and meta["options"]["neighbours"] == 4


def read_free(path):
    return from_movingai(path.read_text(), str(path)).free


def test_max_side_marks_larger_maps_too_large_without_running(bench):
    _, _, out, rows = bench
    big = [r for r in rows if r["width"] == 14]
    assert len(big) == 6
    assert all(r["outcome"] == "too-large" and r["chip_time"] is None and r["path"] is None
               for r in big)
    r = CliRunner().invoke(cli, ["bench", "report", str(out)])
    lines = [ln for ln in r.output.splitlines() if "too-large" in ln]
    assert r.exit_code == 0 and len(lines) == 2  # the outcome counts and the one line
    assert lines[1].startswith("too-large: 6 instances on 2 maps")


def test_a_second_run_adds_nothing(bench):
    d, scens, out, rows = bench
    r = CliRunner().invoke(cli, ["bench", "run", *map(str, scens), "-o", str(out),
                                 "--workers", "1", "--max-side", "12"])
    assert r.exit_code == 0 and "0 instances run, 12 selected, 6 too large" in r.output
    assert read_instances(out) == rows
    (run,) = read_runs(out, "bench")
    assert (run["cases"], run["interrupted"]) == (6, 0)
    # a larger --max-side runs what an earlier run left as too large, and only that
    again = d / "again.sqlite"
    again.write_bytes(out.read_bytes())
    r = CliRunner().invoke(cli, ["bench", "run", *map(str, scens), "-o", str(again),
                                 "--workers", "1"])
    assert r.exit_code == 0 and "6 instances run, 12 selected" in r.output, r.output
    rerun = read_instances(again)
    assert [r for r in rerun if r["width"] == 10] == [r for r in rows if r["width"] == 10]
    assert all(r["outcome"] in ("optimal", "longer") for r in rerun if r["width"] == 14)
    # other chip options are refused, not mixed in
    r = CliRunner().invoke(cli, ["bench", "run", *map(str, scens), "-o", str(out),
                                 "--workers", "1", "--ib", "20u"])
    assert r.exit_code == 2 and "other chip options" in r.output
    # 8 neighbours name their default bias in the options: a file run at another default
    # (the bias left unnamed) is refused in one line, not resumed at a different bias
    eight = d / "eight.sqlite"
    r = CliRunner().invoke(cli, ["bench", "run", str(scens[0]), "-o", str(eight), "--workers", "1",
                                 "--neighbours", "8", "--every", "3", "-q"])
    assert r.exit_code == 0, r.output
    assert read_meta(eight)["options"]["ib"] == IB_8
    con = sqlite3.connect(eight)
    con.execute("UPDATE meta SET value = ? WHERE key = 'spec'",
                (options_digest({**read_meta(eight)["options"], "ib": None}),))
    con.commit()
    con.close()
    r = CliRunner().invoke(cli, ["bench", "run", str(scens[0]), "-o", str(eight), "--workers", "1",
                                 "--neighbours", "8", "--every", "3", "-q"])
    assert r.exit_code == 2 and "other chip options" in r.output
    assert len(r.output.strip().splitlines()) == 1
    # they name their door gain and diagonal delay too; 4-neighbour runs keep recording the
    # diagonal delay of before (it does not act on them), so their earlier files resume
    opts = read_meta(eight)["options"]
    assert (opts["door_gain"], opts["timing"]["diag_delay"]) == (DOOR_GAIN_8, DIAG_DELAY)
    assert DIAG_DELAY != DIAG_DELAY_4
    assert read_meta(out)["options"]["timing"]["diag_delay"] == DIAG_DELAY_4
    assert "door_gain" not in read_meta(out)["options"]
    # and the tie window of their chip: 3 ns with 8 neighbours, the 6 ns of before with 4
    assert opts["timing"]["tie_window"] == TIE_WINDOW_8 != TIE_WINDOW
    assert read_meta(out)["options"]["timing"]["tie_window"] == TIE_WINDOW
    given = d / "given.sqlite"
    r = CliRunner().invoke(cli, ["bench", "run", str(scens[0]), "-o", str(given), "--workers",
                                 "1", "--every", "3", "-q", "--diag-delay", "1n"])
    assert r.exit_code == 0, r.output
    assert read_meta(given)["options"]["timing"]["diag_delay"] == 1e-9


def test_report_writes_table_csv_json_and_png(bench):
    d, _, out, rows = bench
    files = {k: d / f"rep.{k}" for k in ("csv", "json", "png")}
    r = CliRunner().invoke(cli, ["bench", "report", str(out), *(
        a for k, f in files.items() for a in (f"--{k}", str(f)))])
    assert r.exit_code == 0, r.output
    assert "| map | bucket |" in r.output and "planner: networkx A*" in r.output
    summary = summarise(rows)
    assert sum(s["instances"] for s in summary) == 6
    assert files["csv"].read_text().splitlines()[0].startswith("map,bucket,instances")
    doc = json.loads(files["json"].read_text())
    assert doc["outcomes"]["too-large"] == 6 and len(doc["groups"]) == len(summary)
    assert files["png"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert all(f"wrote {f}: " in r.output for f in files.values())  # says what it wrote
    r = CliRunner().invoke(cli, ["bench", "report", str(out), "--json", "-"])
    assert json.loads(r.output)["planner"] == doc["planner"]


def test_report_of_a_missing_or_foreign_file_is_one_line(tmp_path):
    (tmp_path / "x.sqlite").write_text("not a database")
    for path in (tmp_path / "none.sqlite", tmp_path / "x.sqlite"):
        r = CliRunner().invoke(cli, ["bench", "report", str(path)])
        assert r.exit_code == 2 and len(r.output.strip().splitlines()) == 1, r.output


def test_results_hold_plain_values_only(bench):
    _, _, out, _ = bench
    with sqlite3.connect(out) as c:
        types = {t for name in NAMES for (t,) in c.execute(
            f'SELECT DISTINCT typeof("{name}") FROM instances')}
    assert types <= {"integer", "real", "text", "null"}


def test_the_crossing_of_two_power_laws():
    sizes = [dict(side=n, chip_time_median=1e-6 * n, planner_time_median=1e-8 * n ** 2)
             for n in (10, 20, 40)]
    n, chip, soft = crossing(sizes)
    assert chip[1] == pytest.approx(1) and soft[1] == pytest.approx(2)
    assert n == pytest.approx(100)
    assert crossing_line(sizes).endswith("meet at N = 100 (outside the measured range)")
    near_parallel = [dict(s, planner_time_median=1e-8 * s["side"] ** 1.01) for s in sizes]
    assert "no crossing is predicted" in crossing_line(near_parallel)
    assert by_size([]) == [] and crossing([])[0] is None


def test_a_killed_worker_loses_no_instance(bench):
    import os
    import signal

    from distributed import Client, LocalCluster

    from cnnpath.flows.bench_run import run_bench

    d, scens, _, rows = bench
    killed = []
    with LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1",
                      dashboard_address=None) as cluster, Client(cluster) as client:
        def progress(done, total):
            if not killed:  # instances are running on both workers now: kill one mid-solve
                pid = next(iter(client.run(os.getpid).values()))
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)

        run_bench(scens, d / "k.sqlite", OPTIONS, max_side=12, client=client,
                  progress=progress, say=lambda s: None)
    assert killed

    def chip(rs):  # the measured wall times differ from run to run, nothing else
        return [{k: v for k, v in r.items() if k not in ("wall_time", "planner_time")}
                for r in rs]

    assert chip(read_instances(d / "k.sqlite")) == chip(rows)
