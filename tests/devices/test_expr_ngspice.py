"""Every operator and function of the expression language against the installed ngspice.

One netlist holds many ``B_k y 0 V=<expr>`` sources, each at a few operating points (inputs
``x``, ``w`` held by DC sources), and ``.param`` values shown through V sources. ngspice's
operating point gives the values, its AC analysis (1 V on ``x`` or on ``w``) the derivatives
it loads into the Jacobian; cnnpath's reader and vectorised B evaluator must give the same.
"""

import subprocess

import numpy as np
import pytest

from cnnpath.devices.bsource import group_bsources
from cnnpath.devices.expression import make_template
from cnnpath.netlist.reader import read_text

pytestmark = pytest.mark.ngspice

#: B expressions in @x and @w (node names); each is finite (value and derivative) at x = w = 0, where
#: ngspice's first Newton iteration evaluates it.
B_EXPRESSIONS = [
    "v(@x)", "-v(@x)", "+v(@x)*2", "v(@x)+v(@w)", "v(@x)-v(@w)", "v(@x)*v(@w)",
    "v(@x)/v(@w)", "v(@x)/(v(@w)-10)", "8/(v(@x)+4)/2", "v(@x,@w)", "v(@x,@w)^2",
    "v(@x)^3", "v(@x)**3", "v(@x)^2", "v(@x)^1.5", "1e-4*v(@x)^3", "-1e-4*v(@x)^3",
    "(v(@x)-5)^-1.5", "(v(@x)-5)^(-2)", "(v(@x)-5)^(1/3)", "v(@x)^v(@w)",
    "v(@w)^v(@x)", "2^v(@x)", "2^3^v(@w)", "v(@x)^2^1.5", "-v(@x)^2", "2*-v(@x)^2",
    "2^-v(@x)", "-2^2*v(@x)", "abs(v(@x))", "abs(v(@x)-1)*v(@w)", "exp(v(@x)/2)",
    "exp(v(@x))*v(@w)", "sqrt(v(@x)+5)", "sqrt(v(@x)*v(@x)+1)", "min(v(@x),v(@w))",
    "max(v(@x),v(@w))", "min(v(@x),1)", "max(1,v(@x))",
    "pwl(v(@x), -2,1, 0,-1, 1,3)", "pwl(v(@x)*v(@w), -1,0, 1,2)",
    "{p2}*v(@x)+{p3}", "{p2}+v(@x)*{p3}",
    # an operation as exponent keeps ngspice's general derivative, also at x = 0
    "v(@x)*abs(v(@x))^({p3}-2.5)", "v(@x)^({p2}-1)", "v(@x)^(0.5+0)", "abs(v(@x))^(1/2)",
    "v(@x)^0", "v(@x)^(0)", "v(@x)^({p2}-2)",
]

#: (x, w) operating points: both signs, ties (x = w, x at 1), pwl breakpoints (x = 0, 1).
POINTS = [(-3.0, 2.0), (-2.0, 3.0), (-1.5, -0.75), (-0.5, 1.5), (0.0, 1.5), (1.0, 1.0),
          (1.0, -2.0), (2.5, 0.5), (3.5, -1.25)]

#: .param expressions (numparam): precedence, associativity, signs, functions.
PARAM_EXPRESSIONS = [
    "2^3^2", "2**3**2", "-2^2", "2*-3^2", "(-2)^3", "(-8)^(1/3)", "2**-1", "2^-2", "0^0",
    "-2*3+1", "8/2/2", "1-2-3", "+3 - -2", "abs(-3)", "sqrt(4)", "exp(1)", "min(2,3)",
    "max(2,3)", "(1+2)*3^2", "p2*-3", "-p2^2", "p2^p3", "(-p2)^p3",
]


def netlist_text():
    lines = ["expressions of cnnpath against ngspice", ".param p2=2 p3=3"]
    for j, (x, w) in enumerate(POINTS):
        for s, (ax, aw) in (("a", (1, 0)), ("b", (0, 1))):
            lines += [f"vx{s}{j} x{s}{j} 0 dc {x!r} ac {ax}",
                      f"vw{s}{j} w{s}{j} 0 dc {w!r} ac {aw}"]
    for k, e in enumerate(B_EXPRESSIONS):
        for j in range(len(POINTS)):
            for s in "ab":
                text = e.replace("@x", f"x{s}{j}").replace("@w", f"w{s}{j}")
                lines.append(f"b{k}_{s}{j} y{k}_{s}{j} 0 V={text}")
    for k, e in enumerate(PARAM_EXPRESSIONS):
        lines += [f".param q{k}={{{e}}}", f"vq{k} q{k} 0 {{q{k}}}"]
    lines += [".control", "set filetype=ascii", "op", "write op.raw", "ac lin 1 1 1",
              "write ac.raw", ".endc", ".end", ""]
    return "\n".join(lines)


def read_ascii_raw(path):
    """Name -> value (float, or complex for an AC plot) of a one-point ASCII rawfile."""
    text = path.read_text()
    head, _, values = text.partition("Values:\n")
    names = []
    lines = head.split("\n")
    start = lines.index("Variables:") + 1
    count = int(next(ln for ln in lines if ln.startswith("No. Variables:")).split(":")[1])
    names = [lines[start + i].split()[1].lower() for i in range(count)]
    fields = values.split()[1:]  # the point index first
    out = {}
    for name, f in zip(names, fields):
        if "," in f:
            re_, im = f.split(",")
            out[name] = complex(float(re_), float(im))
        else:
            out[name] = float(f)
    return out


@pytest.fixture(scope="module")
def ngspice_values(ngspice, tmp_path_factory):
    d = tmp_path_factory.mktemp("expr")
    deck = d / "exprs.cir"
    deck.write_text(netlist_text())
    p = subprocess.run([ngspice, "-b", str(deck)], capture_output=True, text=True, cwd=d,
                       timeout=300)
    assert (d / "ac.raw").exists(), p.stdout[-2000:] + p.stderr[-2000:]
    return read_ascii_raw(d / "op.raw"), read_ascii_raw(d / "ac.raw")


def cnnpath_b(circuit, name, x, w):
    """Value and (d/dx, d/dw) of B source ``name`` as the engine evaluates it (its group:
    an exact PWL table for a one-input piecewise-linear expression, else the evaluator)."""
    el = next(e for e in circuit.elements if e.name == name)
    _, nodes = make_template(el.expr)
    (group,) = group_bsources([el], lambda n: nodes.index(n) if n in nodes else -1)
    x_ext = np.array([x if n.startswith("x") else w for n in nodes] + [0.0])
    val, der = group.eval(x_ext)
    slopes = {"x": 0.0, "w": 0.0}
    for n, dn in zip(nodes, der[0]):
        slopes[n[0]] += float(dn)
    return float(val[0]), slopes


#: (expression, x) where the engine knowingly differs in the derivative only: a one-input
#: piecewise-linear expression becomes an exact PWL table, whose slope exactly at a kink is
#: the right-hand one; ngspice takes abs()' = sgn(0) = 0 there (docs/netlist.md).
KNOWN_KINK = {("abs(v(@x))", 0.0): 1.0}


def close(a, b):
    """Equal within ngspice's reading of B-source literals (11 significant digits) and the
    rounding of its solved inputs (a sum that cancels to 0 may come out as 4e-16)."""
    return abs(a - b) <= 1e-9 * max(abs(a), abs(b)) + 1e-12


@pytest.mark.parametrize("k", range(len(B_EXPRESSIONS)),
                         ids=lambda k: B_EXPRESSIONS[k].replace("@", ""))
def test_b_expression_value_and_derivative_match_ngspice(k, ngspice_values):
    op, ac = ngspice_values
    circuit = read_text(netlist_text())
    bad = []
    for j, (x, w) in enumerate(POINTS):
        for s, wrt in (("a", "x"), ("b", "w")):
            val, slopes = cnnpath_b(circuit, f"b{k}_{s}{j}", x, w)
            ng_val = op[f"v(y{k}_{s}{j})"]
            ng_der = ac[f"v(y{k}_{s}{j})"].real
            if not close(val, ng_val):
                bad.append(f"value at x={x}, w={w}: cnnpath {val!r}, ngspice {ng_val!r}")
            kink = KNOWN_KINK.get((B_EXPRESSIONS[k], x)) if wrt == "x" else None
            if kink is not None:
                assert ng_der == 0.0 and slopes[wrt] == kink
            elif not close(slopes[wrt], ng_der):
                bad.append(f"d/d{wrt} at x={x}, w={w}: cnnpath {slopes[wrt]!r}, "
                           f"ngspice {ng_der!r}")
    assert not bad, "\n".join(bad)


def test_param_expressions_match_ngspice(ngspice_values):
    op, _ = ngspice_values
    params = read_text(netlist_text()).params
    bad = [f"{{{e}}}: cnnpath {params[f'q{k}']!r}, ngspice {op[f'v(q{k})']!r}"
           for k, e in enumerate(PARAM_EXPRESSIONS)
           if not close(params[f"q{k}"], op[f"v(q{k})"])]
    assert not bad, "\n".join(bad)
