"""SPICE reader: every feature of the subset, and every bad input with its file:line."""

import math
import re

import pytest

from cnnpath.netlist.errors import NetlistError
from cnnpath.netlist.model import Element, Pulse, Pwl, Tran
from cnnpath.netlist.reader import read_file, read_text


def by_name(circuit):
    return {e.name: e for e in circuit.elements}


def test_title_elements_suffixes_and_case(tmp_path):
    path = tmp_path / "a.cir"
    path.write_text("My Title Keeps Case\n"
                    "R1 N1 GND 2.2K\n"
                    "c1 n1 0 10pF\n"
                    "Rbig n1 n2 1MEG\n"
                    "G1 n2 0 n1 0 25uS\n"
                    ".END\n"
                    "r9 never read 1\n")
    c = read_file(path)
    assert c.title == "My Title Keeps Case"
    assert c.source == str(path)
    e = by_name(c)
    assert list(e) == ["r1", "c1", "rbig", "g1"]
    assert e["r1"] == Element("r1", "R", ("n1", "0"), 2200.0)
    assert e["r1"].line == 2
    assert e["c1"].value == pytest.approx(10e-12)
    assert e["rbig"].value == 1e6
    assert e["g1"].nodes == ("n2", "0", "n1", "0") and e["g1"].value == pytest.approx(25e-6)
    assert c.tran is None


def test_comments_and_continuations():
    c = read_text("t\n"
                  "* a comment line\n"
                  "r1 a b 1k ; inline comment\n"
                  "r2 a$b c 2k $ dollar comment after a blank\n"
                  "   * indented comment\n"
                  "r3 a\n"
                  "* comment between a card and its continuation\n"
                  "+ b\n"
                  "+ 3k\n"
                  "\n"
                  "r4 x y 4\n")
    e = by_name(c)
    assert e["r2"].nodes == ("a$b", "c") and e["r2"].value == 2000.0
    assert e["r3"].nodes == ("a", "b") and e["r3"].value == 3000.0 and e["r3"].line == 6
    assert e["r4"].value == 4.0


def test_sources_dc_pulse_pwl_all_spellings():
    c = read_text("t\n"
                  "i1 0 a 21u\n"
                  "i2 0 a DC 1.5m\n"
                  "v1 a 0 PULSE(0 1.8 1n 2n 3n 10n 40n 5)\n"
                  "v2 b 0 pulse 0, 1 1n\n"
                  "v3 c 0 DC 0.5 PWL(0 0 1n 1 2n 0.25)\n"
                  "v4 d 0 pwl 1n 2, 3n 4\n"
                  "i3 d 0 pwl(-1n -1 1n 1)\n")
    e = by_name(c)
    assert e["i1"].value == pytest.approx(21e-6) and e["i1"].wave is None
    assert e["i2"].value == pytest.approx(1.5e-3)
    assert isinstance(e["v1"].wave, Pulse)
    assert list(vars(e["v1"].wave).values()) == pytest.approx([0, 1.8, 1e-9, 2e-9, 3e-9, 10e-9,
                                                               40e-9, 5])
    assert e["v1"].value == 0.0  # no DC given: the wave's value at t=0
    assert e["v2"].wave == Pulse(0.0, 1.0, 1e-9)
    assert e["v3"].value == 0.5 and e["v3"].wave == Pwl(((0.0, 0.0), (1e-9, 1.0), (2e-9, 0.25)))
    assert e["v4"].value == 2.0  # held before the first point
    assert e["i3"].value == pytest.approx(0.0)  # interpolated at t=0


def test_b_sources_with_and_without_braces():
    c = read_text("t\n"
                  ".param g=2\n"
                  "b1 n 0 I=pwl(V(n), 0,0, 1.2,23e-6, 2,5e-6)\n"
                  "b2 n gnd i = {g*abs(v(n)-v(m))}\n"
                  "b3 m 0 V={max(v(n), 0.5)}\n")
    e = by_name(c)
    assert e["b1"].btype == "I"
    assert e["b1"].expr == ("pwl", ("v", "n"), ((0.0, 0.0), (1.2, 23e-6), (2.0, 5e-6)))
    assert e["b2"].nodes == ("n", "0")
    assert e["b2"].expr == ("mul", ("num", 2.0),
                            ("call", "abs", (("sub", ("v", "n"), ("v", "m")),)))
    assert e["b3"].btype == "V" and e["b3"].expr[0] == "call"


def test_params_in_order_and_used_before_their_card():
    c = read_text("t\n"
                  "r1 a 0 {rb*2}\n"
                  ".param ra=1k rb={ra*3}\n"
                  ".param rc=ra+rb\n")
    assert c.params == {"ra": 1000.0, "rb": 3000.0, "rc": 4000.0}
    assert by_name(c)["r1"].value == 6000.0


def test_tran_ic_options_and_notes():
    c = read_text("t\n"
                  ".tran 1n 3u 0 2n UIC\n"
                  ".ic V(n1)=0.97 v(n2) = 1.75\n"
                  ".options reltol=1e-4 abstol=1p vntol=1u chgtol=1e-15 trtol=5 gmin=1e-13\n"
                  "+ itl4=20 method=gear maxord=1 klu frobnicate=3\n"
                  ".option sparse\n"
                  ".print tran v(n1)\n"
                  ".save all\n"
                  ".probe v(n1)\n"
                  ".meas tran t1 when v(n1)=1.2\n"
                  ".control\n"
                  "run\n"
                  "+ continued\n"
                  ".endc\n")
    assert c.tran == Tran(1e-9, 3e-6, 0.0, 2e-9, True)
    assert c.ic == {"n1": 0.97, "n2": 1.75}
    assert c.options == {"reltol": 1e-4, "abstol": 1e-12, "vntol": 1e-6, "chgtol": 1e-15,
                         "trtol": 5.0, "gmin": 1e-13, "itl4": 20, "method": "gear",
                         "maxord": 1, "klu": True, "sparse": True}
    assert c.saves == ("all",)  # read, not skipped: tests/flows/test_outputs.py
    notes = " | ".join(c.notes)
    for word in ("frobnicate", ".print", ".probe", ".meas", ".control"):
        assert word in notes
    assert ".save" not in notes


def test_tran_forms():
    assert read_text("t\n.tran 1n 10n\n").tran == Tran(1e-9, 10e-9)
    assert read_text("t\n.tran 1n 10n 2n\n").tran == Tran(1e-9, 10e-9, 2e-9)


def test_subckt_with_params_overrides_and_nesting():
    c = read_text("t\n"
                  ".param ib=21u\n"
                  ".subckt cell a params: ci=500f k=2\n"
                  "c1 a 0 {ci}\n"
                  "i1 0 a {ib}\n"
                  "r1 a m {k*1k}\n"
                  ".subckt inner p q\n"
                  "r5 p q 1\n"
                  ".ends inner\n"
                  "x2 m a inner\n"
                  ".ends cell\n"
                  "x1 n cell ci=1p\n"
                  "x2 n cell params: k={ib*1e6}\n"
                  "x3 n cell\n")
    cell = c.subckts["cell"]
    assert cell.ports == ("a",) and cell.params == (("ci", 5e-13), ("k", 2.0))
    body = {e.name: e for e in cell.elements}
    assert body["c1"].value == ("param", "ci")
    assert body["i1"].value == pytest.approx(21e-6)  # global params fold inside subckts too
    assert body["r1"].value == ("mul", ("param", "k"), ("num", 1000.0))
    assert body["x2"].subckt == "inner"
    assert "inner" in c.subckts
    e = by_name(c)
    assert e["x1"].params == (("ci", 1e-12),)
    assert e["x2"].params == (("k", pytest.approx(21.0)),)
    assert e["x3"].params == () and e["x3"].nodes == ("n",)


def test_subckt_defaults_may_use_earlier_defaults_and_local_params():
    c = read_text("t\n"
                  ".subckt s a params: w=2 l={w*3}\n"
                  ".param area={w*l}\n"
                  "r1 a 0 {area}\n"
                  ".ends\n")
    s = c.subckts["s"]
    assert [k for k, _ in s.params] == ["w", "l", "area"]
    assert s.params[1][1] == ("mul", ("param", "w"), ("num", 3.0))


def test_an_80x80_grid_netlist_reads_completely():
    lines = ["grid", ".subckt cell a", "c1 a 0 500f", "i1 0 a 21u",
             "b1 a 0 i=pwl(v(a), 0, 0, 1.2, 23u, 2, 5u)", ".ends cell"]
    n = 80
    lines += [f"x{r}_{c} n{r}_{c} cell" for r in range(n) for c in range(n)]
    lines += [f"rh{r}_{c} n{r}_{c} n{r}_{c + 1} 40k" for r in range(n) for c in range(n - 1)]
    lines += [f"rv{r}_{c} n{r}_{c} n{r + 1}_{c} 40k" for r in range(n - 1) for c in range(n)]
    c = read_text("\n".join(lines))
    assert c.element_count == 6400 + 12640  # held in columns (netlist/columns.py)
    assert c.expanded().elements[-1] == Element("rv78_79", "R", ("n78_79", "n79_79"), 40e3)


# ------------------------------------------------------------- bad input, with file:line

BAD = [
    ("q1 a b c 1\n", 2, "unknown element type 'q'"),
    ("r1 a b 1x2\n", 2, "malformed number '1x2'"),
    ("r1 a b 1..2\n", 2, "malformed number"),
    ("r1 a 1k\n", 2, "r1: expected 2 nodes and a value"),
    ("r1 a b 1k 2k\n", 2, "r1: unexpected '2k'"),
    ("g1 a b c 1m\n", 2, "g1: expected 4 nodes"),
    ("v1 a\n", 2, "v1: expected 2 nodes"),
    ("b1 a 0\n", 2, "b1: expected 2 nodes and I=expression"),
    ("b1 a 0 q=v(a)\n", 2, "b1: expected 2 nodes and I=expression"),
    ("x1 a b nosuch\n", 2, "x1: unknown subcircuit 'nosuch'"),
    ("r0 a 0 1\n.subckt s a b\nr1 a b 1\n", 3, "unclosed .subckt s"),
    ("r0 a 0 1\n.ends\n", 3, ".ends without .subckt"),
    (".subckt s a\nr1 a 0 1\n.ends t\n", 4, ".ends t closes .subckt s"),
    (".subckt s a\nx1 a s\n.ends\n", 3, "x1: recursive subcircuit"),
    (".subckt s a\nx1 a t\n.ends\n.subckt t a\nx9 a s\n.ends\n", 6, "x9: recursive subcircuit"),
    ("v1 a 0 pwl(0 0 1n 1 1n 2)\n", 2, "PWL times must be strictly increasing"),
    ("v1 a 0 pwl(0 0 1n)\n", 2, "PWL needs time-value pairs"),
    ("v1 a 0 pulse(1)\n", 2, "PULSE takes 2 to 8"),
    ("b1 a 0 i=pwl(v(a), 1, 0, 0, 1)\n", 2, "pwl\\(\\) abscissas must be strictly increasing"),
    ("b1 a 0 i=tanh(v(a))\n", 2, "unknown function 'tanh'"),
    ("r1 a 0 {nosuch*2}\n", 2, "unknown parameter 'nosuch'"),
    (".param a=1 b={a+c}\n", 2, "unknown parameter 'c'"),
    (".subckt s a b\nr1 a b 1\n.ends\nx1 n s\n", 5, "x1: subcircuit s has 2 port\\(s\\), 1 node"),
    (".subckt s a params: k=1\nr1 a 0 {k}\n.ends\nx1 n s j=2\n", 5, "has no parameter 'j'"),
    ("r1 a 0 {v(a)}\n", 2, "only B sources may use node voltages"),
    ("r1 a 0 1\nr1 b 0 2\n", 3, "element r1 defined twice"),
    (".subckt s a\n.ends\n.subckt s b\n.ends\n", 4, "subcircuit 's' defined twice"),
    (".tran 1n\n", 2, ".tran needs TSTEP TSTOP"),
    (".ic n1=3\n", 2, ".ic expects v\\(node\\)=value"),
    (".model d1 d\n", 2, r"\.model d1: type .d. is not supported \(NMOS or PMOS\)"),
    (".include other.cir\n", 2, "unsupported control line .include"),
    ("+ r1 a b 1\n", 2, "continuation line with nothing to continue"),
    (".control\nrun\n", 2, "unclosed .control"),
    (".subckt s a\n.tran 1n 2n\n.ends\n", 3, ".tran is not allowed inside .subckt s"),
    (".param 1a=2\n", 2, "bad parameter name '1a'"),
    ("x1 a s k=\n", 2, "expected name=value"),
]


@pytest.mark.parametrize("body, line, message", BAD)
def test_bad_input_names_file_and_line(tmp_path, body, line, message):
    path = tmp_path / "bad.cir"
    path.write_text("title\n" + body)
    with pytest.raises(NetlistError) as info:
        read_file(path)
    text = str(info.value)
    assert text.startswith(f"{path}:{line}: "), text
    assert re.search(message, text), text


def test_missing_and_unreadable_files_name_the_file(tmp_path):
    missing = tmp_path / "nope.cir"
    with pytest.raises(NetlistError, match=re.escape(str(missing))):
        read_file(missing)
    with pytest.raises(NetlistError, match=re.escape(str(tmp_path))):
        read_file(tmp_path)  # a directory


def test_read_text_names_its_source():
    with pytest.raises(NetlistError, match=r"^deck\.cir:3: "):
        read_text("t\nr1 a 0 1\nr2 a\n", source="deck.cir")


def test_latin1_file_with_micro_sign(tmp_path):
    path = tmp_path / "u.cir"
    path.write_bytes("t\ni1 0 a 21\u00b5\n".encode("latin-1"))
    assert read_file(path).elements[0].value == pytest.approx(21e-6)


def test_braces_inside_a_b_expression_are_deleted_as_ngspice_deletes_them():
    c = read_text("t\n.param is=1e-3 vt=0.5 a=-2 b=2\nva a 0 1\n"
                  "b1 x 0 I={is}*(exp(V(a)/{vt})-1)\nb2 y 0 V={a+b}*2\n.end\n")
    from cnnpath.netlist.expr import evaluate
    b1, b2 = (e for e in c.elements if e.kind == "B")
    assert evaluate(b1.expr, voltages={"a": 1.0}) == pytest.approx(1e-3 * (math.e ** 2 - 1))
    assert evaluate(b2.expr) == 2.0  # a+b*2, as ngspice 39 computes it


@pytest.mark.parametrize("card, dc", [
    ("v1 a 0 ac 1", 0.0), ("v1 a 0 AC 1 0", 0.0), ("v1 a 0 DC 0 AC 1", 0.0),
    ("v1 a 0 dc 2 ac 1 pulse(0 1 1n)", 2.0), ("v1 a 0 ac 1 90 dc 3", 3.0),
    ("i1 a 0 1m ac 1", 1e-3), ("v1 a 0 ac {2} 3 dc 1", 1.0),
])
def test_ac_on_a_source_is_accepted_and_ignored(card, dc):
    c = read_text(f"t\n{card}\nr1 a 0 1k\n.end\n")
    assert c.elements[0].value == dc


def test_options_as_ngspice_39_reads_them():
    c = read_text("t\nr1 a 0 1\n.OPT RELTOL=1e-4 Klu vntol = 2u\n.option itl4=20.5 foo=3 bar\n"
                  ".options reltol=abc method=euler abstol\n.end\n")
    assert c.options == {"reltol": 1e-4, "klu": True, "vntol": 2e-6, "itl4": 21}
    notes = " | ".join(c.notes)
    for shown in ("foo=3 ignored (not supported)", "bar ignored (not supported)",
                  "reltol=abc ignored (bad value", "method=euler ignored (bad value",
                  "abstol ignored (bad value"):
        assert shown in notes
