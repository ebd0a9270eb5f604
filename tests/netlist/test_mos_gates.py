"""Pass gates as NMOS switches (compile/solve --gates mos): circuit, sizing, ngspice, solve."""

import io

import numpy as np
import pytest
from click.testing import CliRunner
from waveforms import Waves, compare, run_ngspice

from cnnpath.devices.cell import load_params
from cnnpath.flows.cli import main as cli
from cnnpath.flows.solve import solve
from cnnpath.flows.speed import strip_circuit
from cnnpath.mna import Simulator
from cnnpath.netlist.compile_map import compile_map, write_map_netlist
from cnnpath.netlist.errors import CnnpathError
from cnnpath.netlist.flatten import flatten
from cnnpath.netlist.maps import from_ascii, from_intensity
from cnnpath.netlist.mismatch import Mismatch
from cnnpath.netlist.couplings import gate_resistances
from cnnpath.netlist.mos_gates import DEFAULT_VGATE, gate_design, load_model
from cnnpath.netlist.reader import read_text

PARAMS = load_params()
GREY = from_intensity(np.array([[1.0, 1.0, 0.0, 0.6], [1.0, 0.3, 0.0, 1.0],
                                [1.0, 1.0, 1.0, 1.0]]), source="grey")
MODEL_LD = ".model gate2 nmos (vto=0.45 kp=60u gamma=0.8 phi=0.8 lambda=0.05 ld=0.1u)\n"
ROOM8 = "........\n..##....\n..##....\n........\n....#...\n....#...\n........\n........\n"


def text_of(mapdata, target, **kw):
    buf = io.StringIO()
    write_map_netlist(mapdata, target, buf, **kw)
    return buf.getvalue()


def gates_of(circuit):
    return {e.name: e for e in circuit.expanded().elements if e.kind == "M"}


@pytest.fixture
def model_file(tmp_path):
    path = tmp_path / "gate.mod"
    path.write_text("* a second gate model\n" + MODEL_LD)
    return path


@pytest.mark.parametrize("kw", [{}, {"clamp": True}, {"op": True}, {"vgate": 3.3},
                                {"mismatch": Mismatch(sigma_g=0.05, sigma_j=0.02, seed=3)},
                                {"model": True, "ron": 30e3}])
def test_streamed_netlist_is_the_in_memory_circuit(kw, model_file):
    kw = {"k": 1e12, "gates": "mos", **kw}
    if kw.pop("model", False):
        kw["gate_model"] = load_model(model_file)
    mine = compile_map(GREY, (2, 3), **kw)
    back = flatten(read_text(text_of(GREY, (2, 3), **kw)))
    assert back.elements == mine.expanded().elements
    assert back.models == mine.models
    assert back == mine.expanded()
    assert not any(e.kind == "R" and e.name != "rclamp" for e in back.elements)


def test_gates_open_only_between_equal_intensities():
    c = compile_map(GREY, (2, 3), k=1e12, gates="mos")
    g = gates_of(c)
    assert len(g) == 3 * 3 + 2 * 4
    lines = {name: e.nodes[1] for name, e in g.items()}
    assert lines["mh0_0"] == "gon"  # 1.0 - 1.0
    assert lines["mh0_1"] == lines["mh0_2"] == "goff"  # 1.0 - 0.0, 0.0 - 0.6
    assert lines["mv0_1"] == "goff"  # 1.0 - 0.3: a grey difference blocks the gate
    assert lines["mh2_0"] == lines["mv1_3"] == "gon"
    assert {e.nodes[3] for e in g.values()} == {"0"}
    src = {e.name: (e.nodes, e.value) for e in c.elements if e.kind == "V"}
    assert src == {"vgon": (("gon", "0"), DEFAULT_VGATE), "vgoff": (("goff", "0"), 0.0)}
    # k = 0: no template difference, every gate open
    assert {e.nodes[1] for e in gates_of(compile_map(GREY, (2, 3), k=0, gates="mos")).values()} \
        == {"gon"}


def on_conductance(design, length, v):
    """dI_D/dV_DS at V_DS = 0, V_S = V_D = v, V_B = 0, with the engine's device equations."""
    return design.conductance(length, v)


@pytest.mark.parametrize("model, vgate", [(None, DEFAULT_VGATE), (None, 3.3), ("ld", 4.0)])
def test_on_conductance_at_v_low_is_g(model, vgate, model_file):
    m = load_model(model_file) if model else None
    d = gate_design(PARAMS, vgate, m)
    assert d.v_size == PARAMS.stable_states(PARAMS.ib)[0]
    for ron in (40e3, 25e3, 61e3):
        g = on_conductance(d, float(d.lengths(ron)), d.v_size)
        assert g == pytest.approx(1 / ron, rel=1e-6)
    # the body effect: higher up the swing an open gate conducts less, but still conducts
    vh = PARAMS.stable_states(PARAMS.ib)[1]
    assert 0 < on_conductance(d, float(d.lengths(40e3)), vh) < 1 / 40e3


def test_mismatched_gates_are_sized_for_their_own_on_resistance():
    mm = Mismatch(sigma_g=0.1, seed=5)
    c = compile_map(GREY, (2, 3), k=0, gates="mos", mismatch=mm)
    spec_cells = mm.draw(GREY.shape)
    rh, _ = gate_resistances(GREY.intensity, 40e3, 0.0,
                             (spec_cells.gh_scale, spec_cells.gv_scale))
    d = gate_design(PARAMS)
    length = dict(gates_of(c)["mh1_2"].params)["l"]
    assert on_conductance(d, length, d.v_size) == pytest.approx(1 / rh[1, 2], rel=1e-6)


def test_chain_with_mos_gates():
    d = gate_design(PARAMS)
    c = strip_circuit(PARAMS, PARAMS.ib, cols=5, gates=d)
    kinds = sorted(e.kind for e in c.elements)
    assert kinds.count("M") == 4 and "R" not in kinds and kinds.count("V") == 1
    assert set(c.models) == {d.model.name}


def test_program_lines_leave_the_sweeps_and_the_solve_is_exact():
    """The gate lines' nodes and branch currents are pinned: the sweeps see the cell grid
    (red-black), and the solve equals a sparse LU solve of the whole Jacobian."""
    import scipy.sparse.linalg as sla

    from cnnpath.mna.dominant import DominantJacobian
    from cnnpath.mna.system import System

    c = compile_map(from_ascii(ROOM8), (0, 0), gates="mos")
    system = System(c)
    dom = DominantJacobian(system)
    assert dom.red_black and len(dom.perm) == system.n - 4  # gon, goff and their branches
    rng = np.random.default_rng(2)
    x = np.append(rng.uniform(0.9, 1.8, system.n), 0.0)
    x[system.node_index["gon"]], x[system.node_index["goff"]] = DEFAULT_VGATE, 0.0
    system.start_transient(x[:-1])
    _, ders = system.nonlinear(x)
    jnl = system.nl_jacobian(ders)
    jl = system.g_data + 1e9 * system.c_data  # backward Euler at 1 ns
    assert dom.setup(jl, jl[system.diag_slots] + jnl.diag, jnl, "k", system.nl_offdiag) \
        is not None
    F = rng.standard_normal(system.n) * 1e-6
    y = dom.solve(F, 5.0)
    ref = sla.spsolve(system.matrix(jl + jnl.data).tocsc(), F)
    np.testing.assert_allclose(y, ref, rtol=1e-9, atol=1e-15 * np.abs(ref).max())


@pytest.mark.ngspice
@pytest.mark.parametrize("front", [None, "1"])
def test_compiled_mos_array_crossings_match_ngspice(tmp_path, ngspice, monkeypatch, front):
    """The 8 x 8 MOS array against ngspice, with the full sweeps and with the front at any
    size (``CNNPATH_FRONT=1``: the budget over the swept cell nodes, tests/mna/test_front_mos.py)."""
    if front is None:
        monkeypatch.delenv("CNNPATH_FRONT", raising=False)
    else:
        monkeypatch.setenv("CNNPATH_FRONT", front)
    m = from_ascii(ROOM8)
    net = tmp_path / "m8.cir"
    net.write_text(text_of(m, (0, 0), gates="mos", tstop=800e-9))
    run_ngspice(ngspice, net, tmp_path / "ng.raw", timeout=300)
    c = read_text(net.read_text())
    sim = Simulator(flatten(c))
    res = sim.tran(c.tran.tstep, c.tran.tstop, uic=True)
    assert res.stats["factorizations"] == 0  # the sweeps solve every step
    got = Waves.from_result(sim, res)
    r = compare(Waves.from_raw(tmp_path / "ng.raw"), got)
    # every free cell, and the open program line gon (above 1.2 V from the start)
    assert r["crossed"] == int(m.free.sum()) + 1 and not r["mismatch"]
    assert r["worst_ratio"] <= 1.0, r
    assert (sim.totals["front_solves"] > 0) == (front == "1")


def test_solve_one_wave_with_mos_gates_follows_bfs():
    m = from_ascii(ROOM8)
    res = solve(m, (7, 7), [(0, 0)], mode="one-wave", gates={"gates": "mos"})
    assert res.reached and res.steps == res.bfs_optimum == 14


def test_hardware_mode_with_mos_gates_on_a_static_map():
    m = from_ascii("....\n.#..\n....\n")
    res = solve(m, (2, 3), [(0, 0)], mode="hardware", gates={"gates": "mos"})
    assert res.reached and res.steps == res.bfs_optimum == 5 and res.reset == "physical"


def test_a_chip_with_shared_program_lines_is_not_reprogrammed():
    from cnnpath.flows.controller import Chip

    a = from_ascii("....\n....\n....\n")
    chip = Chip(a, [(0, 0)], reset="ideal", gates={"gates": "mos"})
    assert chip.program(a) == 0
    with pytest.raises(CnnpathError, match="shared program lines"):
        chip.program(from_ascii("....\n.#..\n....\n"))


def test_vgate_below_threshold_is_refused():
    with pytest.raises(CnnpathError, match="does not turn the gates on at V_L"):
        compile_map(GREY, (2, 3), k=1e12, gates="mos", vgate=1.5)
    with pytest.raises(CnnpathError, match="at V_H"):
        compile_map(GREY, (2, 3), k=1e12, gates="mos", vgate=2.5)


def test_cli_compile_gates_mos(tmp_path, model_file):
    (tmp_path / "m.txt").write_text("...\n.#.\n...\n")
    out = tmp_path / "m.cir"
    r = CliRunner().invoke(cli, ["compile", str(tmp_path / "m.txt"), "--target", "0,0", "-o",
                                 str(out), "--gates", "mos", "--vgate", "4", "--model",
                                 str(model_file)])
    assert r.exit_code == 0, r.output
    c = read_text(out.read_text())
    assert set(c.models) == {"gate2"} and c.models["gate2"] == load_model(model_file)
    assert {e.value for e in c.elements if e.name == "vgon"} == {4.0}


def test_cli_speed_with_mos_gates_is_slower_than_resistors():
    import json

    runs = [CliRunner().invoke(cli, ["speed", "--ib", "22u", "--tstep", "0.5n", "--json", "-"]
                               + extra) for extra in ([], ["--gates", "mos"])]
    assert all(r.exit_code == 0 for r in runs), runs[1].output
    res, mos = (json.loads(r.output) for r in runs)
    assert mos["gates"] == "mos" and "gates" not in res
    assert mos["points"][0]["tp"] > res["points"][0]["tp"]
