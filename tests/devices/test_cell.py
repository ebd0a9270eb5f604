"""The cell law: exact equilibria, plausibility rules, the shipped calibrated parameters."""

import json

import numpy as np
import pytest

from cnnpath.devices.cell import CellParams, load_params
from cnnpath.netlist.errors import CnnpathError

# J rises 0 -> 10 uA on [0, 1] V, falls to 0 at 2 V, rises to 10 uA at 3 V (slopes 10, -10, 10 uS)
SIMPLE = CellParams(j_v=(0.0, 1.0, 2.0, 3.0), j_i=(0.0, 10e-6, 0.0, 10e-6), ib=5e-6)


def test_equilibria_of_a_simple_law_by_hand():
    assert SIMPLE.equilibria(5e-6) == pytest.approx((0.5, 1.5, 2.5))
    assert SIMPLE.stable_states(2.5e-6) == pytest.approx((0.25, 2.25))
    assert SIMPLE.peak == (1.0, 10e-6) and SIMPLE.valley == (2.0, 0.0)


def test_equilibria_on_the_extrapolated_tails():
    assert SIMPLE.equilibria(15e-6) == pytest.approx((3.5,))  # right tail, slope 10 uS
    assert SIMPLE.equilibria(-5e-6) == pytest.approx((-0.5,))  # left tail
    with pytest.raises(CnnpathError, match="not bistable"):
        SIMPLE.stable_states(12e-6)


def test_equilibria_are_exact_roots_for_the_shipped_law():
    p = load_params()
    for ib in np.linspace(1e-6, 24e-6, 24):
        eq = p.equilibria(ib)
        assert len(eq) == 3
        assert np.abs(p.J(np.array(eq)) - ib).max() < 1e-16


def test_plausibility_rules():
    assert SIMPLE.problems() == []
    shifted = CellParams(j_v=(0.0, 1.0, 2.0), j_i=(1e-6, 10e-6, 20e-6))
    bad = shifted.problems()
    assert any("J(0)" in b for b in bad) and any("N-shaped" in b for b in bad)
    negative = CellParams(j_v=(0.0, 1.0, 2.0, 3.0), j_i=(0.0, 10e-6, -1e-6, 10e-6), ib=5e-6)
    assert any("negative" in b for b in negative.problems())
    with pytest.raises(CnnpathError, match="implausible"):
        CellParams(j_v=(0.0, 1.0, 2.0, 3.0), j_i=(0.0, 10e-6, 0.0, 10e-6), ib=11e-6).validate()


def test_shipped_parameters_meet_the_paper_targets():
    p = load_params()
    assert not p.provisional and p.problems() == []
    vl, vh = p.stable_states(21e-6)
    assert abs(vl - 0.97) < 0.01 and abs(vh - 1.75) < 0.01
    assert p.peak[1] > 23e-6  # bistable with no stimulus up to 23 uA
    assert p.valley[1] < 18e-6
    assert sum(s < 0 for s in p.table.slopes) == 2  # the falling part has a kink
    assert (p.c_i, p.g, p.vw) == (500e-15, 25e-6, 1.2)


def test_describe_names_the_breakpoints_and_states():
    text = load_params().describe()
    assert "J_P =" in text and "V_L = 0.9700 V" in text and "V_H = 1.7500 V" in text


def test_load_params_errors_carry_the_file(tmp_path):
    bad = tmp_path / "p.json"
    bad.write_text("{\n  \"j_v\": [0, 1,\n")
    with pytest.raises(CnnpathError, match=r"p\.json:\d+: not valid JSON"):
        load_params(bad)
    d = json.loads(load_params().to_json())
    d["j_i"][0] = 2e-6
    bad.write_text(json.dumps(d))
    with pytest.raises(CnnpathError, match="implausible cell law: J\\(0\\)"):
        load_params(bad)
    with pytest.raises(CnnpathError, match="cannot read"):
        load_params(tmp_path / "missing.json")


def test_json_round_trip(tmp_path):
    p = load_params()
    f = tmp_path / "p.json"
    f.write_text(p.to_json())
    assert load_params(f) == p


def test_pwl_evaluation_keeps_segments_between_calls_exactly():
    from cnnpath.devices.pwl import PwlEvaluator

    p = load_params()
    kept, fresh = PwlEvaluator(p.j_v, p.j_i), PwlEvaluator(p.j_v, p.j_i)
    rng = np.random.default_rng(3)
    x = rng.uniform(-0.5, 2.5, 500)
    x[:len(p.j_v)] = p.j_v  # on the breakpoints themselves
    for _ in range(40):  # a few entries move per call, across breakpoints too
        a = kept(x)
        fresh._last = None
        b = fresh(x)
        assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
        x = x + rng.normal(0.0, 0.05, x.size) * (rng.random(x.size) < 0.1)
    with np.errstate(invalid="ignore"):
        assert np.isnan(kept(np.full(500, np.nan))[0]).all()


def test_returned_slopes_are_never_changed_and_repeat_while_unchanged():
    """The linear solver holds derivative arrays and matches them by identity: a device may
    hand back the same array only while its values are unchanged, never alter one it gave."""
    from cnnpath.devices.bsource import BGroup
    from cnnpath.devices.expression import make_template
    from cnnpath.netlist.compile_map import law_expr, law_terms

    tpl, _ = make_template(law_expr(law_terms(load_params()), "a"))
    group = BGroup(tpl, [f"b{k}" for k in range(50)], range(50), [-1] * 50,
                   [[k] for k in range(50)])
    x = np.linspace(0.0, 1.6, 51)
    x[-1] = 0.0  # ground
    _, d1 = group.eval(x)
    held = d1.copy()
    _, d2 = group.eval(x + 1e-9 * (x < 0.05))  # no entry leaves its segment
    assert d2 is d1
    x2 = x.copy()
    x2[:40] += 0.3  # entries cross breakpoints
    _, d3 = group.eval(x2)
    assert d3 is not d1 and not np.array_equal(d3, held)
    assert np.array_equal(d1, held)  # the array handed out first is untouched
