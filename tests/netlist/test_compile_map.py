"""The map -> circuit compiler: couplings, netlist text, round trip, CLI errors, the wave itself."""

import io
import os
import subprocess

import numpy as np
import pytest
from click.testing import CliRunner

from cnnpath.devices.cell import load_params
from cnnpath.flows.cli import main as cli
from cnnpath.netlist import expr
from cnnpath.netlist.compile_map import (STIM_AMP, STIM_WIDTH, TSTOP_MARGIN, compile_map,
                                 estimate_tp, law_expr, law_terms, law_text, make_spec,
                                 write_map_netlist)
from cnnpath.netlist.corners import CORNER_BIAS_4
from cnnpath.netlist.couplings import program
from cnnpath.netlist.errors import CnnpathError, MapError
from cnnpath.netlist.flatten import flatten
from cnnpath.netlist.maps import from_ascii, from_free, from_intensity
from cnnpath.netlist.reader import read_text

import literal_maps

PARAMS = load_params()
TINY = from_ascii(".#\n..\n", source="tiny")


def netlist_text(mapdata, target, **kw):
    buf = io.StringIO()
    write_map_netlist(mapdata, target, buf, **kw)
    return buf.getvalue()


# ------------------------------------------------------------------ the circuit

def test_tiny_map_coupling_set():
    c = compile_map(TINY, (0, 0), ron=40e3, k=1e12)
    gates = {e.name: (e.nodes, e.value) for e in c.expanded().elements if e.kind == "R"}
    assert gates == {"rh0_0": (("n0_0", "n0_1"), 40e3 + 1e12),
                     "rh1_0": (("n1_0", "n1_1"), 40e3),
                     "rv0_0": (("n0_0", "n1_0"), 40e3),
                     "rv0_1": (("n0_1", "n1_1"), 40e3 + 1e12)}


def test_every_pixel_is_a_cell_including_obstacles():
    c = compile_map(TINY, (0, 0))
    names = {e.name: e for e in c.expanded().elements}
    for r, col in np.ndindex(2, 2):
        n, x = f"n{r}_{col}", f"x{r}_{col}"
        assert names[f"c.{x}.ci"].nodes == (n, "0") and names[f"c.{x}.ci"].value == PARAMS.c_i
        # 1,0 turns the obstacle's corner (one notch): its bias is I_B x (1 + CORNER_BIAS_4)
        ib = PARAMS.ib * (1 + CORNER_BIAS_4 * ((r, col) == (1, 0)))
        assert names[f"i.{x}.ib"].nodes == ("0", n) and names[f"i.{x}.ib"].value == ib
        assert names[f"b.{x}.bj"].nodes == (n, "0")
    stim = names["istim"]
    assert stim.nodes == ("0", "n0_0") and stim.wave.v2 == STIM_AMP and stim.wave.pw == STIM_WIDTH
    assert len(c.expanded().elements) == 4 * 3 + 4 + 1
    vl = {(r, col): PARAMS.stable_states()[0] for r, col in np.ndindex(2, 2)}
    vl[1, 0] = PARAMS.stable_states(PARAMS.ib * (1 + CORNER_BIAS_4))[0]  # its own bias's V_L
    assert dict(c.ic.items()) == pytest.approx({f"n{r}_{col}": vl[r, col]
                                                for r, col in np.ndindex(2, 2)}, abs=1e-12)
    assert c.tran.uic and c.options == {"method": "gear", "maxord": 1}


def test_obstacle_block_coupled_inside_open_to_free_space():
    m = from_ascii("....\n.##.\n.##.\n....\n")
    c = compile_map(m, (0, 0))
    r = {e.name: e.value for e in c.expanded().elements if e.kind == "R"}
    assert r["rh1_1"] == r["rv1_1"] == r["rh2_1"] == r["rv1_2"] == 40e3  # inside the block
    assert r["rh1_0"] == r["rv0_1"] == r["rh2_2"] == r["rv2_2"] == 40e3 + 1e12  # its border
    assert len(r) == 24 and sum(v == 40e3 for v in r.values()) == 24 - 8


def test_program_matches_compiled_gates():
    a = np.random.default_rng(3).random((4, 5))
    a[0, 0] = 1.0
    m = from_intensity(a)
    c = compile_map(m, (0, 0), ron=1e3, k=2e5)
    names, values = program(m, ron=1e3, k=2e5)
    compiled = {e.name: e.value for e in c.expanded().elements if e.kind == "R"}
    assert dict(zip(names, values.tolist())) == compiled


def test_law_text_is_the_pwl_law():
    terms = law_terms(PARAMS)
    tree = expr.parse(law_text(PARAMS, "n"))
    assert tree == law_expr(terms, "n")
    for v in np.linspace(-0.5, 2.5, 61):
        assert expr.evaluate(tree, voltages={"n": v}) == pytest.approx(PARAMS.J(v), abs=1e-15)


def test_default_tstop_covers_the_eccentricity():
    m = from_free(np.ones((1, 30), bool))
    spec = make_spec(m, (0, 0))
    tp = estimate_tp(PARAMS, PARAMS.ib)
    assert spec.eccentricity == 29
    assert spec.tstop >= TSTOP_MARGIN * tp * 29
    assert spec.tstop / 100e-9 == round(spec.tstop / 100e-9)
    assert make_spec(m, (0, 29), tstop=1e-6).tstop == 1e-6
    with pytest.raises(MapError, match="must exceed tstep"):
        make_spec(m, (0, 0), tstop=1e-9)


@pytest.mark.parametrize("target, message", [
    ((2, 0), "outside the 2x2 array"), ((0, -1), "outside"), ((0, 1), "on an obstacle")])
def test_bad_targets(target, message):
    with pytest.raises(MapError, match=message):
        compile_map(TINY, target)


def test_no_wave_bias_needs_explicit_tstop():
    with pytest.raises(CnnpathError):
        make_spec(TINY, (0, 0), ib=30e-6)  # above J_P: not bistable


# ------------------------------------------------------------------ netlist text

def test_netlist_layout_and_header():
    text = netlist_text(TINY, (1, 0), ron=50e3, k=2e11, ib=22e-6, tstop=500e-9)
    lines = text.splitlines()
    assert lines[0].startswith("cnnpath array circuit for tiny (2x2)")
    head = "\n".join(ln for ln in lines if ln.startswith("*"))
    for needle in ("source map: tiny (2 rows x 2 columns", "target: 1,0", "R_on = 50000 Ohm",
                   "k = 200000000000 Ohm", "I_B = 2.2e-05 A", "C_I = 5e-13 F", "tstop 5e-07"):
        assert needle in head
    order = [next(i for i, ln in enumerate(lines) if ln.startswith(key))
             for key in (".param", ".subckt cell n", "x0_0 n0_0 cell", "rh0_0 ", "istim ",
                         ".ic ", ".options method=gear maxord=1", ".tran 1e-09 5e-07 uic")]
    assert order == sorted(order)
    assert ".param ci=5e-13 ib=2.2e-05" in lines
    assert f"bj n 0 I={{{law_text(PARAMS)}}}" in lines


@pytest.mark.parametrize("kw", [
    {}, {"clamp": True}, {"op": True}, {"ib": 22e-6, "ron": 30e3, "k": 5e5, "tstop": 1e-6},
    {"stim_amp": 3e-5, "stim_width": 7e-9, "tstep": 2e-9}])
def test_netlist_reads_back_into_the_same_circuit(kw):
    kw = {"k": 1e12, **kw}  # grey levels kept
    m = from_intensity(np.array([[1.0, 1.0, 0.0, 0.6], [1.0, 0.3, 0.0, 1.0],
                                 [1.0, 1.0, 1.0, 1.0]]), source="grey")
    mine = compile_map(m, (2, 3), **kw)
    back = flatten(read_text(netlist_text(m, (2, 3), **kw)))
    assert back.elements == mine.expanded().elements
    assert (back.ic, back.tran, back.options, back.params, back.title) == \
        (mine.ic, mine.tran, mine.options, mine.params, mine.title)
    assert back == mine.expanded()


def test_op_mode_has_no_ic_and_no_uic():
    text = netlist_text(TINY, (0, 0), op=True)
    assert ".ic" not in text and "uic" not in text.split(".tran")[1]


@pytest.mark.slow
def test_streams_a_million_cells(tmp_path):
    free = np.ones((1000, 1000), dtype=bool)
    free[::7, 3:] = False
    m = from_free(free, source="big")
    path = tmp_path / "big.cir"
    with open(path, "w") as f:
        write_map_netlist(m, (1, 1), f, tstop=1e-6)
    with open(path) as f:
        counts = {"x": 0, "rh": 0, "rv": 0}
        for line in f:
            for key in ("x", "rh", "rv"):
                if line.startswith(key):
                    counts[key] += 1
    assert counts == {"x": 10**6, "rh": 1000 * 999, "rv": 999 * 1000}


# ------------------------------------------------------------------ the CLI

def run_cli(args):
    return CliRunner().invoke(cli, args)


def test_cli_writes_netlist(tmp_path):
    (tmp_path / "m.txt").write_text("...\n.#.\n...\n")
    out = tmp_path / "m.cir"
    r = run_cli(["compile", str(tmp_path / "m.txt"), "--target", "2,2", "-o", str(out),
                 "--tstop", "300n", "--ron", "45k", "--ib", "21.5u"])
    assert r.exit_code == 0, r.output
    c = flatten(read_text(out.read_text()))
    assert c.tran.tstop == pytest.approx(300e-9) and c.params["ib"] == pytest.approx(21.5e-6)
    assert {e.value for e in c.expanded().elements if e.name == "rh0_0"} == {45e3}


@pytest.mark.parametrize("setup, args, message", [
    ("m.txt", ["--target", "1,1"], "on an obstacle"),
    ("m.txt", ["--target", "3,0"], "outside the 3x3 array"),
    ("m.txt", ["--target", "1;1"], "malformed coordinate"),
    ("m.txt", ["--target", "1,1,1"], "malformed coordinate"),
    ("m.txt", ["--target", "0,0", "--params", "nope.json"], "cannot read cell parameters"),
    ("m.txt", ["--target", "0,0", "--tstop", "1p"], "must exceed tstep"),
    ("bad.png", ["--target", "0,0"], "not a readable image"),
    ("blocked.txt", ["--target", "0,0"], "no free cell"),
    ("m.gif", ["--target", "0,0"], "not a readable image"),
    ("m.xyz", ["--target", "0,0"], "unknown map format"),
    ("missing.png", ["--target", "0,0"], "no such file"),
])
def test_cli_bad_input(tmp_path, monkeypatch, setup, args, message):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "m.txt").write_text("...\n.#.\n...\n")
    (tmp_path / "blocked.txt").write_text("##\n##\n")
    (tmp_path / "bad.png").write_bytes(b"\x89PNG\r\n\x1a\ngarbage")
    (tmp_path / "m.gif").write_bytes(b"GIF89a")
    before = set(os.listdir(tmp_path))
    r = run_cli(["compile", setup, "-o", "out.cir"] + args)
    assert r.exit_code == 2
    err = r.stderr if hasattr(r, "stderr") and r.stderr else r.output
    assert len(err.strip().splitlines()) == 1 and message in err
    assert set(os.listdir(tmp_path)) == before  # no output, no temporary file left


# ------------------------------------------------------------------ running it

def crossings_map(c, level=1.2, **tran):
    from cnnpath.mna import Simulator

    sim = Simulator(c)
    res = sim.tran(c.tran.tstep, c.tran.tstop, crossing_level=level, record=False, **tran)
    return sim, {n: res.crossings[sim.node_index(n)] for n in sim.nodes}


ROOMLET = literal_maps.ROOMLET


def test_wave_fills_its_region_and_never_enters_obstacles():
    m = from_ascii(ROOMLET + "########.\n....#....\n")  # last row: a sealed pocket at left
    c = compile_map(m, (0, 0))
    _, cross = crossings_map(c)
    from cnnpath.netlist.couplings import free_regions

    _, labels = free_regions(m.free)
    for (r, col), lab in np.ndenumerate(labels):
        t = cross[f"n{r}_{col}"]
        if lab == labels[0, 0]:
            assert np.isfinite(t), f"free cell {r},{col} of the target's region never switched"
        else:
            assert np.isnan(t), f"cell {r},{col} outside the target's region switched"


def test_reprogrammed_gates_reroute_the_wave():
    from cnnpath.mna import Simulator

    open_map = from_free(np.ones((5, 5), bool))
    walled = from_ascii(".....\n.....\n####.\n.....\n.....\n")
    c = compile_map(open_map, (0, 0), tstop=1.2e-6)
    sim = Simulator(c)
    before = sim.tran(c.tran.tstep, c.tran.tstop, crossing_level=1.2, record=False)
    sim.set_resistances(*program(walled))
    after = sim.tran(c.tran.tstep, c.tran.tstop, crossing_level=1.2, record=False)
    k = sim.node_index("n4_0")
    assert np.isfinite(before.crossings[k]) and np.isfinite(after.crossings[k])
    assert after.crossings[k] > before.crossings[k] + 4 * estimate_tp(PARAMS, PARAMS.ib)
    assert np.isnan(after.crossings[sim.node_index("n2_0")])  # now an obstacle cell


@pytest.mark.parametrize("ib, factor", [(21e-6, 0.5), (18e-6, 1.0)])
def test_default_stimulus_has_margin_in_open_space(ib, factor):
    m = from_free(np.ones((9, 9), bool))
    for kw in ({"stim_amp": STIM_AMP * factor}, {"stim_width": STIM_WIDTH * factor}):
        c = compile_map(m, (4, 4), ib=ib, **kw)
        _, cross = crossings_map(c)
        assert all(np.isfinite(t) for t in cross.values()), kw
    weak = compile_map(m, (4, 4), ib=ib, stim_amp=1e-6)
    _, cross = crossings_map(weak)
    assert not any(np.isfinite(t) for n, t in cross.items() if n != "n4_4")


def test_clamp_starts_a_wave():
    c = compile_map(from_free(np.ones((5, 5), bool)), (2, 2), clamp=True)
    _, cross = crossings_map(c)
    assert all(np.isfinite(t) for t in cross.values())


def test_op_mode_starts_from_v_low():
    from cnnpath.mna import Simulator

    c = compile_map(TINY, (0, 0), op=True, tstop=300e-9, corner_bias=0)  # V_L the nominal one
    res = Simulator(c).tran(c.tran.tstep, c.tran.tstop, uic=False)
    vl, vh = PARAMS.stable_states()
    np.testing.assert_allclose(res.voltages[0], vl, atol=1e-6)
    assert res.v("n1_1")[-1] == pytest.approx(vh, abs=0.02)


@pytest.mark.ngspice
def test_ngspice_agrees_on_crossing_times(tmp_path, ngspice):
    from cnnpath.mna import read_raw

    m = from_ascii(ROOMLET)
    c = compile_map(m, (0, 0), tstop=1.5e-6)
    (tmp_path / "r.cir").write_text(netlist_text(m, (0, 0), tstop=1.5e-6))
    p = subprocess.run([ngspice, "-b", "-r", "r.raw", "r.cir"], cwd=tmp_path,
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    names, data, _ = read_raw(tmp_path / "r.raw")
    _, cross = crossings_map(c)
    t = data[:, 0]
    compared = 0
    for j, name in enumerate(names[1:], 1):
        v = data[:, j]
        hit = np.flatnonzero(v >= 1.2)
        node = name[2:-1]
        if not hit.size:
            assert np.isnan(cross[node]), node
            continue
        k = hit[0]
        t_ng = t[k - 1] + (1.2 - v[k - 1]) * (t[k] - t[k - 1]) / (v[k] - v[k - 1])
        assert abs(t_ng - cross[node]) <= max(0.5e-9, 3e-3 * t_ng), node
        compared += 1
    assert compared == int(m.free.sum())


def test_compile_map_threshold_and_k_keywords():
    grey = from_intensity(np.array([[1.0, 0.55, 1.0], [1.0, 1.0, 0.2]]), source="g")

    def gate(c, name):
        return next(e.value for e in c.expanded().elements if e.name == name)

    with pytest.warns(UserWarning, match="3 grey levels; binarised at 0.5"):
        c = compile_map(grey, (1, 0), tstop=1e-6)
    assert gate(c, "rh0_0") == 40e3  # 0.55 is free at 0.5: no wall
    c = compile_map(grey, (1, 0), tstop=1e-6, threshold=0.6)
    assert gate(c, "rh0_0") == 40e3 + 1e12  # an obstacle at 0.6
    c = compile_map(grey, (1, 0), tstop=1e-6, k=1e6)
    assert gate(c, "rh0_0") == pytest.approx(40e3 + 1e6 * 0.45)
    out = io.StringIO()
    spec = write_map_netlist(grey, (1, 0), out, tstop=1e-6, threshold=0.6, k=1e9)
    assert spec.k == 1e9 and "binarised at 0.6 from 3 grey levels" in out.getvalue()
