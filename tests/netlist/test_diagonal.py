"""Eight neighbours: diagonal pass gates without corner cutting, the 8-way scan, its results."""

import io
import json
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from cnnpath.flows.cli import main as cli
from cnnpath.flows.controller import Chip, Timing, neighbours, pick_winner, scan_delays
from cnnpath.flows.solve import optimum_8, path_length, solve
from cnnpath.netlist.compile_map import compile_map, write_map_netlist
from cnnpath.netlist.couplings import (DIAG_RON, K_OPEN, R_ON, diagonal_edges,
                                       mirror_conductance, with_mirror)
from cnnpath.netlist.errors import MapError
from cnnpath.netlist.flatten import flatten
from cnnpath.netlist.maps import from_ascii, from_free, from_intensity
from cnnpath.netlist.mismatch import Mismatch
from cnnpath.netlist.reader import read_text

OPEN = DIAG_RON + K_OPEN
# (0,1) and (1,0) touch at a corner; (2,3) is a lone obstacle; rows 4-5, cols 0-1 a 2x2 block
CORNERS = from_ascii(".#....\n#.....\n...#..\n......\n##....\n##....\n", source="corners")


def text(mapdata, target, **kw):
    buf = io.StringIO()
    write_map_netlist(mapdata, target, buf, **kw)
    return buf.getvalue()


def gates(c, prefix):
    return {e.name: (e.nodes, e.value) for e in c.expanded().elements
            if e.kind == "R" and e.name.startswith(prefix)}


# ------------------------------------------------------------------ the gates

def test_diagonal_gates_join_the_corners_of_each_block():
    c = compile_map(from_free(np.ones((2, 3), bool)), (0, 0), neighbours=8)
    assert gates(c, "rd") == {"rd0_0": (("n0_0", "n1_1"), DIAG_RON),
                              "rd0_1": (("n0_1", "n1_2"), DIAG_RON)}
    assert gates(c, "ra") == {"ra0_0": (("n0_1", "n1_0"), DIAG_RON),
                              "ra0_1": (("n0_2", "n1_1"), DIAG_RON)}


def test_no_corner_cutting_and_no_grazing():
    c = compile_map(CORNERS, (3, 3), neighbours=8)
    r = {n: v for n, (_, v) in {**gates(c, "rd"), **gates(c, "ra")}.items()}
    assert len(r) == 2 * 5 * 5  # every gate present: re-programming changes values only
    # squeezing between (0,1) and (1,0), both ends free: open
    assert r["rd0_0"] == OPEN and r["ra0_0"] == OPEN
    # grazing the lone obstacle (2,3): all four blocks around it open, both diagonals
    for rc in ("1_2", "1_3", "2_2", "2_3"):
        assert r["rd" + rc] == r["ra" + rc] == OPEN, rc
    # inside the all-obstacle block the gates are on (as axis gates between obstacles)
    assert r["rd4_0"] == r["ra4_0"] == DIAG_RON
    assert r["rd3_0"] == OPEN and r["ra4_1"] == OPEN  # its border
    assert r["rd0_3"] == r["ra3_4"] == DIAG_RON  # open space
    # the chip's on gates between free cells are exactly the graph's diagonal moves
    i, j = diagonal_edges(CORNERS.free)
    w = CORNERS.shape[1]
    moves = {(int(a), int(b)) for a, b in zip(i, j)}
    on = set()
    for name, ((na, nb), v) in {**gates(c, "rd"), **gates(c, "ra")}.items():
        a, b = (int(x) * w + int(y) for x, y in (n[1:].split("_") for n in (na, nb)))
        if v == DIAG_RON and CORNERS.free.flat[a]:
            on.add((min(a, b), max(a, b)))
    assert on == moves


def test_axis_gates_along_a_wall_take_the_mirror_of_the_lost_diagonals():
    m = from_ascii("....\n....\n##..\n....\n")
    c = compile_map(m, (0, 3), neighbours=8)
    r = {n: v for n, (_, v) in gates(c, "r").items()}
    par = lambda *g: 1 / sum(g)  # noqa: E731
    gd, g0 = 1 / DIAG_RON, 1 / R_ON
    assert r["rh1_0"] == pytest.approx(par(g0, gd))  # wall below it
    assert r["rh3_0"] == pytest.approx(par(g0, 2 * gd))  # wall above, array edge below
    assert r["rh0_1"] == pytest.approx(par(g0, gd))  # the array's edge above
    assert r["rh1_1"] == R_ON  # one blocked cell beyond it: a corner, not a wall
    assert r["rh1_2"] == R_ON and r["rv1_2"] == R_ON  # open space
    assert r["rv0_0"] == pytest.approx(par(g0, gd))  # the edge on its left
    assert r["rh2_1"] == R_ON + K_OPEN and r["rv1_0"] == R_ON + K_OPEN  # open: unchanged
    assert r["rh2_0"] == R_ON  # between obstacles: unchanged
    c4 = compile_map(m, (0, 3))
    assert {n: v for n, (_, v) in gates(c4, "r").items()}["rh1_0"] == R_ON


def test_wall_correction_takes_grey_levels_and_the_diagonals_draws():
    # row 2 a wall, the array's edge above row 0; row 1 steps in grey by 0.3 at (1,1)-(1,2)
    a = np.array([[1.0] * 4, [1.0, 0.9, 0.6, 0.6], [0.0] * 4, [1.0] * 4])
    m, k = from_intensity(a), 1e6

    def axis(**kw):
        return {n: v for n, (_, v) in gates(compile_map(m, (0, 0), neighbours=8, k=k,
                                                        **kw), "r").items()}

    par = lambda *g: 1 / sum(g)  # noqa: E731
    image = lambda s, grey: 1 / (DIAG_RON / s + k * grey)  # noqa: E731
    r = axis()
    # the mirrored block (p, q, q, p) spreads |I_p - I_q|: the image has the axis gate's grey
    # term, so a grey step along a wall stays a step (1/R_on,d alone would bridge it)
    assert r["rh1_1"] == pytest.approx(par(1 / (R_ON + 0.3 * k), image(1.0, 0.3)))
    assert r["rh1_2"] == pytest.approx(par(1 / R_ON, 1 / DIAG_RON))  # 0.6 beside 0.6
    mm = Mismatch(sigma_g=0.1, seed=7)
    r = axis(mismatch=mm)
    gh = mm.draw(m.shape).gh_scale
    sd, sa = mm.draw_diagonal(m.shape)
    # the wall took block (1, 1)'s two diagonals: the mean of their images
    assert r["rh1_1"] == pytest.approx(par(1 / (R_ON / gh[1, 1] + 0.3 * k),
                                           (image(sd[1, 1], 0.3) + image(sa[1, 1], 0.3)) / 2))
    assert sd[1, 1] != sa[1, 1]
    # the array's edge: no gate was drawn beyond it, so the nominal image
    assert r["rh0_1"] == pytest.approx(par(gh[0, 1] / R_ON, 1 / DIAG_RON))


def test_grey_diagonal_gate_takes_the_spread_of_its_block():
    a = np.array([[1.0, 0.8], [0.9, 1.0]])
    c = compile_map(from_intensity(a), (0, 0), neighbours=8, diag_ron=90e3, k=1e6)
    assert gates(c, "rd")["rd0_0"][1] == pytest.approx(90e3 + 1e6 * 0.2)
    assert gates(c, "ra")["ra0_0"][1] == pytest.approx(90e3 + 1e6 * 0.2)


def test_four_neighbours_unchanged():
    names = set(gates(compile_map(CORNERS, (3, 3)), "r"))
    assert names and all(n[1] in "hv" for n in names)
    assert text(CORNERS, (3, 3)) == text(CORNERS, (3, 3), neighbours=4, diag_ron=1e3)
    assert "rd0_0" not in text(CORNERS, (3, 3))


@pytest.mark.parametrize("kw", [{}, {"k": 1e6, "diag_ron": 70e3},
                                {"mismatch": Mismatch(sigma_g=0.05, sigma_j=0.01, seed=4)}])
def test_streamed_netlist_is_the_in_memory_circuit(kw):
    m = CORNERS if "k" not in kw else from_intensity(
        np.random.default_rng(2).uniform(0.6, 1.0, (4, 5)))
    mine = compile_map(m, (3, 3) if m is CORNERS else (0, 0), neighbours=8, **kw)
    back = flatten(read_text(text(m, (3, 3) if m is CORNERS else (0, 0), neighbours=8, **kw)))
    assert back == mine.expanded()


def test_mismatched_diagonals_have_their_own_draws():
    m = Mismatch(sigma_g=0.1, seed=5)
    c4 = compile_map(CORNERS, (3, 3), mismatch=m)
    c8 = compile_map(CORNERS, (3, 3), mismatch=m, neighbours=8)
    gh, gv = mirror_conductance(CORNERS.free, DIAG_RON, CORNERS.intensity, K_OPEN,
                                m.draw_diagonal(CORNERS.shape))
    g = {**{f"rh{r}_{c}": gh[r, c] for r, c in np.ndindex(gh.shape)},
         **{f"rv{r}_{c}": gv[r, c] for r, c in np.ndindex(gv.shape)}}
    a4 = {n: v for n, (_, v) in gates(c4, "r").items()}
    a8 = {n: v for n, (_, v) in gates(c8, "r").items() if n[1] in "hv"}
    assert a8 == {n: float(with_mirror(np.array(v), g[n])) for n, v in a4.items()}  # same draws
    d = [v for n, (_, v) in gates(c8, "r").items() if n[1] in "da" and v < K_OPEN]
    assert len(set(d)) == len(d) and all(v != DIAG_RON for v in d)


# ------------------------------------------------------------------ ngspice

@pytest.mark.ngspice
def test_ngspice_agrees_on_8_neighbour_crossing_times(tmp_path, ngspice):
    from cnnpath.mna import Simulator, read_raw

    m = CORNERS
    c = compile_map(m, (5, 5), neighbours=8, tstop=600e-9)
    (tmp_path / "r.cir").write_text(text(m, (5, 5), neighbours=8, tstop=600e-9))
    p = subprocess.run([ngspice, "-b", "-r", "r.raw", "r.cir"], cwd=tmp_path,
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    names, data, _ = read_raw(tmp_path / "r.raw")
    sim = Simulator(c)
    res = sim.tran(c.tran.tstep, c.tran.tstop, crossing_level=1.2, record=False)
    t = data[:, 0]
    compared = 0
    for j, name in enumerate(names[1:], 1):
        node = name[2:-1]
        if not node.startswith("n"):
            continue
        mine = res.crossings[sim.node_index(node)]
        hit = np.flatnonzero(data[:, j] >= 1.2)
        if not hit.size:
            assert np.isnan(mine), node
            continue
        k, v = hit[0], data[:, j]
        t_ng = t[k - 1] + (1.2 - v[k - 1]) * (t[k] - t[k - 1]) / (v[k] - v[k - 1])
        assert abs(t_ng - mine) <= max(0.5e-9, 3e-3 * t_ng), node
        compared += 1
    assert compared == int(m.free.sum()) - 1  # (0,0): walled in at a corner, never switches
    assert np.isnan(res.crossings[sim.node_index("n0_0")])


# ------------------------------------------------------------------ the controller and solve

def test_scan_order_axis_first_then_diagonals():
    assert neighbours((2, 2), (5, 5), 8) == (
        [(1, 2), (2, 3), (3, 2), (2, 1), (1, 3), (3, 3), (3, 1), (1, 1)], list(range(8)))
    assert neighbours((0, 0), (5, 5), 8) == ([(0, 1), (1, 0), (1, 1)], [1, 2, 5])
    assert neighbours((2, 2), (5, 5)) == ([(1, 2), (2, 3), (3, 2), (2, 1)], [0, 1, 2, 3])
    # a tie within one scan instant: the axis neighbour wins over the diagonal
    assert pick_winner(np.array([np.inf, 10.8e-9, np.inf, np.inf, 10.1e-9]), 1e-9)[0] == 1


def test_a_diagonal_wins_only_when_it_crosses_diag_delay_earlier():
    _, pos = neighbours((2, 2), (5, 5), 8)
    delay = scan_delays(pos, 3e-9)
    assert delay.tolist() == [0.0] * 4 + [3e-9] * 4
    cross = np.full(8, np.inf)
    cross[0], cross[4] = 20.5e-9, 18.5e-9  # N, and NE 2 ns earlier
    assert pick_winner(cross, 1e-9, delay)[0] == 0
    cross[4] = 16.5e-9  # NE 4 ns earlier
    assert pick_winner(cross, 1e-9, delay) == (4, 20e-9)  # seen 3 ns late
    assert scan_delays([0, 1, 2, 3], 3e-9) is None  # 4 neighbours: never delayed


def test_four_neighbour_solve_ignores_the_diagonal_settings():
    m = from_free(np.ones((6, 7), bool))
    a = solve(m, (5, 6), [(0, 0)], mode="one-wave")
    b = solve(m, (5, 6), [(0, 0)], mode="one-wave", diag_ron=1e3,
              timing=Timing(diag_delay=7e-9))
    assert a.path == b.path and a.to_json()["hardware_time"] == b.to_json()["hardware_time"]


def test_no_diagonal_move_across_a_blocked_corner():
    free = from_ascii(".#.\n...\n#..\n").free
    cells, pos = neighbours((1, 1), free.shape, 8, free)
    # N (0,1) is an obstacle: masked; NE needs (0,1): blocked; SW needs (2,0): blocked
    # itself; NW needs (0,1): blocked
    assert cells == [(1, 2), (2, 1), (1, 0), (2, 2)] and pos == [1, 2, 3, 5]


def test_path_length_and_optimum_8():
    assert path_length([(0, 0), (1, 1), (1, 2)]) == pytest.approx(1 + math.sqrt(2))
    m = from_free(np.ones((6, 9), bool))
    assert optimum_8(m, (5, 0), (0, 8)) == pytest.approx(5 * math.sqrt(2) + 3)  # octile
    assert optimum_8(CORNERS, (0, 0), (0, 0)) == 0.0
    assert optimum_8(from_ascii(".#.\n#..\n"), (0, 0), (1, 1)) is None  # (0,0) walled in
    assert optimum_8(from_ascii("..\n#.\n"), (0, 0), (1, 1)) == 2.0  # no grazing (1,0)


ROOMY = from_ascii("""\
............
............
....##......
....##......
............
........#...
............
..#.........
............
......##....
............
............
""", source="roomy")


@pytest.fixture(scope="module")
def one_wave_8():
    return solve(ROOMY, (11, 11), [(0, 0)], mode="one-wave", neighbours=8)


def test_eight_neighbour_path_takes_the_diagonals(one_wave_8):
    res = one_wave_8
    assert res.reached and res.path[0] == (11, 11) and res.path[-1] == (0, 0)
    assert res.bfs_optimum == 22
    assert res.optimum_8 == pytest.approx(optimum_8(ROOMY, (11, 11), (0, 0)))
    assert res.length <= 1.08 * res.optimum_8 < res.bfs_optimum
    steps = np.abs(np.diff(np.array(res.path), axis=0))
    assert (steps.max(axis=1) == 1).all()  # king moves only
    for (r0, c0), (r1, c1) in zip(res.path, res.path[1:]):
        assert ROOMY.free[r1, c1] and ROOMY.free[r0, c1] and ROOMY.free[r1, c0]  # no cutting
    doc = res.to_json()
    assert doc["neighbours"] == 8 and doc["length"] == res.length
    assert doc["steps"] == res.steps and doc["optimum_8"] == res.optimum_8
    json.dumps(doc)


def test_four_neighbour_json_keeps_its_keys():
    res = solve(from_free(np.ones((3, 4), bool)), (2, 3), [(0, 0)], mode="one-wave")
    doc = res.to_json()
    assert not {"neighbours", "length", "optimum_8"} & doc.keys()
    assert res.length == res.steps == 5


def test_hardware_mode_gives_the_one_wave_path(one_wave_8):
    hw = solve(ROOMY, (11, 11), [(0, 0)], mode="hardware", reset="ideal", neighbours=8)
    assert hw.path == one_wave_8.path and hw.reached
    assert hw.to_json()["optimum_8"] == one_wave_8.optimum_8


def test_program_readdresses_the_diagonal_gates():
    chip = Chip(ROOMY, [(0, 0)], reset="ideal", neighbours=8)
    wall = ROOMY.free.copy()
    wall[6, 6] = False  # a lone obstacle: the gates touching it are in rows 5 and 6
    assert chip.program(from_free(wall)) == 2
    fresh = Chip(from_free(wall), [(0, 0)], reset="ideal", neighbours=8)
    assert np.array_equal(chip.sim.system.res.g, fresh.sim.system.res.g)
    assert chip.program(from_free(wall)) == 0
    assert chip.program(ROOMY) == 2
    assert np.array_equal(chip.sim.system.res.g,
                          Chip(ROOMY, [(0, 0)], reset="ideal", neighbours=8).sim.system.res.g)


# ------------------------------------------------------------------ bad input

@pytest.mark.parametrize("n", [0, 3, 6, "8", True, 8.5])
def test_neighbours_other_than_4_or_8_is_refused(n):
    with pytest.raises(MapError, match="neighbours must be 4 or 8"):
        compile_map(CORNERS, (3, 3), neighbours=n)
    with pytest.raises(MapError, match="neighbours must be 4 or 8"):
        solve(CORNERS, (3, 3), [(0, 0)], mode="one-wave", neighbours=n)


@pytest.mark.parametrize("argv", [
    ["compile", "m.txt", "--target", "0,0", "-o", "o.cir", "--neighbours", "6"],
    ["solve", "m.txt", "--start", "2,2", "--target", "0,0", "--json", "o.json",
     "--neighbours", "5"],
    ["compile", "m.txt", "--target", "0,0", "-o", "o.cir", "--neighbours", "8",
     "--diag-ron", "0"]])
def test_cli_bad_neighbours_one_line_exit_2_nothing_written(tmp_path, argv):
    runner = CliRunner()
    with runner.isolated_filesystem(temp_dir=tmp_path):
        open("m.txt", "w").write("...\n...\n...\n")
        r = runner.invoke(cli, argv)
        assert r.exit_code == 2, r.output
        err = r.stderr.strip().splitlines()
        assert len(err) == 1 and ("neighbours" in err[0] or "diag_ron" in err[0]), err
        assert sorted(p.name for p in Path(".").iterdir()) == ["m.txt"]


def test_cli_compile_8_neighbours(tmp_path):
    runner = CliRunner()
    with runner.isolated_filesystem(temp_dir=tmp_path):
        open("m.txt", "w").write("...\n.#.\n...\n")
        r = runner.invoke(cli, ["compile", "m.txt", "--target", "0,0", "-o", "o.cir",
                                "--neighbours", "8", "--diag-ron", "120k"])
        assert r.exit_code == 0, r.output
        net = open("o.cir").read()
        assert "R_on,d = 120000 Ohm" in net and "\nrd0_0 n0_0 n1_1 " in net


def test_cli_solve_8_neighbours_json_and_summary(tmp_path):
    runner = CliRunner()
    with runner.isolated_filesystem(temp_dir=tmp_path):
        open("m.txt", "w").write("......\n......\n..##..\n......\n......\n")
        r = runner.invoke(cli, ["solve", "m.txt", "--start", "4,5", "--target", "0,0",
                                "--mode", "one-wave", "--neighbours", "8", "--json", "o.json"])
        assert r.exit_code == 0, r.output
        doc = json.loads(Path("o.json").read_text())
        assert doc["neighbours"] == 8 and doc["bfs_optimum"] == 9
        # round the wall's east end: NW, N, N, NW, W, W, W (no grazing its corners)
        assert doc["optimum_8"] == pytest.approx(2 * math.sqrt(2) + 5)
        assert doc["length"] == pytest.approx(path_length(doc["path"]))
        assert "8 neighbours: length" in r.output
        # the summary compares the path with the 8-neighbour optimum, not the 4-neighbour one
        first = r.output.splitlines()[0]
        assert f"of length {doc['length']:.2f}" in first
        assert first.endswith(f"8-neighbour optimum length {doc['optimum_8']:.2f}; outcome "
                              + doc["outcome"])
        assert "BFS optimum" not in first and "4-neighbour BFS optimum is 9 steps" in r.output


def test_eight_neighbours_default_to_their_own_bias(tmp_path):
    from cnnpath.devices.cell import DEFAULT_PARAMS, load_params
    from cnnpath.netlist.compile_map import IB_8, make_spec

    m = from_free(np.ones((4, 4), bool), "<open>")
    nominal = load_params().ib
    assert IB_8 > nominal
    assert make_spec(m, (1, 1), neighbours=8).ib == IB_8
    assert make_spec(m, (1, 1)).ib == make_spec(m, (1, 1), neighbours=4).ib == nominal
    assert make_spec(m, (1, 1), neighbours=8, ib=21e-6).ib == 21e-6  # an asked bias wins
    # a cell file of one's own keeps its bias
    assert make_spec(m, (1, 1), DEFAULT_PARAMS, neighbours=8).ib == nominal
    res = solve(m, (3, 3), [(0, 0)], mode="one-wave", neighbours=8)
    assert res.tp == Chip(m, [(0, 0)], ib=IB_8, neighbours=8).tp
    (tmp_path / "m.txt").write_text("....\n....\n")
    for n, ib in (("4", "2.1e-05"), ("8", "2.2e-05")):
        out = tmp_path / f"n{n}.cir"
        r = CliRunner().invoke(cli, ["compile", str(tmp_path / "m.txt"), "--target", "0,0",
                                     "--neighbours", n, "-o", str(out)])
        assert r.exit_code == 0, r.output
        assert f".param ci=5e-13 ib={ib}\n" in out.read_text()
