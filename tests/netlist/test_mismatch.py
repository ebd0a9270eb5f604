"""Device mismatch: seeded draws, the mismatched netlist, one vectorised cell group, ngspice."""

import io

import numpy as np
import pytest
from click.testing import CliRunner

from cnnpath.devices.cell import load_params
from cnnpath.devices.expression import make_template, pwl_law, pwl_table
from cnnpath.devices.pwl import PwlEvaluator, PwlRows
from cnnpath.flows.cli import main as cli
from cnnpath.flows.solve import solve
from cnnpath.mna import Simulator
from cnnpath.netlist.compile_map import compile_map, law_expr, law_terms, write_map_netlist
from cnnpath.netlist.corners import CORNER_BIAS_4, notches
from cnnpath.netlist.errors import CnnpathError, MapError
from cnnpath.netlist.flatten import flatten
from cnnpath.netlist.maps import from_ascii
from cnnpath.netlist.mismatch import Mismatch, parse_mismatch
from cnnpath.netlist.reader import read_text
from literal_maps import ROOMLET as ROOMLET_TEXT
from ngspice_crossings import assert_engine_agrees, ngspice_crossings

ROOMLET = from_ascii(ROOMLET_TEXT)
SPREAD = dict(sigma_j=0.02, sigma_v=5e-3, sigma_g=0.05, sigma_ib=0.01)


def text(mapdata, target, **kw):
    buf = io.StringIO()
    write_map_netlist(mapdata, target, buf, **kw)
    return buf.getvalue()


# ------------------------------------------------------------------ the model

def test_parse_reads_keys_with_suffixes_and_names_a_bad_key():
    m = parse_mismatch("sigma_j=0.02, sigma_v=5m,sigma_g=0.05,sigma_ib=1%", seed=7)
    assert (m.sigma_j, m.sigma_v, m.sigma_g, m.seed) == (0.02, 0.005, 0.05, 7)
    for bad, word in [("sigma_x=1", "sigma_x"), ("sigma_j=abc", "sigma_j"),
                      ("sigma_j", "sigma_j"), ("sigma_g=-0.1", "sigma_g")]:
        with pytest.raises(MapError, match=word):
            parse_mismatch(bad)


def test_draws_are_reproducible_independent_and_never_change_sign():
    a = Mismatch(sigma_j=0.05, sigma_g=0.1, seed=3).draw((30, 40))
    b = Mismatch(sigma_j=0.05, sigma_g=0.1, seed=3).draw((30, 40))
    c = Mismatch(sigma_j=0.05, sigma_g=0.2, sigma_ib=0.01, seed=3).draw((30, 40))
    d = Mismatch(sigma_j=0.05, sigma_g=0.1, seed=4).draw((30, 40))
    assert np.array_equal(a.j_scale, b.j_scale) and np.array_equal(a.gh_scale, b.gh_scale)
    assert np.array_equal(a.j_scale, c.j_scale)  # another quantity's sigma: same J draws
    assert not np.array_equal(a.j_scale, d.j_scale)
    assert a.gh_scale.shape == (30, 39) and a.gv_scale.shape == (29, 40)
    assert abs(np.std(a.j_scale - 1) - 0.05) < 0.005  # the asked spread (1200 draws)
    wide = Mismatch(sigma_j=1.5, sigma_g=1.5, sigma_ib=1.5, seed=1).draw((50, 50))
    for f in (wide.j_scale, wide.ib_scale, wide.gh_scale, wide.gv_scale):
        assert (f > 0).all()  # truncated: no factor changes sign
    zero = Mismatch(seed=9).draw((4, 5))
    assert (zero.j_scale == 1).all() and (zero.v_shift == 0).all()


def test_sigma_zero_is_exactly_the_nominal_chip():
    assert text(ROOMLET, (0, 0), mismatch=Mismatch(seed=5)) == text(ROOMLET, (0, 0))
    assert compile_map(ROOMLET, (0, 0), mismatch=Mismatch(seed=5)) == compile_map(ROOMLET, (0, 0))


def test_each_cell_law_is_the_nominal_one_scaled_and_shifted():
    p = load_params()
    m = Mismatch(sigma_j=0.03, sigma_v=0.01, seed=2)
    c = compile_map(ROOMLET, (0, 0), mismatch=m)
    d = m.draw(ROOMLET.shape)
    bj = {e.name: e for e in c.expanded().elements if e.kind == "B"}
    v = np.linspace(0.0, 2.0, 41)
    for r, col in [(0, 0), (4, 7), (8, 6)]:
        tpl, _ = make_template(bj[f"b.x{r}_{col}.bj"].expr)
        xs, ys = pwl_table(tpl)
        want = d.j_scale[r, col] * p.J(v - d.v_shift[r, col])
        assert np.allclose(PwlEvaluator(xs, ys)(v)[0], want, rtol=1e-9, atol=1e-15)
    ib = {e.name: e.value for e in c.expanded().elements if e.kind == "I" and e.name.endswith(".ib")}
    corner = p.ib * (1 + CORNER_BIAS_4 * notches(ROOMLET.free))  # sigma_ib 0: the nominal bias
    assert ib == {f"i.x{r}_{col}.ib": corner[r, col] for r, col in np.ndindex(ROOMLET.shape)}


def test_resting_states_solve_each_cell_law():
    p = load_params()
    m = Mismatch(**SPREAD, seed=11)
    c = compile_map(ROOMLET, (0, 0), mismatch=m)
    d = m.draw(ROOMLET.shape)
    for node, vl in list(c.ic.items())[:20]:
        r, col = map(int, node[1:].split("_"))
        ib = p.ib * (1 + CORNER_BIAS_4 * notches(ROOMLET.free)[r, col]) * d.ib_scale[r, col]
        assert d.j_scale[r, col] * p.J(vl - d.v_shift[r, col]) == pytest.approx(ib, rel=1e-9)


def test_a_cell_that_is_no_longer_bistable_is_compiled_from_its_peak():
    """A draw that leaves cells without a low state is compiled, not refused: each such cell
    starts at its law's peak (where the low state vanished), the others at V_L."""
    p = load_params()
    m = Mismatch(sigma_j=0.3, seed=1)
    with pytest.raises(CnnpathError, match=r"cell \d+,\d+ is not bistable"):
        p.stable_states_of(p.ib, m.draw(ROOMLET.shape).j_scale)
    c = compile_map(ROOMLET, (0, 0), mismatch=m, corner_bias=0)  # every bias I_B
    d = m.draw(ROOMLET.shape)
    fires = p.ib / d.j_scale >= p.peak[1]
    assert fires.any() and (~fires).any()
    for node, v in c.ic.items():
        r, col = map(int, node[1:].split("_"))
        want = p.peak[0] if fires[r, col] else p.stable_states_of(p.ib, d.j_scale[r, col])[0]
        assert v == pytest.approx(want, abs=1e-12)


def test_mismatched_netlist_reads_back_into_the_same_circuit():
    m = Mismatch(**SPREAD, seed=7)
    mine = compile_map(ROOMLET, (0, 0), mismatch=m)
    back = flatten(read_text(text(ROOMLET, (0, 0), mismatch=m)))
    assert back == mine.expanded()


# ------------------------------------------------------------------ the engine

def test_cells_of_a_mismatched_chip_are_one_vectorised_group():
    c = flatten(read_text(text(ROOMLET, (0, 0), mismatch=Mismatch(**SPREAD, seed=7))))
    groups = Simulator(c).system.bgroups
    assert [len(g.names) for g in groups] == [ROOMLET.shape[0] * ROOMLET.shape[1]]
    assert isinstance(groups[0]._pwl, PwlRows)


def test_rows_of_laws_evaluate_as_each_law_alone():
    rng = np.random.default_rng(0)
    m, k = 300, 3
    a, b = rng.normal(size=m), rng.normal(size=m)
    c, x = rng.normal(size=(m, k)), rng.uniform(0, 2, size=(m, k))
    rows = PwlRows.from_abs_sums(a, b, c, x)
    for sweep in range(4):  # segments kept between calls, then moved
        v = rng.uniform(-0.5, 2.5, size=m)
        val, slope = rows(v)
        want = a + b * v + (c * np.abs(v[:, None] - x)).sum(axis=1)
        dwant = b + (c * np.sign(v[:, None] - x)).sum(axis=1)
        assert np.allclose(val, want, rtol=1e-12, atol=1e-12)
        assert np.allclose(slope, dwant, rtol=1e-12, atol=1e-12)
    xs = np.sort(rng.uniform(0, 2, size=(m, 5)), axis=1)
    ys = rng.normal(size=(m, 5))
    tables = PwlRows.from_tables(xs, ys)
    v = rng.uniform(-1, 3, size=m)
    got = tables(v)
    for i in range(0, m, 37):
        one = PwlEvaluator(xs[i], ys[i])(v[i:i + 1])
        assert got[0][i] == one[0][0] and got[1][i] == one[1][0]


def test_pwl_law_reads_the_compiler_law_and_pwl_tables():
    p = load_params()
    tpl, _ = make_template(law_expr(law_terms(p), "n1"))
    kind, a, b, terms = pwl_law(tpl)
    assert kind == "abs" and (a, b, terms) == law_terms(p)
    tpl, _ = make_template(("mul", ("num", 2.0), ("pwl", ("v", "a"), ((0.0, 1.0), (1.0, 3.0)))))
    assert pwl_law(tpl) == ("table", (0.0, 1.0), (2.0, 6.0))
    assert pwl_law(make_template(("call", "exp", (("v", "a"),)))[0]) is None


def test_per_cell_pwl_tables_stay_one_group():
    lines = ["per-cell tables"]
    for i in range(50):
        s = 1 + 0.02 * np.sin(i)
        lines += [f"b{i} n{i} 0 I=pwl(V(n{i}), 0,0, 1,{2e-5 * s:.9g}, 2,{1e-6 * s:.9g}, 3,{4e-5 * s:.9g})",
                  f"c{i} n{i} 0 1p", f"i{i} 0 n{i} 1e-5"]
    lines += [".tran 1n 20n uic", ".end"]
    sim = Simulator(flatten(read_text("\n".join(lines) + "\n")))
    assert [len(g.names) for g in sim.system.bgroups] == [50]


# ------------------------------------------------------------------ flows and CLI

def test_solve_with_sigma_zero_equals_the_nominal_solve():
    a = solve([ROOMLET], (8, 0), [(0, 0)], mode="one-wave")
    b = solve([ROOMLET], (8, 0), [(0, 0)], mode="one-wave", mismatch=Mismatch(seed=4))
    assert (a.path, a.hardware_time) == (b.path, b.hardware_time)


def test_mismatched_solves_are_reproducible_and_differ_by_seed():
    runs = [solve([ROOMLET], (8, 0), [(0, 0)], mode="one-wave",
                  mismatch=Mismatch(**SPREAD, seed=s)) for s in (1, 1, 2)]
    assert runs[0].hardware_time == runs[1].hardware_time
    assert runs[0].hardware_time != runs[2].hardware_time
    assert all(r.reached for r in runs)


def test_compile_and_solve_take_mismatch_and_seed(tmp_path):
    out = tmp_path / "chip.cir"
    r = CliRunner().invoke(cli, ["compile", "examples/room.png", "--target", "5,5", "--mismatch",
                                 "sigma_j=0.02,sigma_v=5m,sigma_g=0.05,sigma_ib=0.01",
                                 "--seed", "7", "-o", str(out)])
    assert r.exit_code == 0, r.output
    body = out.read_text()
    assert "seed 7" in body and "cell ibc=" in body
    r = CliRunner().invoke(cli, ["compile", "examples/room.png", "--target", "5,5",
                                 "--mismatch", "sigma_q=1", "-o", str(tmp_path / "x.cir")])
    assert r.exit_code == 2 and "sigma_q" in r.output and not (tmp_path / "x.cir").exists()


@pytest.mark.ngspice
def test_ngspice_agrees_on_a_mismatched_chip(tmp_path):
    m = Mismatch(**SPREAD, seed=7)
    ng = ngspice_crossings(tmp_path, text(ROOMLET, (0, 0), mismatch=m, tstop=1.5e-6))
    c = compile_map(ROOMLET, (0, 0), mismatch=m, tstop=1.5e-6)
    sim = Simulator(c)
    res = sim.tran(c.tran.tstep, c.tran.tstop, crossing_level=1.2, record=False)
    assert len(assert_engine_agrees(ng, sim, res)) == int(ROOMLET.free.sum())
