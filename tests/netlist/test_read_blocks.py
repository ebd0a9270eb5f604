"""Netlists read in columns and flattened into blocks (netlist/columns.py,
netlist/flatten_blocks.py): the same unknowns, groups and waveforms as the element path."""

import io

import numpy as np
import pytest

from cnnpath.mna import Simulator
from cnnpath.netlist import columns
from cnnpath.netlist.compile_map import write_map_netlist
from cnnpath.netlist.errors import NetlistError
from cnnpath.netlist.flatten import flatten
from cnnpath.netlist.maps import from_free
from cnnpath.netlist.mismatch import Mismatch
from cnnpath.netlist.reader import read_text

HAND = """hand-written: instances with internal nodes, nested instances, defaults
.param rr=2k
.subckt inner p q params: ri=1k
r1 p m {ri}
c1 m 0 1p
r2 m q {ri*2}
.ends
.subckt cell a b k=1 s=2 t={k*2}
xa a mid inner ri={k*500}
ci mid 0 {1p*s}
ib 0 a {t*1u}
bj a 0 I={s*1e-5*abs(V(a)-0.9) - k*1e-5 + 2e-6*V(a)}
bk mid 0 I={t*1e-6*abs(V(mid)-0.5)}
rb mid b {rr}
.ends
vin in 0 PULSE(0 1 1n 1n 1n 20n 0)
rin in n0 1k
x0 n0 n1 cell
x1 n1 n2 cell k=2
x2 n2 n3 cell s=3 k=1
x3 n3 0 cell
x4 n3 n4 cell k=2
r9 n4 0 5k
i9 0 n4 PULSE(0 1u 2n 1n 1n 5n 0)
x5 n4 n0 cell k=1 s=2
.tran 0.1n 30n
.end
"""


def read(text, keep_columns):
    """``read_text`` with simple lines in columns (or, not, as ``Element``s)."""
    saved = columns.COLUMNS_FROM
    columns.COLUMNS_FROM = 0 if keep_columns else 10**12
    try:
        return read_text(text)
    finally:
        columns.COLUMNS_FROM = saved


def simulate(circuit):
    flat = flatten(circuit)
    sim = Simulator(flat)
    tran = circuit.tran
    res = sim.tran(tran.tstep, tran.tstop, uic=tran.uic)
    return flat, sim, res


def assert_same_run(text):
    """Column path and element path: equal unknowns, groups (names in order) and waveforms,
    bit for bit. Returns the column path's flat circuit."""
    cols, plain = read(text, True), read(text, False)
    assert cols.blocks and not plain.blocks and cols == plain
    (f1, s1, r1), (f2, s2, r2) = simulate(cols), simulate(plain)
    assert not f2.blocks
    a, b = s1.system, s2.system
    assert list(a.nodes) == list(b.nodes) and a.branch_names == b.branch_names
    for group in ("res", "cap", "isrc", "vsrc"):
        assert list(getattr(a, group).names) == list(getattr(b, group).names)
    assert [list(g.names) for g in a.bgroups] == [list(g.names) for g in b.bgroups]
    np.testing.assert_array_equal(r1.time, r2.time)
    np.testing.assert_array_equal(r1.states, r2.states)
    return f1


@pytest.mark.parametrize("mismatch", [None, Mismatch(sigma_j=0.02, sigma_v=5e-3, sigma_g=0.05,
                                                     sigma_ib=0.01, seed=3)])
def test_a_compiled_netlist_simulates_through_blocks_exactly_as_through_elements(mismatch):
    free = np.ones((9, 9), bool)
    free[4, 1:7] = False
    out = io.StringIO()
    write_map_netlist(from_free(free, "t"), (0, 0), out, tstop=150e-9, mismatch=mismatch)
    text = out.getvalue()
    flat = assert_same_run(text)
    kinds = {b.kind: len(b) for b in flat.blocks}
    assert kinds == {"R": 2 * 9 * 8, "C": 81, "I": 81, "B": 81}
    assert [e.name for e in flat.elements] == ["istim"]  # the pulse stays an element
    law = [b for b in flat.blocks if b.kind == "B"][0]
    assert (law.rows is None) == (mismatch is None)  # mismatched: a law per cell


def test_hand_written_instances_with_internal_and_nested_nodes_match_the_element_path():
    flat = assert_same_run(HAND)
    kinds = {b.kind: len(b) for b in flat.blocks}
    # the body elements of the six instances are in blocks, bj and bk in one law group,
    # but for x5's bias: the wave source i9 comes before it in the group
    assert kinds == {"R": 6 * 3 + 2, "C": 12, "I": 5, "B": 12}
    assert sorted(e.name for e in flat.elements) == ["i.x5.ib", "i9", "vin"]
    # nodes in order of first appearance: vin, rin, then x0's body (xa's r1, r2; rb)
    assert list(flat.block_nodes)[:5] == ["in", "n0", "x0.xa.m", "x0.mid", "n1"]


def test_a_wave_source_before_the_instances_keeps_the_bias_sources_in_order():
    text = HAND.replace("rin in n0 1k", "rin in n0 1k\nipre 0 n0 PULSE(0 1u 1n 1n 1n 3n 0)")
    flat = assert_same_run(text)
    assert not any(b.kind == "I" for b in flat.blocks)  # ipre comes first in the group


def test_subcircuit_bodies_without_blocks_take_the_element_path():
    text = HAND.replace("rb mid b {rr}", "rb mid b {rr}\ngk mid 0 a 0 1u")
    assert [e.name for e in assert_same_run(text).elements if e.kind == "G"] == [
        f"g.x{k}.gk" for k in range(6)]
    text = HAND.replace("ib 0 a {t*1u}", "ib 0 a {t^2*1u}")  # pow: not on arrays
    assert not any(b.kind == "B" for b in assert_same_run(text).blocks)


def test_columns_keep_line_numbers_and_messages_of_errors():
    lines = HAND.splitlines()
    bad = lines.index("x3 n3 0 cell")
    for line, message in [("x3 n3 0 nocell", "unknown subcircuit 'nocell'"),
                          ("x3 n3 0 cell q=1", "has no parameter 'q'"),
                          ("x3 n3 cell", "has 2 port(s), 1 node(s) given"),
                          ("r8 n3 0 zz", "malformed number 'zz'"),
                          ("x0 n3 0 cell", "element x0 defined twice")]:
        text = "\n".join(lines[:bad] + [line] + lines[bad + 1:])
        for keep in (True, False):
            with pytest.raises(NetlistError) as err:
                simulate(read(text, keep))
            assert message in str(err.value) and err.value.line == bad + 1


def test_a_zero_resistor_in_a_block_is_reported_with_its_line():
    text = HAND.replace("r9 n4 0 5k", "r9 n4 0 0")
    for keep in (True, False):
        with pytest.raises(NetlistError) as err:
            simulate(read(text, keep))
        assert "r9 has zero resistance" in str(err.value)


def test_small_netlists_read_into_elements_and_large_ones_into_columns():
    small = read_text(HAND)
    assert not small.blocks and small.element_count == len(small.elements) == 10
    n = columns.COLUMNS_FROM
    big = read_text("big\n" + "\n".join(f"r{k} a{k} a{k + 1} 1k" for k in range(n)) + "\n")
    assert [b.kind for b in big.blocks] == ["R"] and not big.elements
    assert big.block_nodes[:3] == ["a0", "a1", "a2"] and big.element_count == n


def _chain(n, body):
    """A netlist of ``n`` instances of ``cell`` (``body``: its element lines) in a chain."""
    lines = ["instances of one kind mix", ".subckt cell a b params: p=1.5", *body, ".ends",
             "vin n0 0 PULSE(0 1 1n 1n 1n 20n 0)"]
    lines += [f"x{k} n{k} n{k + 1} cell" + (f" p={1.5 + k % 3 * 0.25}" if k % 2 else "")
              for k in range(n)]
    return "\n".join(lines + ["r9 n%d 0 1k" % n, ".tran 0.1n 10n", ".end", ""])


@pytest.mark.parametrize("text", [
    _chain(40, ["r1 a b 1k", "c1 b 0 1p"]),  # no I, no B
    _chain(40, ["r1 a b 1k"]),  # resistors only
    _chain(40, ["r1 a m 1k", "c1 m 0 1p", "r2 m b 2k"]),  # internal nodes, no B
    _chain(40, ["r1 a b 1k", "i1 b 0 1u"]),  # no C
    _chain(40, ["r1 a b 1k", "b1 b 0 I={1m*V(b)*abs(V(b))^(p-1)}"]),  # a kept exponent
    "rc chain\nvin n0 0 PULSE(0 1 1n 1n 1n 20n 0)\n"
    + "".join(f"r{k} n{k} n{k + 1} 1k\nc{k} n{k + 1} 0 1p\n" for k in range(30))
    + ".tran 0.1n 10n\n.end\n",  # no instance, no B
], ids=["rc", "r", "internal", "ri", "power", "plain"])
def test_every_mix_of_element_kinds_takes_the_block_path_as_the_element_path(text):
    assert_same_run(text)


LINES = {  # one line of each kind for position k of a chain n0, n1, ...
    "R": "r{k} n{k} n{j} 1k", "C": "c{k} n{k} 0 1p", "I": "i{k} 0 n{k} 1u",
    "Iw": "iw{k} 0 n{k} pulse(0 1u 1n 1n 1n 5n 20n)", "B": "b{k} n{k} 0 I=1u*V(n{k})*abs(V(n{k}))",
    "G": "g{k} n{k} 0 n{j} 0 1u", "X": "x{k} n{k} n{j} cell", "Xb": "xb{k} n{k} 0 bcell",
}


@pytest.mark.parametrize("kinds", [("R",), ("C", "I"), ("B", "C"), ("G", "R"), ("Iw", "C"), ("X",),
                                   ("Xb",), ("C", "B", "X"), tuple(LINES)], ids="+".join)
def test_large_netlists_of_any_kinds_run_as_on_the_element_path(kinds):
    lines = ["kinds", ".subckt cell a b", "r1 a b 2k", "c1 b 0 1p", ".ends", ".subckt bcell a b",
             "b1 a b I=1u*V(a,b)", "c1 a 0 1p", ".ends", "v1 n0 0 pulse(0 1 1n 1n 1n 5n 20n)",
             "rg n0 0 1k", "rl n300 0 1k"]
    lines += [LINES[kd].format(k=k, j=k + 1) for k in range(300) for kd in kinds]
    text = "\n".join(lines + [".tran 0.5n 3n", ".end", ""])
    runs = []
    for keep_columns in (True, False):
        flat = flatten(read(text, keep_columns))
        sim = Simulator(flat)
        runs.append((list(sim.nodes), sim.tran(0.5e-9, 3e-9, uic=False).states))
    assert runs[0][0] == runs[1][0]
    np.testing.assert_array_equal(runs[0][1], runs[1][1])
