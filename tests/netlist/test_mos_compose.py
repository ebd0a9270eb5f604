"""MOS pass gates composed with 8 neighbours, a cost map and moving obstacles: the circuit,
its sizing, ngspice, and solves through the API and the CLI (docs/compose.md)."""

import io
import json

import numpy as np
import pytest
from click.testing import CliRunner
from test_terrain import BAND_START, BAND_TARGET, band_map
from waveforms import Waves, crossing_times, crossing_tolerance, run_ngspice

from cnnpath.devices.cell import load_params
from cnnpath.flows.cli import main as cli
from cnnpath.flows.controller import Chip
from cnnpath.flows.solve import solve
from cnnpath.mna import Simulator
from cnnpath.netlist.compile_map import compile_map, make_spec, write_map_netlist
from cnnpath.netlist.couplings import DIAG_RON, R_ON, mirror_conductance, with_mirror
from cnnpath.netlist.flatten import flatten
from cnnpath.netlist.maps import from_ascii, from_free
from cnnpath.netlist.mismatch import Mismatch
from cnnpath.netlist.mos_gates import gate_design
from cnnpath.netlist.reader import read_text

PARAMS = load_params()
ROOM = from_ascii("......\n.##...\n.##...\n......\n....#.\n......\n")
COST = np.array([[0.0, 0.0, 0.2, 0.4, 0.6, 0.8], [0.0, 1.0, 1.0, 0.4, 0.6, 0.8],
                 [0.0, 1.0, 1.0, 0.4, 0.6, 0.8], [0.0, 0.0, 0.2, 0.4, 0.6, 0.8],
                 [0.0, 0.0, 0.2, 0.4, 1.0, 0.8], [0.0, 0.0, 0.2, 0.4, 0.6, 0.8]])
OPEN = from_ascii("......\n......\n......\n......\n......\n......\n")
# the wall moves across the straight way from (5,5) to (0,0) after the first step
WALL = from_ascii("......\n......\n####..\n......\n......\n......\n")
MOS = {"gates": "mos"}


def text_of(mapdata, target, **kw):
    buf = io.StringIO()
    write_map_netlist(mapdata, target, buf, **kw)
    return buf.getvalue()


def gates_of(circuit, prefix=""):
    return {e.name: e for e in circuit.expanded().elements
            if e.kind == "M" and e.name.startswith(prefix)}


def length(e):
    return dict(e.params)["l"]


COMBOS = {"neighbours-8": {"neighbours": 8}, "cost": {"cost": COST},
          "gate-lines": {"lines": "gate"}, "gate-lines-8": {"lines": "gate", "neighbours": 8},
          "mismatch-cost": {"cost": COST,
                              "mismatch": Mismatch(sigma_g=0.05, sigma_j=0.02, seed=4)}}


@pytest.mark.parametrize("name", sorted(COMBOS))
def test_streamed_netlist_is_the_in_memory_circuit(name):
    kw = {**MOS, **COMBOS[name]}
    mine = compile_map(ROOM, (0, 0), **kw)
    back = flatten(read_text(text_of(ROOM, (0, 0), **kw)))
    assert back == mine.expanded()
    assert not any(e.kind == "R" for e in back.elements)


def test_diagonal_gates_are_sized_for_the_diagonal_on_resistance():
    c = compile_map(ROOM, (0, 0), neighbours=8, **MOS)
    d = gate_design(PARAMS)
    diag = gates_of(c, "md") | gates_of(c, "ma")
    assert len(diag) == 2 * 5 * 5
    # open only where the whole 2x2 block is free (no corner cutting, as the resistors)
    assert diag["md0_0"].nodes[1] == "goff" and diag["ma1_0"].nodes[1] == "goff"
    assert diag["md3_3"].nodes[1] == "goff" and diag["md0_4"].nodes[1] == "gon"
    assert diag["md0_4"].nodes[::2] == ("n0_4", "n1_5") and diag["ma0_4"].nodes[::2] == \
        ("n0_5", "n1_4")
    assert d.conductance(length(diag["md0_4"]), d.v_size) == pytest.approx(1 / DIAG_RON,
                                                                           rel=1e-6)
    # an axis gate along a wall carries its mirror conductance, in its size (shared lines)
    gh, _ = mirror_conductance(ROOM.free, DIAG_RON)
    axis = gates_of(c, "mh")
    for name, (r, cc) in (("mh0_2", (0, 2)), ("mh5_0", (5, 0)), ("mh3_3", (3, 3))):
        want = 1 / with_mirror(np.array(R_ON), gh[r, cc])
        assert d.conductance(length(axis[name]), d.v_size) == pytest.approx(want, rel=1e-6)
    assert gh[5, 0] > 0 and gh[3, 3] == 0  # the array's edge; open space


def test_gate_lines_carry_the_mirror_as_drive_and_open_nothing_else():
    shared = compile_map(ROOM, (0, 0), neighbours=8, **MOS)
    own = compile_map(ROOM, (0, 0), neighbours=8, lines="gate", **MOS)
    d = gate_design(PARAMS)
    src = {e.name: e.value for e in own.elements if e.kind == "V"}
    for name, e in gates_of(own).items():
        assert e.nodes[1] == "g" + name and name in gates_of(shared)
        v = src["v" + name]
        assert (v > 0) == (gates_of(shared)[name].nodes[1] == "gon")
        if v > 0:  # the same on-conductance at V_L, by size or by drive
            from dataclasses import replace
            g = replace(d, vgate=v).conductance(length(e), d.v_size)
            g0 = d.conductance(length(gates_of(shared)[name]), d.v_size)
            assert g == pytest.approx(g0, rel=1e-9)
    assert src["vmh3_3"] == d.vgate and src["vmh0_2"] > d.vgate  # open space; the edge


def test_cost_leaves_the_mos_gates_and_scales_the_capacitances():
    """A cost is carried by the cells' capacitances (docs/terrain.md): with MOS gates the
    gates are those of the map without a cost, element for element."""
    with_cost = gates_of(compile_map(ROOM, (0, 0), cost=COST, **MOS))
    without = gates_of(compile_map(ROOM, (0, 0), **MOS))
    assert with_cost.keys() == without.keys()
    assert all(length(with_cost[n]) == length(without[n]) for n in without)
    spec = make_spec(ROOM, (0, 0), cost=COST, **MOS)
    np.testing.assert_array_equal(spec.terrain.factor, 1.0 + COST)


# ------------------------------------------------------------------ ngspice

def ngspice_vs_cnnpath(tmp_path, ngspice, mapdata, target, **kw):
    """(cells compared, worst crossing (s), worst / tolerance): every free cell's V_W
    crossing by ngspice on the written netlist against the compiled circuit's."""
    net = tmp_path / "a.cir"
    net.write_text(text_of(mapdata, target, **kw))
    run_ngspice(ngspice, net, tmp_path / "a.raw", timeout=120)
    ref = Waves.from_raw(tmp_path / "a.raw")
    c = compile_map(mapdata, target, **kw)
    sim = Simulator(c)
    got = Waves.from_result(sim, sim.tran(c.tran.tstep, c.tran.tstop, uic=True))
    cells = [f"n{r}_{cc}" for r, cc in zip(*np.nonzero(mapdata.free))]
    level = PARAMS.vw
    cr = crossing_times(ref.time, ref.select(cells), level)
    cg = crossing_times(got.time, got.select(cells), level)
    assert np.isfinite(cr).all() and np.isfinite(cg).all(), "a free cell never switched"
    dev = np.abs(cr - cg)
    return len(cells), float(dev.max()), float((dev / crossing_tolerance(cr)).max())


@pytest.mark.ngspice
@pytest.mark.parametrize("name, kw", [
    ("neighbours-8", {"neighbours": 8}),
    ("cost", {"cost": COST}),
    ("gate-lines-8", {"lines": "gate", "neighbours": 8}),
])
def test_ngspice_agrees_on_every_free_cell(tmp_path, ngspice, name, kw):
    n, worst, ratio = ngspice_vs_cnnpath(tmp_path, ngspice, ROOM, (0, 0), tstop=700e-9,
                                         **MOS, **kw)
    assert n == int(ROOM.free.sum()) and ratio <= 1.0, (name, worst, ratio)


@pytest.mark.ngspice
def test_ngspice_agrees_on_a_reprogrammed_frame(tmp_path, ngspice):
    """The chip after ``program(WALL)`` is the circuit compiled for WALL with gate lines."""
    chip = Chip(OPEN, [(0, 0)], reset="ideal", gates={**MOS, "lines": "gate"})
    assert chip.program(WALL) == 2  # rows 1 and 2: the vertical gates above and below
    compiled = compile_map(WALL, (0, 0), lines="gate", **MOS)
    mine = {e.name: e.value for e in compiled.elements if e.kind == "V"}
    grp = chip.sim.system.vsrc
    have = {name: float(grp.dc[grp.index.get(name)]) for name in mine}
    assert have == mine
    n, worst, ratio = ngspice_vs_cnnpath(tmp_path, ngspice, WALL, (0, 0), tstop=700e-9,
                                         lines="gate", **MOS)
    assert n == int(WALL.free.sum()) and ratio <= 1.0, (worst, ratio)


# ------------------------------------------------------------------ solves

def test_one_wave_8_neighbours_with_mos_gates():
    res = solve(ROOM, (5, 5), [(0, 0)], mode="one-wave", neighbours=8, gates=MOS)
    assert res.reached and res.neighbours == 8
    assert res.length == pytest.approx(res.optimum_8)


def test_cost_with_mos_gates_makes_the_chip_detour():
    free, cost = band_map()
    m = from_free(free, "band")
    res = solve(m, BAND_START, [BAND_TARGET], mode="one-wave", cost=cost, gates=MOS)
    assert res.reached and not any(cost[p] for p in res.path)  # round the band, by the lane
    assert res.cost == res.cost_optimum == 28.0
    # inside the band the front is slower by the cost's factor (docs/compose.md)
    plain = solve(m, BAND_START, [BAND_TARGET], mode="one-wave", gates=MOS)
    k = np.mean(np.diff(res.crossings[5, 8:17])) / np.mean(np.diff(plain.crossings[5, 8:17]))
    assert k == pytest.approx(2.0, rel=0.04)


def test_moving_obstacles_with_mos_gates_follow_the_resistor_chip():
    kw = dict(mode="hardware", reset="ideal")
    mos = solve([OPEN, WALL], (5, 0), [(0, 0)], gates=MOS, **kw)
    res = solve([OPEN, WALL], (5, 0), [(0, 0)], **kw)
    assert mos.reached and res.reached
    assert mos.steps == res.steps == 5 + 2 * 4  # round the wall's end at column 4
    assert all(WALL.free[c] for c in mos.path)  # never into the wall that moved in
    assert [it.rows_written for it in mos.per_iteration][:2] == [6, 2]


# ------------------------------------------------------------------ CLI

@pytest.fixture
def files(tmp_path):
    (tmp_path / "room.txt").write_text(
        "\n".join("".join("#" if not f else "." for f in row) for row in ROOM.free) + "\n")
    np.save(tmp_path / "cost.npy", COST)
    (tmp_path / "f0.txt").write_text("......\n" * 6)
    (tmp_path / "f1.txt").write_text("......\n......\n####..\n......\n......\n......\n")
    return tmp_path


@pytest.mark.parametrize("extra", [["--neighbours", "8"], ["--cost", "COST"]])
def test_cli_compile_and_solve(files, extra):
    extra = [str(files / "cost.npy") if a == "COST" else a for a in extra]
    run = CliRunner().invoke
    r = run(cli, ["compile", str(files / "room.txt"), "--target", "0,0", "-o",
                  str(files / "a.cir"), "--gates", "mos", *extra])
    assert r.exit_code == 0, r.output
    assert "nmosgate" in (files / "a.cir").read_text()
    r = run(cli, ["solve", str(files / "room.txt"), "--start", "5,5", "--target", "0,0",
                  "--gates", "mos", "--json", str(files / "s.json"), *extra])
    assert r.exit_code == 0, r.output
    assert json.loads((files / "s.json").read_text())["reached"]


def test_cli_solve_moving_obstacles_with_mos_gates(files):
    r = CliRunner().invoke(cli, ["solve", "--maps", str(files / "f*.txt"), "--start", "5,0",
                                 "--target", "0,0", "--gates", "mos", "--reset", "ideal",
                                 "--json", str(files / "s.json")])
    assert r.exit_code == 0, r.output
    doc = json.loads((files / "s.json").read_text())
    assert doc["reached"] and doc["mode"] == "hardware" and doc["steps"] == 13


# ------------------------------------------------------------------ options with moving obstacles

SPREAD = Mismatch(sigma_g=0.05, sigma_j=0.02, sigma_ib=0.01, seed=3)
MOVING = {"resistor, cost": {"cost": COST}, "resistor, mismatch": {"mismatch": SPREAD},
          "mos, 8 neighbours": {"gates": MOS, "neighbours": 8},
          "mos, cost": {"gates": MOS, "cost": COST},
          "mos, mismatch": {"gates": MOS, "mismatch": SPREAD}}


@pytest.mark.parametrize("name", sorted(MOVING))
def test_moving_obstacles_compose_with(name):
    res = solve([OPEN, WALL], (5, 0), [(0, 0)], mode="hardware", reset="ideal",
                **MOVING[name])
    assert res.reached and all(WALL.free[c] for c in res.path)
    eight = "neighbours" in MOVING[name]
    # only the rows of the gates the wall changes (with 8 neighbours also row 3, whose axis
    # gates gain the mirror conductance along the wall; with 4 neighbours and resistor gates
    # also row 3's bias, the corner bias of 3,4 beside the wall's end: netlist/corners.py)
    corner = name.startswith("resistor")
    assert [it.rows_written for it in res.per_iteration][1] == (3 if eight or corner else 2)
    if eight:
        assert res.length <= 5 + 2 * 4  # a diagonal or more round the wall's end
    else:
        assert res.steps == 5 + 2 * 4


@pytest.mark.parametrize("gates, n", [(None, 4), (None, 8), (MOS, 4)],
                         ids=["resistor", "resistor-8", "mos"])
def test_hardware_mode_gives_the_one_wave_path_on_a_mismatched_chip(gates, n):
    kw = {"mismatch": SPREAD, "gates": gates, "reset": "ideal", "neighbours": n}
    one = solve(ROOM, (5, 5), [(0, 0)], mode="one-wave", **kw)
    hw = solve(ROOM, (5, 5), [(0, 0)], mode="hardware", **kw)
    assert one.reached and hw.path == one.path
