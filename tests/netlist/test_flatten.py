"""Flattening: ngspice element and node names, parameter resolution, templates."""

import pytest

from cnnpath.netlist.errors import NetlistError
from cnnpath.netlist.flatten import _Flattener, flatten
from cnnpath.netlist.model import Circuit, Element, Subckt
from cnnpath.netlist.reader import read_text

NESTED = """nested
.param g=10 k=5
.subckt inner p q params: k=1
r5 p m {k*g}
c1 m 0 1p
b1 q 0 i=k*v(p, m)
.ends inner
.subckt outer a params: k=2 j={k*3}
x2 a b inner k={j}
ci b 0 {k*1f}
.ends outer
x1 n1 outer
x3_4 n2 outer k=7
r1 n1 n2 {k}
"""


def flat(text):
    return {e.name: e for e in flatten(read_text(text)).elements}


def test_names_nodes_and_ground_follow_ngspice():
    e = flat(NESTED)
    assert set(e) == {"r.x1.x2.r5", "c.x1.x2.c1", "b.x1.x2.b1", "c.x1.ci",
                      "r.x3_4.x2.r5", "c.x3_4.x2.c1", "b.x3_4.x2.b1", "c.x3_4.ci", "r1"}
    assert e["r.x1.x2.r5"].nodes == ("n1", "x1.x2.m")
    assert e["c.x1.x2.c1"].nodes == ("x1.x2.m", "0")
    assert e["b.x1.x2.b1"].nodes == ("x1.b", "0")
    assert e["b.x1.x2.b1"].expr[2] == ("v", "n1", "x1.x2.m")
    assert e["c.x3_4.ci"].nodes == ("x3_4.b", "0")
    assert all(el.kind != "X" for el in e.values())


def test_params_resolve_override_then_default_then_global():
    e = flat(NESTED)
    # x1: outer k=2 (default beats global k=5), j=6 -> inner k=6: r5 = 6*g(10)
    assert e["r.x1.x2.r5"].value == 60.0
    assert e["c.x1.ci"].value == pytest.approx(2e-15)
    assert e["b.x1.x2.b1"].expr[1] == ("num", 6.0)
    # x3_4: k=7 overrides, j = 21 follows it
    assert e["r.x3_4.x2.r5"].value == 210.0
    assert e["c.x3_4.ci"].value == pytest.approx(7e-15)
    assert e["r1"].value == 5.0  # top level sees the global k


def test_flat_result_keeps_the_rest_of_the_circuit():
    c = read_text(NESTED + ".tran 1n 2n\n.ic v(n1)=1\n.options reltol=1e-4\n")
    f = flatten(c)
    assert f.subckts == {} and f.tran == c.tran and f.ic == c.ic and f.options == c.options
    assert f.params == c.params and f.title == c.title


def test_one_template_per_distinct_parameter_set():
    lines = ["t", ".subckt cell a params: w=1", "r1 a m {w}", "c1 m 0 1p", ".ends"]
    lines += [f"x{i} n{i} cell" for i in range(50)]
    lines += [f"y{i} n{i} cell w=2" for i in range(50)]
    c = read_text("\n".join(lines).replace("\ny", "\nx_"))
    fl = _Flattener(c)
    out = fl.run()
    assert len(out.elements) == 200
    assert len(fl.templates) == 2
    values = {e.name: e.value for e in out.elements}
    assert values["r.x0.r1"] == 1.0 and values["r.x_7.r1"] == 2.0


def test_flatten_of_a_flat_circuit_is_identity():
    c = read_text("t\nr1 a 0 1k\nb1 a 0 i=2*v(a)\n")
    assert flatten(c) == c


def test_flatten_resolves_a_programmatic_circuit_and_reports_errors():
    sub = Subckt("s", ("a",), (Element("r1", "R", ("a", "0"), ("param", "w"), line=7),),
                 (("w", ("param", "nosuch")),))
    c = Circuit(elements=(Element("x1", "X", ("n",), subckt="s", line=3),),
                subckts={"s": sub}, source="prog")
    with pytest.raises(NetlistError, match=r"^prog:3: unknown parameter 'nosuch'"):
        flatten(c)
    c2 = Circuit(elements=(Element("x1", "X", ("n", "m"), subckt="s", line=4),),
                 subckts={"s": sub}, source="prog")
    with pytest.raises(NetlistError, match=r"^prog:4: x1: subcircuit s has 1 port"):
        flatten(c2)
    ok = Circuit(elements=(Element("x1", "X", ("n",), subckt="s", params=(("w", 3.0),)),),
                 subckts={"s": sub}, params={"g": 1.0})
    assert flatten(ok).elements == (Element("r.x1.r1", "R", ("n", "0"), 3.0),)
