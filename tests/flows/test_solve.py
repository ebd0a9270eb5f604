"""The path algorithm: BFS-optimal paths on literal maps, one-wave == hardware, moving
obstacles and targets, no path, bad input, the CLI's JSON and exit codes."""

import json

import networkx as nx
import numpy as np
import pytest
from click.testing import CliRunner

from cnnpath.flows.cli import main as cli
from cnnpath.flows.solve import solve, solve_one_wave
from cnnpath.netlist.errors import MapError
from cnnpath.netlist.maps import from_ascii

# literal maps with their (start, target); BFS (networkx) is the oracle for the length
MAPS = {
    "bar": ("""
........
........
..####..
.....#..
.....#..
..####..
........
........
""", (3, 3), (7, 7)),
    "u_turn": ("""
..........
.########.
.#......#.
.#.####.#.
.#.#..#.#.
.#.#..#.#.
.#....#...
.######.#.
..........
..........
""", (4, 4), (0, 0)),
    "corridors": ("""
............
.##########.
............
##########..
............
.##########.
............
..##########
............
............
............
............
""", (11, 0), (0, 0)),
    "pillars": ("""
................
................
..##..##..##..##
..##..##..##..##
................
................
##..##..##..##..
##..##..##..##..
................
................
..##..##..##..##
..##..##..##..##
................
................
##..##..##..##..
................
""", (15, 15), (0, 0)),
}


def load(name):
    text, start, target = MAPS[name]
    return from_ascii(text, source=name), start, target


def bfs_length(mapdata, start, target):
    free = mapdata.free
    g = nx.grid_2d_graph(*free.shape)
    g.remove_nodes_from([tuple(p) for p in np.argwhere(~free)])
    return nx.shortest_path_length(g, start, target)


def assert_valid(mapdata, path, start, target):
    assert path[0] == start and path[-1] == target
    for (r0, c0), (r1, c1) in zip(path, path[1:]):
        assert abs(r0 - r1) + abs(c0 - c1) == 1
        assert mapdata.free[r1, c1]


@pytest.mark.parametrize("name", sorted(MAPS))
def test_one_wave_paths_are_valid_and_bfs_optimal(name):
    m, start, target = load(name)
    res = solve([m], start, [target], mode="one-wave")
    assert res.reached and res.reason is None
    assert_valid(m, res.path, start, target)
    assert res.steps == bfs_length(m, start, target) == res.bfs_optimum
    hw = res.hardware_time
    assert hw["wave"] > 0 and hw["total"] == pytest.approx(sum(
        hw[p] for p in ("programming", "settling", "wave", "detection", "reset")))


@pytest.mark.parametrize("name", sorted(MAPS))
@pytest.mark.parametrize("reset", ["ideal", "physical"])
def test_hardware_mode_gives_exactly_the_one_wave_path(name, reset):
    m, start, target = load(name)
    one = solve([m], start, [target], mode="one-wave")
    hw = solve([m], start, [target], mode="hardware", reset=reset)
    assert hw.path == one.path
    assert hw.iterations == hw.steps
    waves_one = [it.wave for it in one.per_iteration]
    waves_hw = [it.wave for it in hw.per_iteration]
    if reset == "ideal":  # the same wave, stopped earlier; to rounding (warm-started sweeps)
        assert np.allclose(waves_hw, waves_one, rtol=1e-13, atol=0.0)
    else:
        assert np.allclose(waves_hw, waves_one, rtol=1e-6)
        assert all(it.settling > 0 and it.reset > 0 for it in hw.per_iteration)


def test_hardware_progress_weighs_the_long_first_waves():
    m, start, target = load("bar")
    seen = []
    res = solve([m], start, [target], mode="hardware", reset="ideal",
                progress=lambda done, total, k: seen.append((done, total, k)))
    steps = res.steps
    assert [k for _, _, k in seen] == list(range(1, steps + 1))
    assert all(0 < d <= t for d, t, _ in seen)
    assert seen[-1][0] == seen[-1][1]  # reached: all the work done
    # waves are O(P^2): the first of P iterations is more than 1/P of the work
    assert seen[0][0] / seen[0][1] > 1.5 / steps


def test_several_starts_from_one_wave_match_single_solves():
    m, _, target = load("pillars")
    starts = [(15, 15), (8, 3), (0, 15)]
    many = solve_one_wave(m, starts, target)
    for s, res in zip(starts, many):
        assert res.path == solve([m], s, [target], mode="one-wave").path


def test_one_wave_takes_the_axis_on_resistance():
    """A weaker coupling slows the wave (longer chip time); past propagation failure
    (148 kOhm at 21 uA in a chain, docs/cell-model.md) no wave leaves the target."""
    m, start, target = load("pillars")
    (base,) = solve_one_wave(m, [start], target)
    (weak,) = solve_one_wave(m, [start], target, ron=80e3)
    (cut,) = solve_one_wave(m, [start], target, ron=300e3)
    assert base.reached and weak.reached
    assert weak.hardware_time["total"] > 1.2 * base.hardware_time["total"]
    assert not cut.reached and cut.reason == "no path"


# a random map (20 % obstacles, generator seed 13): from 4,4 the walk must pass the obstacle
# at 8,4; the optimum (11 steps) goes east of it down column 5, past the corners at 9,6 and
# 11,6, the nominal front round them is slower than the one down column 3 (13 steps)
CORNERS = """\
....#..#....#...
.#........#..#..
...#..#.....#...
........#..#...#
...#.#.....#...#
................
.......#........
.........#......
....#..##.....#.
.#....#.###..#..
.#.....#.......#
......##..#.....
.........#......
#.#......#.#....
..#.............
......#.#....##.
"""


def test_the_corner_bias_makes_the_four_neighbour_walk_optimal_round_corners():
    m = from_ascii(CORNERS, source="corners")
    start, target = (4, 4), (14, 5)
    (plain,) = solve_one_wave(m, [start], target, corner_bias=0)
    assert plain.reached and plain.steps == 13 and plain.bfs_optimum == 11
    one = solve([m], start, [target], mode="one-wave")  # the default: 3 % a notch
    hard = solve([m], start, [target], mode="hardware")
    assert one.steps == 11 and hard.path == one.path
    assert one.path[4] == (7, 5)


def test_start_equal_to_target_is_reached_in_zero_steps():
    m, _, target = load("bar")
    for mode in ("hardware", "one-wave"):
        res = solve([m], target, [target], mode=mode)
        assert res.reached and res.steps == 0 and res.path == [target]
        assert res.hardware_time["total"] == 0.0


WALLED = from_ascii("""
....#...
....#...
....#...
....#...
....#...
....#...
""", source="walled")


@pytest.mark.parametrize("mode", ["hardware", "one-wave"])
def test_no_path_is_reported_after_one_iteration(mode):
    res = solve([WALLED], (0, 7), [(0, 0)], mode=mode, reset="ideal")
    assert not res.reached and res.reason == "no path"
    assert res.path == [(0, 7)] and res.iterations == 1
    assert res.bfs_optimum is None
    assert res.per_iteration[0].wave > 0 and res.per_iteration[0].winner is None


# moving obstacles: two routes around a central block; after the first step a gate closes
# the short (upper) route, so the robot must turn round and take the lower one.
ROUTES = """
..........
.########.
.########.
..........
"""
CLOSED = """
.....#....
.########.
.########.
..........
"""


def test_moving_obstacles_reprogram_changed_rows_and_redirect_the_path():
    open_map, closed = from_ascii(ROUTES, source="f0"), from_ascii(CLOSED, source="f1")
    start, target = (0, 3), (0, 9)
    static = solve([open_map], start, [target], mode="hardware", reset="ideal")
    assert static.steps == 6
    moving = solve([open_map, closed], start, [target], mode="hardware", reset="ideal")
    assert moving.reached
    rows = [it.rows_written for it in moving.per_iteration]
    assert rows[0] == 4 and rows[1] == 1 and set(rows[2:]) == {0}  # gate (0,5) is in row 0
    for k, p in enumerate(moving.path[2:], 2):
        assert closed.free[p]
    assert_valid(closed, moving.path[1:], moving.path[1], target)
    assert (3, 0) in moving.path  # went round the lower route
    assert moving.steps == 2 + bfs_length(closed, moving.path[2], target)


def test_moving_target_restarts_the_wave_from_the_latest_target():
    m = from_ascii("\n".join(["........"] * 4), source="open")
    targets = [(0, 7), (0, 7), (3, 7)]
    res = solve([m], (0, 0), targets, mode="hardware", reset="ideal")
    assert res.reached and res.path[-1] == (3, 7)
    assert [it.target for it in res.per_iteration[:3]] == targets
    assert all(it.target == (3, 7) for it in res.per_iteration[2:])
    assert res.path[:3] == [(0, 0), (0, 1), (0, 2)]  # the first two waves came from (0, 7)
    assert_valid(m, res.path, (0, 0), (3, 7))


def test_one_wave_mode_refuses_moving_inputs():
    m, start, target = load("bar")
    with pytest.raises(MapError, match="one-wave"):
        solve([m, m], start, [target], mode="one-wave")


# ----------------------------------------------------------------------------- CLI

def write_map(tmp_path, text, name="m.txt"):
    p = tmp_path / name
    p.write_text(text.strip() + "\n")
    return str(p)


def test_cli_json_png_and_exit_0(tmp_path):
    mp = write_map(tmp_path, MAPS["bar"][0])
    out, png = tmp_path / "r.json", tmp_path / "r.png"
    r = CliRunner().invoke(cli, ["solve", mp, "--start", "3,3", "--target", "7,7", "--json",
                                 str(out), "--png", str(png), "--mode", "one-wave"])
    assert r.exit_code == 0, r.output
    doc = json.loads(out.read_text())
    for key in ("reached", "path", "steps", "iterations", "hardware_time", "estimate_eq5",
                "bfs_optimum"):
        assert key in doc
    assert doc["reached"] and doc["path"][0] == [3, 3] and doc["path"][-1] == [7, 7]
    assert doc["steps"] == len(doc["path"]) - 1 == doc["bfs_optimum"]
    hw = doc["hardware_time"]
    assert len(hw["per_iteration"]) == doc["iterations"] and hw["total"] > 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "reached" in r.output


def test_cli_no_path_exits_1_and_still_writes_json(tmp_path):
    mp = write_map(tmp_path, "....#...\n" * 6)
    out = tmp_path / "r.json"
    r = CliRunner().invoke(cli, ["solve", mp, "--start", "0,7", "--target", "0,0", "--json",
                                 str(out), "--reset", "ideal", "-q"])
    assert r.exit_code == 1, r.output
    doc = json.loads(out.read_text())
    assert doc["reached"] is False and doc["iterations"] == 1 and doc["path"] == [[0, 7]]


def test_cli_moving_maps_and_targets(tmp_path):
    (tmp_path / "frames").mkdir()
    write_map(tmp_path, ROUTES, "frames/f0.txt")
    write_map(tmp_path, CLOSED, "frames/f1.txt")
    tf = tmp_path / "targets.txt"
    tf.write_text("# one target per iteration\n0,9\n\n0,9\n")
    r = CliRunner().invoke(cli, ["solve", str(tmp_path / "frames" / "f0.txt"), "--start",
                                 "0,3", "--maps", str(tmp_path / "frames" / "f*.txt"),
                                 "--targets", str(tf), "--reset", "ideal", "--json", "-"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.output)
    assert [3, 0] in doc["path"] and doc["path"][-1] == [0, 9]


@pytest.mark.parametrize("args, message", [
    (["--start", "9,0", "--target", "0,0"], "start 9,0 is outside the 4x10 array"),
    (["--start", "1,1", "--target", "0,0"], "start 1,1 is on an obstacle"),
    (["--start", "0,0", "--target", "2,3"], "target 2,3 is on an obstacle"),
    (["--start", "0,x", "--target", "0,0"], "malformed start '0,x'"),
    (["--start", "0,0", "--target", "1,2,3"], "malformed target"),
    (["--start", "0,0", "--target", "3,3", "--maps", "nothing-*.png"], "matches no file"),
    (["--start", "0,0"], "give --target"),
])
def test_cli_bad_input_one_line_exit_2_no_file(tmp_path, args, message):
    mp = write_map(tmp_path, ROUTES)
    out = tmp_path / "r.json"
    r = CliRunner().invoke(cli, ["solve", mp, *args, "--json", str(out)])
    assert r.exit_code == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0]
    assert not out.exists()


def test_cli_empty_map_is_bad_input(tmp_path):
    mp = tmp_path / "empty.txt"
    mp.write_text("\n\n")
    r = CliRunner().invoke(cli, ["solve", str(mp), "--start", "0,0", "--target", "0,0"])
    assert r.exit_code == 2 and "empty map" in r.stderr and len(r.stderr.splitlines()) == 1
