"""SPICE writer: exact round trip through the reader, atomic files, ngspice accepts the text."""

import math
import os
import subprocess

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cnnpath.netlist.errors import NetlistError
from cnnpath.netlist.expr import fold
from cnnpath.netlist.flatten import flatten
from cnnpath.netlist.model import Circuit, Element, Pulse, Pwl, Subckt, Tran
from cnnpath.netlist.reader import read_file, read_text
from cnnpath.netlist.writer import write_file, write_text
from test_expr import ast_of

# ------------------------------------------------------------- random circuits

floats = st.floats(allow_nan=False, allow_infinity=False)
small = st.floats(min_value=-1e3, max_value=1e3, allow_nan=False)
positive = st.floats(min_value=1e-30, max_value=1e3, allow_nan=False)
NODES = ["0", "a", "b", "n1", "n2_3", "x.y"]
PARAMS = ["p1", "gain", "rv", "w_2"]


def canonical(draw, ast_strategy, keep):
    """An AST as the reader leaves it: constants folded, only ``keep`` params remain."""
    while True:
        a = draw(ast_strategy)
        try:
            return fold(a, {}, keep)
        except NetlistError:
            continue  # e.g. a constant division by zero: draw again


@st.composite
def values(draw, keep):
    """A float, or (with subckt params ``keep``) a folded expression of them."""
    if keep and draw(st.booleans()):
        leaves = st.one_of(small.map(lambda x: ("num", x)),
                           st.sampled_from(sorted(keep)).map(lambda p: ("param", p)))
        v = canonical(draw, ast_of(leaves, small, 6), frozenset(keep))
        return v[1] if v[0] == "num" else v
    return draw(floats)


waves = st.one_of(
    st.none(),
    st.builds(Pulse, floats, floats, floats, floats, floats, floats, floats,
              st.none() | floats),
    st.lists(floats, min_size=1, max_size=5, unique=True).flatmap(
        lambda ts: st.lists(floats, min_size=len(ts), max_size=len(ts)).map(
            lambda vs: Pwl(tuple(zip(sorted(ts), vs))))),
)


@st.composite
def elements(draw, nodes, keep, subckts):
    """A list of elements of every kind over ``nodes`` (X only of ``subckts``)."""
    kinds = "RCGIVB" + ("X" if subckts else "")
    out = []
    for i, kind in enumerate(draw(st.lists(st.sampled_from(kinds), max_size=7))):
        name = f"{kind.lower()}{i}"
        node = st.sampled_from(nodes)
        if kind in "RC":
            out.append(Element(name, kind, (draw(node), draw(node)), draw(values(keep))))
        elif kind == "G":
            out.append(Element(name, kind, tuple(draw(node) for _ in range(4)),
                               draw(values(keep))))
        elif kind in "IV":
            out.append(Element(name, kind, (draw(node), draw(node)), draw(floats),
                               wave=draw(waves)))
        elif kind == "B":
            leaves = [small.map(lambda x: ("num", x)), node.map(lambda n: ("v", n)),
                      st.tuples(node, node).map(lambda t: ("v",) + t)]
            if keep:
                leaves.append(st.sampled_from(sorted(keep)).map(lambda p: ("param", p)))
            ex = canonical(draw, ast_of(st.one_of(leaves), small, 6), frozenset(keep))
            out.append(Element(name, "B", (draw(node), draw(node)), expr=ex,
                               btype=draw(st.sampled_from("IV"))))
        else:
            sub = draw(st.sampled_from(subckts))
            names = [k for k, _ in sub.params]
            chosen = draw(st.lists(st.sampled_from(names), unique=True)) if names else []
            out.append(Element(name, "X", tuple(draw(node) for _ in sub.ports),
                               subckt=sub.name,
                               params=tuple((k, draw(values(keep))) for k in chosen)))
    return tuple(out)


@st.composite
def subckt(draw, index, earlier):
    ports = tuple(draw(st.lists(st.sampled_from(NODES[1:]), min_size=1, max_size=3,
                                unique=True)))
    names = draw(st.lists(st.sampled_from(PARAMS), unique=True, max_size=3))
    defaults = []
    for j, k in enumerate(names):
        defaults.append((k, draw(values(set(names[:j])))))
    body = draw(elements(list(ports) + ["0", "m", "q.r"], set(names), earlier))
    return Subckt(f"s{index}", ports, body, tuple(defaults))


options = st.fixed_dictionaries({}, optional={
    "reltol": positive, "abstol": positive, "vntol": positive, "chgtol": positive,
    "trtol": positive, "gmin": positive, "itl4": st.integers(1, 1000),
    "maxord": st.integers(1, 2), "method": st.sampled_from(["trap", "gear"]),
    "klu": st.just(True), "sparse": st.just(True)})
trans = st.none() | st.builds(Tran, floats, floats, floats, st.none() | floats, st.booleans())
titles = st.text(st.characters(min_codepoint=32, max_codepoint=126), max_size=30).map(
    str.strip)


@st.composite
def circuits(draw):
    subs = []
    for i in range(draw(st.integers(0, 2))):
        subs.append(draw(subckt(i, list(subs))))
    return Circuit(
        title=draw(titles),
        elements=draw(elements(NODES, set(), subs)),
        subckts={s.name: s for s in subs},
        params=draw(st.dictionaries(st.sampled_from(PARAMS), floats)),
        tran=draw(trans),
        options=draw(options),
        ic=draw(st.dictionaries(st.sampled_from(NODES[1:]), floats)),
    )


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(circuits())
def test_read_of_write_is_the_same_circuit(c):
    assert read_text(write_text(c)) == c


# ------------------------------------------------------------- literal checks

def test_layout_of_the_written_text():
    c = read_text("My deck\n.param g=2\n.subckt s a params: k=1\nr1 a 0 {k*g}\n.ends\n"
                  "x1 n s k=3\nv1 n 0 pulse(0 1 1n)\n.ic v(n)=0.5\n.options method=gear\n"
                  ".tran 1n 10n uic\n")
    text = write_text(c)
    assert text.splitlines() == [
        "My deck", ".param g=2", ".subckt s a params: k=1", "r1 a 0 {(k * 2.0)}", ".ends s",
        "x1 n s k=3", "v1 n 0 dc 0 pulse(0 1 1e-09 0 0 0 0)", ".ic v(n)=0.5",
        ".options method=gear", ".tran 1e-09 1e-08 uic", ".end"]


@pytest.mark.parametrize("element, message", [
    (Element("r1", "R", ("a", "0"), math.nan), "non-finite"),
    (Element("r1", "R", ("a b", "0"), 1.0), "node name 'a b'"),
    (Element("q1", "R", ("a", "0"), 1.0), "must start with 'r'"),
    (Element("b1", "B", ("a", "0"), expr=("num", math.inf)), "non-finite"),
])
def test_unwritable_circuits_raise_and_leave_the_file_alone(tmp_path, element, message):
    path = tmp_path / "out.cir"
    path.write_text("old\n")
    with pytest.raises(NetlistError, match=message):
        write_file(Circuit(elements=(element,)), path)
    assert path.read_text() == "old\n"
    assert os.listdir(tmp_path) == ["out.cir"]


def test_write_file_reads_back(tmp_path):
    c = read_text("t\nr1 a 0 1k\n.tran 1n 2n\n")
    write_file(c, tmp_path / "x.cir")
    assert read_file(tmp_path / "x.cir") == c


# ------------------------------------------------------------- ngspice accepts it

LIVE = """writer live check
.param ib=2u
.subckt cell a params: rv=1k k=3
r1 a m {rv*2}
c1 m 0 1p
b1 a 0 i=k*abs(v(a))*1e-7 + pwl(v(a, m), -1, -1u, 0, 0, 2, 1u)
.ends cell
x1 n1 cell rv=2k
x2 n2 cell k={ib*1e6}
i1 0 n1 pulse(0 {ib} 1n 1n 1n 5n 20n)
v1 n3 0 pwl(0 0 1n 1 2n -0.5)
r2 n3 n1 1k
r3 n1 n2 10k
c2 n2 0 0.5p
g1 n2 0 n3 0 1u
.ic v(n1)=0.1
.options reltol=1e-3 method=gear maxord=1
.tran 0.1n 20n uic
"""


def _ascii_raw(path):
    """Variable names and the last point's values of an ngspice ASCII rawfile."""
    lines = path.read_text().splitlines()
    n = int(next(ln for ln in lines if ln.startswith("No. Variables:")).split(":")[1])
    points = int(next(ln for ln in lines if ln.startswith("No. Points:")).split(":")[1])
    start = lines.index("Variables:") + 1
    names = [ln.split("\t")[2] for ln in lines[start:start + n]]
    values = lines.index("Values:") + 1
    last = lines[values + (points - 1) * n: values + points * n]
    numbers = [float(last[0].split()[1])] + [float(v) for v in last[1:]]
    return names, points, dict(zip(names, numbers))


@pytest.mark.ngspice
def test_ngspice_runs_the_written_netlist(tmp_path, ngspice):
    exe = ngspice
    circuit = read_text(LIVE)
    deck = tmp_path / "live.cir"
    write_file(circuit, deck)
    raw = tmp_path / "out.raw"
    env = dict(os.environ, SPICE_ASCIIRAWFILE="1")
    run = subprocess.run([exe, "-b", "-r", str(raw), str(deck)], capture_output=True,
                         text=True, timeout=120, env=env, cwd=tmp_path)
    log = run.stdout + run.stderr
    assert run.returncode == 0, log
    assert "error" not in log.lower(), log
    names, points, last = _ascii_raw(raw)
    assert points > 10
    flat_nodes = {n for e in flatten(circuit).elements for n in e.nodes} - {"0"}
    assert {n[2:-1] for n in names if n.startswith("v(")} == flat_nodes  # same node names
    assert last["time"] == pytest.approx(20e-9)
    assert last["v(n3)"] == pytest.approx(-0.5)  # PWL held after its last point
