"""Compiled B-source templates (devices/bcompile.py) against the tree walk
(devices/expression.py): every value and derivative equal bit for bit, signed zeros, NaN and
infinities included, on inputs that reach every branch (kinks, zero divisors, overflow)."""

import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cnnpath.devices.bcompile import compile_template
from cnnpath.devices.bsource import BGroup
from cnnpath.devices.expression import FUDGE, divisor, evaluate, make_template
from cnnpath.netlist.expr import parse

TEXTS = [
    "v(a)", "2", "-v(a)", "v(a)+v(b)", "v(a)-v(b)", "v(a)-v(a)", "-v(a)-v(b)", "v(a)*v(b)",
    "v(a)*v(a)", "3*v(a)", "v(a)/v(b)", "1/v(a)", "v(a)/2", "v(a)^2", "v(a)^1.5", "v(a)**-1",
    "2^v(a)", "v(a)^v(b)", "abs(v(a))", "exp(v(a))", "exp(300*v(a))", "sqrt(v(a))",
    "min(v(a),v(b))", "max(v(a),1)", "min(2,3)", "max(v(a),v(a))",
    "pwl(v(a), 0,0, 1.2,23u, 1.5,5u, 2,40u)", "v(a,b)", "v(a,b)*v(b)",
    "1e-14*(exp(v(a)/0.02585)-1)", "1.8/(1+exp((v(a)-0.9)/0.05))", "-v(b)-v(c)",
    "0.2+v(c)*(v(a)-3)", "v(a)+0.2*v(b)", "1e-4/(1+exp(-(v(a)-0.4)/0.05))",
    "abs(v(a)-v(b))*sqrt(abs(v(c)))+min(v(a),pwl(v(b),0,1,1,0))^2",
    "max(v(a)*v(b), v(c)/v(a)) - exp(-v(c)^2)",
    "v(a)^0", "v(a)*abs(v(a))^(1.5-1)", "abs(v(a))^(1/2)", "v(a)^(2-2)",
]

SPECIAL = np.array([0.0, -0.0, 1.0, -1.0, 2.0, 1e-300, -1e-300, 1e300, np.inf, -np.inf, np.nan,
                    0.5, 1.2, 1.5, 3.0, 0.9, -2.5])


def reference(tpl, vals):
    """What BGroup.eval makes of the tree walk: value (m,), derivatives (m, k)."""
    val, der = evaluate(tpl, vals)
    m = len(vals[0])
    return (np.broadcast_to(val, (m,)).astype(float),
            np.column_stack([np.zeros(m) if d is None else np.broadcast_to(d, (m,))
                             for d in der]))


def assert_same(text, cols):
    tpl, nodes = make_template(parse(text))
    cols = cols[:max(len(nodes), 1)]
    f = compile_template(tpl, len(cols))
    # the parts it keeps per group size serve again, and are made anew for another size
    for part in (cols, cols, [c[:7] for c in cols], cols):
        for u, v in zip(reference(tpl, part), f(part)):
            assert u.shape == v.shape and u.dtype == v.dtype, text
            assert np.array_equal(u, v, equal_nan=True), (text, f.source)
            assert np.array_equal(np.signbit(u), np.signbit(v)), text
    a, b = f(cols), f(cols)
    assert not any(np.shares_memory(x, y) for x in a for y in b), text  # new arrays each call


@pytest.mark.parametrize("text", TEXTS)
def test_compiled_is_the_tree_walk_bit_for_bit(text):
    rng = np.random.default_rng(len(text))
    grid = np.array(np.meshgrid(SPECIAL, SPECIAL, SPECIAL[::-1])).reshape(3, -1)
    rand = rng.normal(0, 2, (3, 500))
    with np.errstate(all="ignore"):
        assert_same(text, [np.concatenate([grid[j], rand[j]]) for j in range(3)])


LEAVES = st.sampled_from(["v(a)", "v(b)", "v(c)", "2", "0.5", "0", "v(a,b)"])


def _expr(children):
    unary = st.tuples(st.sampled_from(["-({})", "abs({})", "exp({})", "sqrt({})",
                                       "pwl({}, 0,0, 1,2, 2,1)"]), children)
    binary = st.tuples(st.sampled_from(["({})+({})", "({})-({})", "({})*({})", "({})/({})",
                                        "({})^({})", "({})^2", "min({},{})", "max({},{})"]),
                       children, children)
    return st.one_of(unary.map(lambda t: t[0].format(t[1])),
                     binary.map(lambda t: t[0].format(t[1], t[2])))


@settings(max_examples=150, deadline=None)
@given(st.recursive(LEAVES, _expr, max_leaves=8), st.integers(0, 2 ** 31))
def test_random_templates(text, seed):
    rng = np.random.default_rng(seed)
    cols = [np.concatenate([SPECIAL, rng.normal(0, 1.5, 40)]) for _ in range(3)]
    with np.errstate(all="ignore"):
        assert_same(text, cols)


def test_divisor_is_ngspices():
    """b + FUDGE at b >= 0 (-0.0 included), b - FUDGE below and at NaN, bit for bit."""
    b = np.concatenate([SPECIAL, -SPECIAL, [FUDGE, -FUDGE, 5e-33, -5e-33, 1e-320, -1e-320],
                        np.random.default_rng(3).normal(0, 1e-31, 200)])
    with np.errstate(all="ignore"):
        want = np.where(b >= 0, b + FUDGE, b - FUDGE)
        got = divisor(b)
    assert np.array_equal(want.view(np.int64), got.view(np.int64))


def test_group_uses_it_and_pickles_without_it():
    g = BGroup(make_template(parse("v(a)*v(b)"))[0], ["b0", "b1", "b2"], [0, 1, 2], [-1] * 3,
               [[0, 3], [1, 4], [2, 5]])
    g.eval(np.arange(7.0))
    assert g._compiled
    h = pickle.loads(pickle.dumps(g))
    assert np.array_equal(h.eval(np.arange(7.0))[1], g.eval(np.arange(7.0))[1])


def test_template_it_cannot_write_is_walked():
    assert compile_template(("bogus",), 1) is None
