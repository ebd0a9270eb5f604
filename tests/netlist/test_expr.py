"""Expressions: parsing, folding, printing, evaluation."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cnnpath.netlist.errors import NetlistError
from cnnpath.netlist.expr import (PARAM, evaluate, fold, map_nodes, nodes_of, params_of, parse,
                                  to_text)


@pytest.mark.parametrize("mode", ["b", PARAM])
def test_precedence_and_associativity(mode):
    def value(text):
        return evaluate(parse(text, mode=mode))

    assert value("1 + 2*3 - 4/2") == 5.0
    assert value("-2^2") == -4.0
    assert value("2^3^2") == 64.0  # left-associative, as ngspice 39
    assert value("2**3**2") == 64.0
    assert value("2**-1") == 0.5
    assert value("(1+2)*3") == 9.0
    assert value("+3 - -2") == 5.0
    assert value("8/2/2") == 2.0


@pytest.mark.parametrize("text, value", [
    ("(-2)^3", 8.0), ("(-2)^2", 4.0), ("(-8)^(1/3)", 2.0), ("(-4)^0.5", 2.0),
    ("0^0", 1.0), ("0^2", 0.0), ("(-2)^-1", 0.5),
])
def test_power_is_of_the_magnitude(text, value):
    """ngspice 39: a^b is |a|^b in B sources and parameters alike (no sign, never NaN)."""
    assert evaluate(parse(text)) == value
    assert evaluate(parse(text, mode=PARAM)) == value


def test_unary_minus_after_an_operator_differs_between_b_sources_and_parameters():
    # B sources: -x binds looser than ^; numparam negates the number alone
    assert evaluate(parse("2*-3^2")) == -18.0
    assert evaluate(parse("2*-3^2", mode=PARAM)) == 18.0
    assert evaluate(parse("2^-2^2")) == 2.0 ** -4
    assert evaluate(parse("2*-x", mode="b"), {"x": 1.0}) == -2.0
    with pytest.raises(NetlistError, match="must be followed by a number"):
        parse("2*-x", mode=PARAM)
    assert evaluate(parse("2*(-x)", mode=PARAM), {"x": 1.0}) == -2.0


def test_numbers_take_spice_suffixes():
    assert parse("2.2k") == ("num", 2200.0)
    assert parse("10pF") == ("num", 10e-12)
    assert parse("1meg") == ("num", 1e6)
    assert parse("1e-3") == ("num", 1e-3)


def test_voltages_and_ground_alias():
    a = parse("V(a) - v(b, GND)")
    assert a == ("sub", ("v", "a"), ("v", "b", "0"))
    assert nodes_of(a) == ("a", "b", "0")
    assert evaluate(a, voltages={"a": 3.0, "b": 1.0}) == 2.0


def test_functions():
    env = {"x": -4.0}
    assert evaluate(parse("abs(x)"), env) == 4.0
    assert evaluate(parse("min(x, 2)"), env) == -4.0
    assert evaluate(parse("max(x, 2)"), env) == 2.0
    assert evaluate(parse("sqrt(-x)"), env) == 2.0
    assert evaluate(parse("exp(0)"), env) == 1.0


def test_pwl_interpolates_and_extrapolates_linearly():
    a = parse("pwl(v(n), 0, 0, 1, 10, 2, 0)")
    assert a == ("pwl", ("v", "n"), ((0.0, 0.0), (1.0, 10.0), (2.0, 0.0)))
    at = [evaluate(a, voltages={"n": x}) for x in (-1.0, 0.5, 1.0, 1.5, 3.0)]
    assert at == [-10.0, 5.0, 10.0, 5.0, -10.0]


def test_pwl_points_fold_constant_expressions_and_params():
    a = parse("pwl(v(n), -1, {a}, 2*a, 3k)".replace("{a}", "a"), {"a": 2.0})
    assert a[2] == ((-1.0, 2.0), (4.0, 3000.0))


@pytest.mark.parametrize("text, message", [
    ("pwl(v(n), 0, 0, 0, 1)", "strictly increasing"),
    ("pwl(v(n), 1, 0, 0.5, 1)", "strictly increasing"),
    ("pwl(v(n), 0, 0, 1)", "at least two points"),
    ("pwl(v(n), 0, 0)", "at least two points"),
    ("pwl(v(n), p, 0, 1, 1)", "unknown parameter 'p'"),
    ("pwl(v(n), v(a), 0, 1, 1)", "must be constant"),
    ("tanh(1)", "unknown function 'tanh'"),
    ("min(1)", "min() takes 2"),
    ("abs(1, 2)", "abs() takes 1"),
    ("1 +", "unexpected end of expression"),
    ("(1 + 2", "expected ')'"),
    ("1 2", "unexpected 2.0"),
    ("1 # 2", "unexpected '# 2'"),
    ("v(a", "unclosed v("),
    ("v(a,b,c)", "v(node)"),
    ("", "empty expression"),
])
def test_parse_errors(text, message):
    with pytest.raises(NetlistError, match=message.replace("(", r"\(").replace(")", r"\)")):
        parse(text)


def test_fold_substitutes_and_keeps():
    a = parse("2*k + r*3*4 + g")
    assert fold(a, {"g": 1.0, "k": 5.0}, keep={"r"}) == \
        ("add", ("add", ("num", 10.0), ("mul", ("mul", ("param", "r"), ("num", 3.0)),
                                        ("num", 4.0))), ("num", 1.0))
    assert params_of(a) == ("k", "r", "g")
    with pytest.raises(NetlistError, match="unknown parameter 'r'"):
        fold(a, {"g": 1.0, "k": 5.0})


@pytest.mark.parametrize("text, message", [
    ("1/0", "division by zero"),
    ("sqrt(-1)", "undefined"),
    ("exp(1000)", "overflow"),
    ("0^(-1)", "negative power"),
])
def test_fold_errors(text, message):
    with pytest.raises(NetlistError, match=message):
        fold(parse(text), {})


def test_map_nodes_renames_every_voltage():
    a = parse("pwl(v(a), 0, 0, 1, 1) + v(a, b)")
    b = map_nodes(a, lambda n: "x1." + n)
    assert nodes_of(b) == ("x1.a", "x1.b")


def test_negative_literal_and_negation_are_distinct_and_both_print_exactly():
    assert parse("-2") == ("num", -2.0)
    assert parse("-(2)") == ("neg", ("num", 2.0))
    for a in (("num", -2.0), ("neg", ("num", 2.0)), ("neg", ("num", -2.0))):
        assert parse(to_text(a)) == a


# ------------------------------------------------------------- property: exact printing

_numbers = st.floats(allow_nan=False, allow_infinity=False)
_leaves = st.one_of(
    _numbers.map(lambda x: ("num", x)),
    st.sampled_from(["a", "gain", "r_1"]).map(lambda p: ("param", p)),
    st.sampled_from(["n1", "x1.m", "0"]).map(lambda n: ("v", n)),
    st.tuples(st.sampled_from(["n1", "b"]), st.sampled_from(["0", "c"])).map(
        lambda t: ("v",) + t),
)


def ast_of(leaves, numbers=_numbers, max_leaves=12):
    """Random ASTs over ``leaves``; ``numbers`` draws the pwl() points."""
    points = st.lists(numbers, min_size=2, max_size=5, unique=True).flatmap(
        lambda xs: st.tuples(*[numbers for _ in xs]).map(lambda ys: tuple(zip(sorted(xs), ys))))

    def extend(children):
        return st.one_of(
            children.map(lambda a: ("neg", a)),
            st.tuples(st.sampled_from(["add", "sub", "mul", "div", "pow"]), children, children),
            st.tuples(st.sampled_from(["abs", "exp", "sqrt"]), children).map(
                lambda t: ("call", t[0], (t[1],))),
            st.tuples(st.sampled_from(["min", "max"]), children, children).map(
                lambda t: ("call", t[0], (t[1], t[2]))),
            st.tuples(children, points).map(lambda t: ("pwl", t[0], t[1])),
        )

    return st.recursive(leaves, extend, max_leaves=max_leaves)


asts = ast_of(_leaves)


@settings(max_examples=300, deadline=None)
@given(asts)
def test_to_text_round_trips_exactly(a):
    assert parse(to_text(a)) == a
    assert parse(to_text(a), mode=PARAM) == a  # and numparam reads the same printed text


@settings(max_examples=200, deadline=None)
@given(asts)
def test_folding_preserves_the_value(a):
    env = {"a": 0.5, "gain": -2.0, "r_1": 3.0}
    volts = {"n1": 0.25, "x1.m": 1.5, "b": -1.0, "c": 2.0}
    try:
        direct = evaluate(a, env, volts)
    except NetlistError:
        return  # undefined somewhere (division by zero, overflow ...): nothing to compare
    folded = fold(a, env)
    assert not params_of(folded)
    assert math.isclose(evaluate(folded, {}, volts), direct, rel_tol=1e-12, abs_tol=1e-300)


# ------------------------------------------------------------- B sources in the engine

_NAN_DECK = """nan from one B source among several
vx x 0 -1
r1 x 0 1k
b1 y1 0 V=V(x)*1
b2 y2 0 V=V(x)*2
b7 y7 0 {law}
b8 y8 0 V=V(x)*1
.end
"""


@pytest.mark.parametrize("law, shown", [
    ("V=sqrt(V(x))", "V= expression has a value of nan at V(x)=-1"),
    ("I=sqrt(V(x))", "I= expression has a value of nan at V(x)=-1"),
    ("V=(V(x)+1)^0.5", "derivative"),  # 0.5 * pwr(0, -0.5): inf, as ngspice stops there
])
def test_a_non_finite_b_source_is_named_in_the_operating_point_error(law, shown):
    from cnnpath.mna import Simulator
    from cnnpath.netlist.errors import SimulationError
    from cnnpath.netlist.reader import read_text

    text = _NAN_DECK.format(law=law) + ("r7 y7 0 1k\n" if law[0] == "I" else "")
    sim = Simulator(read_text(text.replace(".end\n", "") + ".end\n"))
    with pytest.raises(SimulationError, match="B source b7: ") as err:
        sim.initial_state(uic=False)
    assert shown in str(err.value)


def test_v_type_b_branches_are_named_in_unknown_order():
    """b1 and b8 share a template and a group, so b8's branch comes before b7's."""
    from cnnpath.mna import Simulator
    from cnnpath.netlist.reader import read_text

    sim = Simulator(read_text(_NAN_DECK.format(law="V=V(x)^1.5")))
    x = sim.initial_state(uic=False)
    for name, gain in (("b1", 1.0), ("b2", 2.0), ("b7", None), ("b8", 1.0)):
        k = sim.branch_index(name)
        assert sim.system.unknown_name(k) == f"{name}#branch"
    s = sim.system
    assert x[s.node_index["y7"]] == pytest.approx(1.0)  # |-1|^1.5, as ngspice 39
    assert x[s.node_index["y8"]] == pytest.approx(-1.0)


def _b_eval(text, **inputs):
    """Value and derivatives of a B expression through the engine's vectorised evaluator."""
    import numpy as np

    from cnnpath.devices.expression import evaluate as b_evaluate
    from cnnpath.devices.expression import make_template

    tpl, nodes = make_template(fold(parse(text), {}))
    val, der = b_evaluate(tpl, [np.array([inputs[n]]) for n in nodes])
    return float(val[0]), {n: (0.0 if d is None else float(d[0])) for n, d in zip(nodes, der)}


@pytest.mark.parametrize("text, x, value, slope", [
    ("v(x)^3", -2.0, 8.0, -12.0),            # |x|^3, derivative 3*pwr(x, 2)
    ("v(x)^1.5", -2.0, 2 ** 1.5, -1.5 * 2 ** 0.5),
    ("(v(x)-1)^-1.5", -2.0, 3 ** -1.5, 1.5 * 3 ** -2.5),
    ("abs(v(x))", 0.0, 0.0, 0.0),            # sgn(0) = 0
    ("min(v(x), 1)", 1.0, 1.0, 0.0),         # tie: the second argument's derivative
    ("max(v(x), 1)", 1.0, 1.0, 0.0),
    ("1/v(x)", 0.0, 1e32, -1e32),            # the divisor is moved 1e-32 from zero
    ("exp(v(x))", 300.0, 1e99, 1e99),        # capped above 227.9559242
    ("sqrt(v(x))", 0.0, 0.0, 1e32),
])
def test_b_source_values_and_derivatives_follow_ngspice(text, x, value, slope):
    v, d = _b_eval(text, x=x)
    assert v == pytest.approx(value, rel=1e-12)
    assert d["x"] == pytest.approx(slope, rel=1e-12, abs=1e-300)
