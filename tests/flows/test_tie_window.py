"""Near ties in the winner scan: ranked by move length plus distance left to the target.

Maps from flows/bench_maps.py (random, 16 x 16) on which the first-seen rule takes a longer
path than the optimum and the ranked window the optimum (networkx is the oracle); hardware
mode gives the one-wave path under the ranked window too."""

import math

import networkx as nx
import numpy as np
import pytest

from cnnpath.flows.bench_maps import make_map
from cnnpath.flows.controller import (TIE_WINDOW, TIE_WINDOW_8, Timing, default_tie_window,
                                      move_ranks, neighbours, pick_winner)
from cnnpath.flows.solve import grid_graph, solve
from cnnpath.netlist.errors import MapError
from cnnpath.netlist.maps import from_ascii, from_free

# random_map(16, 16, density=0.2, seed=1)
RANDOM20 = from_ascii("""
..#......#......
#...........#..#
....#..#........
#...#.##.....#..
......#....#....
.....#.#...#.#..
#..........#...#
...#..........#.
............#..#
.....#....#.#...
................
#.......#.......
..#...#.........
..#.....##..#.#.
#..####........#
#.#....#...#..#.
""", source="random20")

# random_map(16, 16, density=0.1, seed=2)
RANDOM10 = from_ascii("""
...#...#........
................
................
.#..............
#.#.............
#...#.#..#...#..
.#........#...#.
.....#..#.......
.....#.......#..
...........#....
................
........#..#....
..#.#...........
.......#........
.....#..#.#.....
................
""", source="random10")


def shortest(m, start, target, n):
    w = m.shape[1]
    return nx.shortest_path_length(grid_graph(m.free, n), start[0] * w + start[1],
                                   target[0] * w + target[1], weight="weight")


def test_ranks_are_move_length_plus_distance_left():
    cells, _ = neighbours((5, 5), (10, 10), 8)
    r = move_ranks((5, 5), cells, (2, 9), 8)  # 3 up, 4 right: E and NE keep the optimum
    best = 4 + 3 * (math.sqrt(2) - 1)  # the octile distance from (5, 5)
    np.testing.assert_allclose(r[[1, 4]], best)  # E, NE
    assert (np.delete(r, [1, 4]) > best + 0.5).all()
    np.testing.assert_array_equal(move_ranks((5, 5), cells[:4], (2, 9)), [7, 7, 9, 9])


def test_window_waits_and_takes_the_move_towards_the_target():
    cross = np.array([20.4e-9, np.nan, 17.6e-9, np.nan])  # N, E, S, W; S seen 2 ns earlier
    ranks = np.array([5.0, 7.0, 7.0, 7.0])  # the target is north
    assert pick_winner(cross, 1e-9) == (2, pytest.approx(18e-9))  # first seen wins
    assert pick_winner(cross, 1e-9, window=6e-9, ranks=ranks) == (0, pytest.approx(24e-9))
    # N is seen at 21 ns, after a 2 ns window
    assert pick_winner(cross, 1e-9, window=2e-9, ranks=ranks) == (2, pytest.approx(20e-9))
    # equal ranks: the earliest seen, then the scan order
    assert pick_winner(cross, 1e-9, window=6e-9, ranks=np.ones(4))[0] == 2
    assert pick_winner([18.6e-9, 18.2e-9], 1e-9, window=6e-9, ranks=[1.0, 1.0])[0] == 0


@pytest.mark.parametrize("m, start, target, n, old", [
    (RANDOM20, (7, 2), (5, 8), 4, 10.0),  # S crosses a scan period before N
    (RANDOM10, (1, 3), (1, 13), 8, 8 + 2 * math.sqrt(2)),  # a zigzag on a straight row
])
def test_near_ties_no_longer_lengthen_the_path(m, start, target, n, old):
    opt = shortest(m, start, target, n)
    ib = 21e-6  # the waves of docs/path-quality.md (at 22 uA, the 8-neighbour default, the
    # first seen is already optimal here)
    # without the 4-neighbour corner bias (netlist/corners.py): with it the first seen is
    # optimal here too
    first = solve(m, start, [target], mode="one-wave", neighbours=n, ib=ib,
                  timing=Timing(tie_window=0.0), corner_bias=0)
    assert first.reached and first.length == pytest.approx(old) and old > opt + 0.5
    res = solve(m, start, [target], mode="one-wave", neighbours=n, ib=ib, corner_bias=0)
    assert res.reached and res.length == pytest.approx(opt)
    window = TIE_WINDOW_8 if n == 8 else TIE_WINDOW
    assert window > 0
    # the wait is charged: the first iteration decides the window after the first detection
    a, b = first.per_iteration[0], res.per_iteration[0]
    assert b.wave + b.detection == pytest.approx(a.wave + a.detection + window)


def test_eight_neighbours_wait_a_shorter_window():
    assert TIE_WINDOW_8 < TIE_WINDOW
    assert default_tie_window(4) == Timing().for_neighbours(4).tie_window == TIE_WINDOW
    assert default_tie_window(8) == Timing().for_neighbours(8).tie_window == TIE_WINDOW_8
    assert Timing(tie_window=6e-9).for_neighbours(8).tie_window == 6e-9  # given: kept
    assert Timing(tie_window=0.0).for_neighbours(8).tie_window == 0.0


# random_map(24, 24, density=0.1, seed=1): from 7,18 the north-west neighbour is seen 5 ns
# before the west one, which the free-space rank prefers but the obstacle at 7,16 makes longer
RANDOM10_24 = from_free(make_map("random", 24, 24, seed=1, density=0.1), "random10-24")


@pytest.mark.parametrize("mode", ["one-wave", "hardware"])
def test_the_shorter_window_keeps_a_wall_from_deciding_a_near_tie(mode):
    start, target = (7, 18), (7, 9)
    opt = shortest(RANDOM10_24, start, target, 8)
    res = solve(RANDOM10_24, start, [target], mode=mode, reset="ideal", neighbours=8)
    assert res.reached and res.length == pytest.approx(opt)
    assert res.path[1] == (6, 17)
    wide = solve(RANDOM10_24, start, [target], mode="one-wave", neighbours=8,
                 timing=Timing(tie_window=TIE_WINDOW))
    assert wide.path[1] == (7, 17) and wide.length > opt + 0.5


# random_map(24, 24, density=0.2, seed=1), a tuning map of docs/path-quality.md: from 11,9
# (target 4,10, straight north) the north-east neighbour crosses 2.6 ns before the north one,
# at equal rank; seen 2 ns late it is still seen a scan period first and its way round the
# obstacles beyond is longer, seen 2.5 ns late both are seen in one scan and the axis wins
RANDOM20_24 = from_free(make_map("random", 24, 24, seed=1, density=0.2), "random20-24")


def test_the_diagonal_delay_lets_an_equal_axis_move_win_a_near_tie():
    start, target = (15, 8), (4, 10)
    opt = shortest(RANDOM20_24, start, target, 8)
    res = solve(RANDOM20_24, start, [target], mode="one-wave", neighbours=8)
    assert res.reached and res.length == pytest.approx(opt)
    assert res.path[4:6] == [(11, 9), (10, 9)]
    early = solve(RANDOM20_24, start, [target], mode="one-wave", neighbours=8,
                  timing=Timing(diag_delay=2e-9))
    assert early.path[4:6] == [(11, 9), (10, 10)] and early.length > opt + 0.5


def test_hardware_mode_gives_the_one_wave_path_with_the_window():
    one = solve(RANDOM20, (7, 2), [(5, 8)], mode="one-wave")
    hw = solve(RANDOM20, (7, 2), [(5, 8)], mode="hardware", reset="ideal")
    assert hw.path == one.path and hw.steps == shortest(RANDOM20, (7, 2), (5, 8), 4)
    np.testing.assert_allclose([it.wave + it.detection for it in hw.per_iteration],
                               [it.wave + it.detection for it in one.per_iteration], rtol=1e-9)


def test_negative_window_is_refused():
    with pytest.raises(MapError, match="tie window"):
        solve(RANDOM20, (7, 2), [(5, 8)], mode="one-wave", timing=Timing(tie_window=-1e-9))


def test_one_wave_refuses_a_decision_after_the_recorded_wave():
    from cnnpath.flows.solve import read_path
    from cnnpath.netlist.errors import SimulationError

    cross = np.array([[0.0, 10e-9, 20e-9]])  # a 1 x 3 strip, the wave from 0,0
    path, _, reached = read_path(cross, (0, 2), (0, 0), 1e-9, tie_window=6e-9, t_end=30e-9)
    assert reached and path == [(0, 2), (0, 1), (0, 0)]
    with pytest.raises(SimulationError, match="after the recorded wave stopped"):
        read_path(cross, (0, 2), (0, 0), 1e-9, tie_window=6e-9, t_end=12e-9)


def test_the_api_takes_the_window_as_the_cli_does():
    import inspect

    import cnnpath
    from cnnpath.flows.controller import TIE_WINDOW

    assert inspect.signature(cnnpath.solve).parameters["tie_window"].default is None
    free = np.ones((5, 5), bool)
    a = cnnpath.solve(free, (4, 0), (0, 4), tie_window=0.0)
    b = cnnpath.solve(free, (4, 0), (0, 4))
    assert a.hardware_time["total"] < b.hardware_time["total"]  # each iteration waits
    assert TIE_WINDOW > 0
