"""Weighted terrain (``--cost``): the t_p(G) relation, the gates it sets, the refusal near
pinning, the detour a costly band forces, path costs against Dijkstra, and ngspice."""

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
from cnnpath.netlist.terrain import (PIN_MARGIN, TABLE, as_cost, optimum_cost, path_cost,
                                     relation, resolve_terrain, time_factors)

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


def test_cost_one_doubles_and_stays_above_the_pinning_margin():
    cost = np.array([[0.0, 1.0, 1.0], [0.0, 0.5, 1.0]])
    t = resolve_terrain(cost, cost.shape, PARAMS, PARAMS.ib, R_ON)
    sh, sv = t.scale
    assert sh[0, 0] < 1.0 and sh[0, 1] < sh[0, 0]  # mean cost 0.5, then 1
    assert sv[0, 0] == 1.0  # cost 0 on both cells: the nominal gate, exactly
    r = t.relation
    assert r.tp_at(G0 * sh[0, 1]) == pytest.approx(2 * r.tp_at(G0), rel=1e-9)
    assert G0 * sh.min() > (1 + PIN_MARGIN) * r.g_min


def test_refuses_a_cost_that_needs_a_coupling_near_pinning():
    cost = np.ones((2, 2))
    with pytest.raises(MapError, match="pinning coupling") as e:
        resolve_terrain(cost, cost.shape, PARAMS, PARAMS.ib, R_ON, alpha=3.0)
    assert "\n" not in str(e.value)
    resolve_terrain(cost, cost.shape, PARAMS, PARAMS.ib, R_ON, alpha=1.0)  # cost 1 is fine
    # only gates between free cells count: costly obstacles are no reason to refuse
    m = from_ascii("..#\n..#\n", source="m")
    cost = np.where(m.free, 0.2, 1.0)
    with pytest.raises(MapError, match="pinning coupling"):
        resolve_terrain(cost, cost.shape, PARAMS, PARAMS.ib, R_ON, alpha=3.0)
    make_spec(m, (0, 0), cost=cost, cost_alpha=3.0)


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


def test_zero_cost_keeps_every_gate_bit_for_bit():
    plain = compile_map(MAP, (0, 0))
    zero = compile_map(MAP, (0, 0), cost=np.zeros(MAP.shape))
    assert [b.values.tobytes() for b in plain.blocks if b.kind == "R"] == \
        [b.values.tobytes() for b in zero.blocks if b.kind == "R"]


def test_gates_follow_the_cost_in_series_with_grey_levels_and_mismatch():
    m = Mismatch(sigma_g=0.05, seed=3)
    spec = make_spec(MAP, (0, 0), cost=COST, k=1e12, mismatch=m)
    cells = spec.cells(MAP.shape)
    draw = m.draw(MAP.shape)
    sh, sv = spec.terrain.scale
    np.testing.assert_allclose(cells.gate_scale[0], draw.gh_scale * sh)
    np.testing.assert_allclose(cells.gate_scale[1], draw.gv_scale * sv)
    rh, _ = gate_resistances(MAP.intensity, R_ON, 1e12, cells.gate_scale)
    assert rh[0, 0] == pytest.approx(R_ON / (draw.gh_scale[0, 0] * sh[0, 0]))
    assert rh[1, 0] > 1e11  # an obstacle's gate stays open


def test_default_tstop_grows_with_the_slowest_gate():
    plain = make_spec(MAP, (0, 0)).tstop
    slow = make_spec(MAP, (0, 0), cost=np.ones(MAP.shape)).tstop
    assert slow > 1.5 * plain


@pytest.mark.parametrize("kw", [{}, {"mismatch": Mismatch(sigma_g=0.05, sigma_j=0.02, seed=1)}])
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
    fh, fv = time_factors(cost)
    assert fh[0, 0] == pytest.approx(1 + 0.5 * (cost[0, 0] + cost[0, 1]))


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


def test_cli_solve_with_cost_reports_both_costs(tmp_path):
    free, cost = band_map()
    np.save(tmp_path / "cost.npy", cost)
    np.save(tmp_path / "map.npy", free)
    r = CliRunner().invoke(cli, ["solve", str(tmp_path / "map.npy"), "--start", "5,0",
                                 "--target", "5,20", "--mode", "one-wave", "--cost",
                                 str(tmp_path / "cost.npy"), "--json", "-"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["cost"] == doc["cost_optimum"] == 28.0
    r = CliRunner().invoke(cli, ["solve", str(tmp_path / "map.npy"), "--start", "5,0",
                                 "--target", "5,20", "--mode", "one-wave", "--cost",
                                 str(tmp_path / "cost.npy")])
    assert "path cost 28.000 (travel time in t_p), Dijkstra optimum 28.000 (+0.0 %)" in r.stdout


def test_cli_compile_with_cost_writes_the_terrain_gates(tmp_path):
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
def test_ngspice_agrees_on_a_cost_netlist(tmp_path, ngspice):
    from cnnpath.mna import Simulator, read_raw

    m = from_ascii("......\n.##...\n......\n", source="small")
    cost = np.linspace(0.0, 1.0, m.free.size).reshape(m.shape)
    kw = {"tstop": 0.8e-6, "cost": cost}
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
