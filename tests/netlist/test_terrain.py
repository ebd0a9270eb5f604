"""Weighted terrain (``--cost``): the cells' capacitances it sets, the travel-time factor of
2-D fronts with 4 and 8 neighbours, the detour a costly band forces, path costs against
Dijkstra, ngspice; and the 1-D chain's t_p(G) relation a coupling law would need."""

import io
import json
import subprocess

import networkx as nx
import numpy as np
import pytest
from click.testing import CliRunner

from cnnpath.devices.cell import load_params
from cnnpath.devices.chain import coupling_tp
from cnnpath.flows.cli import main as cli
from cnnpath.flows.solve import solve_one_wave
from cnnpath.netlist.terrain import table_key
from cnnpath.netlist.compile_map import compile_map, make_spec, write_map_netlist
from cnnpath.netlist.couplings import R_ON, gate_resistances
from cnnpath.netlist.errors import MapError
from cnnpath.netlist.flatten import flatten
from cnnpath.netlist.maps import from_ascii, from_free
from cnnpath.netlist.mismatch import Mismatch
from cnnpath.netlist.reader import read_text
from cnnpath.netlist.terrain import (TABLE, as_cost, optimum_cost, path_cost, relation,
                                     resolve_terrain, step_costs)

PARAMS = load_params()
G0 = 1.0 / R_ON


def rel():
    return relation(PARAMS, PARAMS.ib)


# ------------------------------------------------------------------ the relation

def test_shipped_table_is_for_the_shipped_cell_model():
    doc = json.loads(TABLE.read_text())
    assert doc["params"] == table_key(PARAMS)  # else every run would measure it again
    ibs = [t["ib"] for t in doc["tables"]]
    assert any(np.isclose(ib, PARAMS.ib) for ib in ibs)


def test_relation_is_monotone_and_spans_nominal_to_pinning():
    r = rel()
    assert np.all(np.diff(r.g) > 0) and np.all(np.diff(r.tp) < 0)
    assert r.g[0] < 1.05 * r.g_min and r.g[-1] >= 2 * PARAMS.g
    assert r.g[0] <= G0 <= r.g[-1]
    # the engine's pinning coupling at 21 uA (docs/cell-model.md: 6.757 uS)
    assert r.g_min == pytest.approx(6.757e-6, rel=2e-3)


@pytest.mark.parametrize("factor", [1.3, 1.7, 2.0])
def test_inverted_coupling_gives_the_asked_travel_time(factor):
    r = rel()
    tp0 = r.tp_at(G0)
    g = r.g_for(tp0 * factor)
    assert r.tp_at(g) == pytest.approx(tp0 * factor, rel=1e-9)
    # an independent chain run at that coupling has the asked t_p
    tp_chain, tp_nominal = coupling_tp(PARAMS, PARAMS.ib, [g, G0])
    assert tp_chain / tp_nominal == pytest.approx(factor, rel=0.01)


def test_cost_stretches_each_cells_capacitance():
    cost = np.array([[0.0, 1.0, 0.25], [0.0, 0.5, 1.0]])
    t = resolve_terrain(cost, cost.shape)
    np.testing.assert_array_equal(t.factor, 1.0 + cost)
    assert t.max_factor == 2.0
    np.testing.assert_array_equal(resolve_terrain(cost, cost.shape, alpha=3.0).factor,
                                  1.0 + 3.0 * cost)
    with pytest.raises(MapError, match="must not be negative"):
        resolve_terrain(cost, cost.shape, alpha=-0.5)


def test_no_refusal_near_pinning_the_stretch_holds_at_any_bias():
    # a coupling law needed 1.16 G_min for cost 1 at 19 uA and refused it; the capacitance
    # leaves the couplings, so the wave is the nominal one, slower
    m = from_ascii("......\n......\n", source="m")
    spec = make_spec(m, (0, 0), cost=np.ones(m.shape), ib=19e-6, cost_alpha=3.0)
    assert spec.terrain.max_factor == 4.0
    assert spec.cells(m.free).c_scale.min() == 4.0


@pytest.mark.parametrize("cost, message", [
    (np.zeros((3, 2)), "cost map is 3x2, the map is 2x3"),
    (np.full((2, 3), 1.01), "must lie in [0, 1]"),
    (np.full((2, 3), -1e-3), "must lie in [0, 1]"),
    (np.array([[0.0, np.inf, 0], [0, 0, 0]]), "must lie in [0, 1]"),
])
def test_bad_cost_arrays(cost, message):
    with pytest.raises(MapError) as e:
        as_cost(cost, (2, 3))
    assert message in str(e.value)


# ------------------------------------------------------------------ the circuit

MAP = from_ascii("....\n.#..\n....\n", source="t")
COST = np.array([[0.0, 0.2, 0.9, 1.0], [0.4, 1.0, 0.6, 0.0], [0.0, 0.0, 0.3, 0.7]])


def test_zero_cost_keeps_every_element_bit_for_bit():
    plain = compile_map(MAP, (0, 0))
    zero = compile_map(MAP, (0, 0), cost=np.zeros(MAP.shape))
    assert plain.expanded().elements == zero.expanded().elements


@pytest.mark.parametrize("neighbours", [4, 8])
def test_cost_sets_capacitances_and_leaves_gates_grey_levels_and_mismatch(neighbours):
    m = Mismatch(sigma_g=0.05, sigma_j=0.02, seed=3)
    kw = dict(k=1e12, mismatch=m, neighbours=neighbours)
    costly = compile_map(MAP, (0, 0), cost=COST, **kw)
    plain = compile_map(MAP, (0, 0), **kw)
    caps = [b for b in costly.blocks if b.kind == "C"]
    assert len(caps) == 1
    np.testing.assert_allclose(caps[0].values, PARAMS.c_i * (1.0 + COST.ravel()), rtol=1e-15)
    # bias, law, axis and diagonal gates: as without the cost map
    others = [[e for e in c.expanded().elements if e.kind != "C"] for c in (costly, plain)]
    assert others[0] == others[1]


def test_default_tstop_grows_with_the_slowest_gate():
    plain = make_spec(MAP, (0, 0)).tstop
    slow = make_spec(MAP, (0, 0), cost=np.ones(MAP.shape)).tstop
    assert slow > 1.5 * plain


@pytest.mark.parametrize("kw", [{}, {"mismatch": Mismatch(sigma_g=0.05, sigma_j=0.02, seed=1)},
                                {"neighbours": 8}])
def test_streamed_netlist_is_the_in_memory_circuit(kw):
    mine = compile_map(MAP, (2, 3), cost=COST, **kw)
    buf = io.StringIO()
    write_map_netlist(MAP, (2, 3), buf, cost=COST, **kw)
    text = buf.getvalue()
    assert "* terrain: cost map <array>" in text
    back = flatten(read_text(text))
    assert back == mine.expanded()


# ------------------------------------------------------------------ path costs

def nx_optimum(free, cost, start, target):
    g = nx.grid_2d_graph(*free.shape)
    g.remove_nodes_from([tuple(int(v) for v in p) for p in np.argwhere(~free)])
    for a, b in g.edges:
        g.edges[a, b]["w"] = 1.0 + 0.5 * (cost[a] + cost[b])
    return nx.dijkstra_path_length(g, tuple(start), tuple(target), weight="w")


def test_optimum_is_networkx_dijkstra_on_the_same_weights():
    rng = np.random.default_rng(5)
    free = rng.random((12, 15)) > 0.2
    free[0, 0] = free[11, 14] = True
    cost = rng.random(free.shape)
    ours = optimum_cost(free, cost, (0, 0), (11, 14))
    try:
        theirs = nx_optimum(free, cost, (0, 0), (11, 14))
    except nx.NetworkXNoPath:
        assert ours is None
    else:
        assert ours == pytest.approx(theirs, rel=1e-12)
    path = [(0, 0), (0, 1), (1, 1)]
    assert path_cost(cost, path) == pytest.approx(
        2 + 0.5 * (cost[0, 0] + 2 * cost[0, 1] + cost[1, 1]))
    # a diagonal step costs its factor times sqrt 2
    assert step_costs(cost, [(0, 0), (1, 1)])[0] == pytest.approx(
        np.sqrt(2) * (1 + 0.5 * (cost[0, 0] + cost[1, 1])))


def test_optimum_with_8_neighbours_is_networkx_without_corner_cutting():
    rng = np.random.default_rng(8)
    free = rng.random((10, 12)) > 0.15
    free[0, 0] = free[9, 11] = True
    cost = rng.random(free.shape)
    g = nx.Graph()
    for r, c in zip(*np.nonzero(free)):
        for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
            q = (r + dr, c + dc)
            if not (0 <= q[0] < 10 and 0 <= q[1] < 12 and free[q]):
                continue
            if dr and dc and not (free[r + dr, c] and free[r, c + dc]):
                continue  # no corner cutting
            g.add_edge((r, c), q, w=np.hypot(dr, dc) * (1 + 0.5 * (cost[r, c] + cost[q])))
    ours = optimum_cost(free, cost, (0, 0), (9, 11), neighbours=8)
    assert ours == pytest.approx(nx.dijkstra_path_length(g, (0, 0), (9, 11), weight="w"),
                                 rel=1e-12)
    assert ours < optimum_cost(free, cost, (0, 0), (9, 11))


def front_arrivals(cost, neighbours, n=31, d=11, ib=None):
    """Arrival times after the centre's of a wave from the centre of a free n x n map under a
    uniform cost: d cells out along an axis, and 8 cells out along both axes on a diagonal."""
    m, c0 = from_free(np.ones((n, n), dtype=bool), "open"), n // 2
    (res,) = solve_one_wave(m, [(0, 0)], (c0, c0), cost=np.full((n, n), cost),
                            neighbours=neighbours, ib=ib)
    x = res.crossings
    axis = np.mean([x[c0, c0 + d], x[c0 - d, c0], x[c0, c0 - d], x[c0 + d, c0]])
    diag = np.mean([x[c0 + s * 8, c0 + t * 8] for s in (1, -1) for t in (1, -1)])
    return np.array([axis, diag]) - x[c0, c0]


@pytest.mark.parametrize("neighbours", [4, 8])
def test_cost_multiplies_2d_travel_time_along_axis_and_diagonal(neighbours):
    # a coupling law set on the 1-D chain gave 1.94 (axis) and 1.78 (diagonal) for cost 1
    # here; the capacitance stretches every front alike
    base = front_arrivals(0.0, neighbours)
    for c in (0.5, 1.0):
        factor = front_arrivals(c, neighbours) / base
        np.testing.assert_allclose(factor, 1.0 + c, rtol=0.04)
        assert abs(factor[0] / factor[1] - 1) < 0.01  # axis and diagonal alike


def test_the_stretch_holds_near_pinning():
    # at 19 uA a coupling law needed 1.16 G_min for cost 1 and was refused
    factor = front_arrivals(1.0, 4, n=25, d=9, ib=19e-6) / front_arrivals(0.0, 4, n=25, d=9,
                                                                          ib=19e-6)
    np.testing.assert_allclose(factor, 2.0, rtol=0.04)


# a costly band between start and target; a free lane above it, behind a wall (a lane right
# beside the band would pull the band's edge cells along: docs/terrain.md)
BAND_SHAPE = (9, 21)
BAND_START, BAND_TARGET = (5, 0), (5, 20)


def band_map():
    free = np.ones(BAND_SHAPE, dtype=bool)
    free[2, 2:19] = False
    cost = np.zeros(BAND_SHAPE)
    cost[3:, 2:19] = 1.0
    return free, cost


def test_costly_band_makes_the_chip_detour():
    free, cost = band_map()
    m = from_free(free, "band")
    straight = solve_one_wave(m, [BAND_START], BAND_TARGET)[0]
    assert straight.steps == 20 and path_cost(cost, straight.path) == 37.0
    res = solve_one_wave(m, [BAND_START], BAND_TARGET, cost=cost)[0]
    assert res.reached
    assert min(r for r, _ in res.path) <= 1  # through the lane
    assert not any(cost[p] for p in res.path)  # no costly cell at all
    doc = res.to_json()
    assert doc["cost"] == path_cost(cost, res.path) == 28.0
    assert doc["cost_optimum"] == pytest.approx(nx_optimum(free, cost, BAND_START,
                                                           BAND_TARGET))
    # inside the band the front takes twice t_p per cell, as the cost asks
    row = res.crossings[5, 8:17]
    assert np.mean(np.diff(row)) == pytest.approx(-2 * res.tp, rel=0.05)


def solve_band(tmp_path, *args):
    """``cnnpath solve`` on the band map with its cost map (one wave) and ``args``."""
    free, cost = band_map()
    np.save(tmp_path / "cost.npy", cost)
    np.save(tmp_path / "map.npy", free)
    return CliRunner().invoke(cli, ["solve", str(tmp_path / "map.npy"), "--start", "5,0",
                                    "--target", "5,20", "--mode", "one-wave", "--cost",
                                    str(tmp_path / "cost.npy"), *args])


def test_cli_solve_with_cost_reports_both_costs(tmp_path):
    r = solve_band(tmp_path, "--json", "-")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["cost"] == doc["cost_optimum"] == 28.0
    r = solve_band(tmp_path)
    assert "path cost 28.000 (travel time in t_p), Dijkstra optimum 28.000 (+0.0 %)" in r.stdout


def test_cli_solve_with_cost_and_8_neighbours_takes_the_lane(tmp_path):
    r = solve_band(tmp_path, "--neighbours", "8", "--json", "-")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    free, cost = band_map()
    path = [tuple(p) for p in doc["path"]]
    assert doc["reached"] and not any(cost[p] for p in path)
    # round the band: 24 axis steps and 2 diagonals, the least cost on 8 neighbours
    assert doc["cost"] == pytest.approx(path_cost(cost, path)) == pytest.approx(24 + 2 * 2**0.5)
    assert doc["cost_optimum"] == pytest.approx(
        optimum_cost(free, cost, BAND_START, BAND_TARGET, neighbours=8))
    assert doc["cost_optimum"] == pytest.approx(doc["cost"])


def test_cli_compile_with_cost_writes_the_terrain_capacitances(tmp_path):
    free, cost = band_map()
    np.save(tmp_path / "cost.npy", cost)
    np.save(tmp_path / "map.npy", free)
    out = tmp_path / "band.cir"
    r = CliRunner().invoke(cli, ["compile", str(tmp_path / "map.npy"), "--target", "5,20",
                                 "--cost", str(tmp_path / "cost.npy"), "-o", str(out)])
    assert r.exit_code == 0, r.output
    text = out.read_text()
    assert f"* terrain: cost map {tmp_path / 'cost.npy'}" in text
    mine = compile_map(from_free(free), (5, 20), cost=cost)
    assert flatten(read_text(text)).elements == mine.expanded().elements


# ------------------------------------------------------------------ ngspice

@pytest.mark.ngspice
@pytest.mark.parametrize("neighbours", [4, 8])
def test_ngspice_agrees_on_a_cost_netlist(tmp_path, ngspice, neighbours):
    from cnnpath.mna import Simulator, read_raw

    m = from_ascii("......\n.##...\n......\n......\n", source="small")
    cost = np.linspace(0.0, 1.0, m.free.size).reshape(m.shape)
    kw = {"tstop": 0.8e-6, "cost": cost, "neighbours": neighbours}
    c = compile_map(m, (0, 0), **kw)
    buf = io.StringIO()
    write_map_netlist(m, (0, 0), buf, **kw)
    (tmp_path / "t.cir").write_text(buf.getvalue())
    p = subprocess.run([ngspice, "-b", "-r", "t.raw", "t.cir"], cwd=tmp_path,
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    names, data, _ = read_raw(tmp_path / "t.raw")
    sim = Simulator(c)
    res = sim.tran(c.tran.tstep, c.tran.tstop, crossing_level=PARAMS.vw, record=False)
    t, compared = data[:, 0], 0
    for j, name in enumerate(names[1:], 1):
        node = name[2:-1]
        mine = res.crossings[sim.node_index(node)]
        v = data[:, j]
        hit = np.flatnonzero(v >= PARAMS.vw)
        if not hit.size:
            assert np.isnan(mine), node
            continue
        k = hit[0]
        t_ng = t[k - 1] + (PARAMS.vw - v[k - 1]) * (t[k] - t[k - 1]) / (v[k] - v[k - 1])
        assert abs(t_ng - mine) <= max(0.5e-9, 3e-3 * t_ng), node
        compared += 1
    assert compared == int(m.free.sum())


def test_hardware_mode_takes_the_one_wave_path_on_terrain():
    from cnnpath.flows.solve import solve

    m = from_ascii("......\n.#....\n...#..\n......\n", source="m")
    cost = np.linspace(0.0, 1.0, m.free.size).reshape(m.shape)[::-1]
    one = solve([m], (3, 0), [(0, 5)], mode="one-wave", cost=cost)
    hw = solve([m], (3, 0), [(0, 5)], mode="hardware", reset="ideal", cost=cost)
    assert hw.path == one.path and hw.reached
    assert hw.to_json()["cost"] == one.to_json()["cost"] == path_cost(cost, one.path)
    assert hw.to_json()["cost_optimum"] == one.to_json()["cost_optimum"]
