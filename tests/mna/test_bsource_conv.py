"""B sources in Newton's convergence test, ngspice's limited exp(), and the oscillator they decide.

ngspice 39 runs a device test for B sources after the node test passes (asrc/asrcconv.c), but
it evaluates the source at CKTrhsOld, the vector the same iteration's load evaluated it at and
stored as ASRCprev_value (asrcload.c): the two values are equal and the test never fails. The
engine has no B-source test either; the tests below hold it to that, directly and through
ngspice's own iteration count. What did part the engine from ngspice on a relaxation
oscillator was exp(): ngspice's returns 1e99 beyond 227.9559242, numpy's overflows, and the
overflowed slope stopped every retry of a flip step ("timestep too small" at the 7th flip).
"""

import re
import warnings

import numpy as np
import pytest
from reference.regenerate import BE, CASES, oscillator
from waveforms import Waves, run_ngspice

from cnnpath.devices.expression import evaluate, make_template
from cnnpath.mna import Simulator
from cnnpath.mna.linsolve import LinearSolver
from cnnpath.mna.newton import Tolerances, newton
from cnnpath.netlist.expr import parse
from cnnpath.netlist.reader import read_text

BY_NAME = {c.name: c for c in CASES}

SIGMOID = "2/(1+exp(-200*(V(p)-V(n))))-1"


def _eval(text, *columns):
    tpl, _ = make_template(parse(text))
    return evaluate(tpl, [np.asarray(c, dtype=float) for c in columns])


def flip_times(t, v, level=0.0):
    """Every crossing of ``level`` (either direction), interpolated linearly in the step."""
    s = np.sign(v - level)
    k = np.flatnonzero(s[1:] != s[:-1])
    return t[k] + (level - v[k]) / (v[k + 1] - v[k]) * (t[k + 1] - t[k])


def flip_tolerance(t_flip, tstop):
    """max(1e-4 TSTOP, 0.3 % of the flip time)."""
    return np.maximum(1e-4 * tstop, 3e-3 * np.asarray(t_flip))


def _run(text):
    c = read_text(text)
    sim = Simulator(c)
    tr = c.tran
    res = sim.tran(tr.tstep, tr.tstop, tstart=tr.tstart, tmax=tr.tmax, uic=tr.uic)
    return Waves.from_result(sim, res), res.stats, tr


def _assert_flips_match(ref, got, tstop):
    fr, fg = flip_times(ref.time, ref.v("o1")), flip_times(got.time, got.v("o1"))
    assert len(fr) > 5 and len(fg) == len(fr)
    dev = np.abs(fg - fr)
    worst = float(np.max(dev / flip_tolerance(fr, tstop)))
    assert worst <= 1.0, f"a flip off by {dev.max():.3g} s ({worst:.2f} x tolerance)"
    return worst


# ------------------------------------------------------------------ exp() as ngspice's

def test_exp_is_limited_to_1e99_as_in_ngspice():
    """exp(a) is 1e99 for a > 227.9559242 (ln 1e99), and so is its slope, with no overflow."""
    a = np.array([0.0, 227.9, 227.9559242, 227.9559243, 300.0, 1e5, -1e5])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        val, (der,) = _eval("exp(V(a))", a)
    assert val[0] == 1.0 and val[1] == np.exp(227.9) and val[2] == np.exp(227.9559242)
    assert np.all(val[3:6] == 1e99) and val[6] == 0.0
    assert np.array_equal(der, val)
    val, (der,) = _eval("exp(V(a))", [np.nan])
    assert np.isnan(val[0]) and np.isnan(der[0])


def test_comparator_slope_stays_finite_far_from_its_threshold():
    """The oscillator's comparator at a Newton iterate 5 V off: value -1 or 1, tiny finite
    slopes (numpy's exp would give inf and a NaN slope there)."""
    p = np.array([-5.0, 5.0, 0.0])
    n = np.zeros(3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        val, (dp, dn) = _eval(SIGMOID, p, n)
    assert np.allclose(val, [-1.0, 1.0, 0.0])
    assert np.all(np.isfinite(dp)) and np.all(np.isfinite(dn))
    assert dp[2] == pytest.approx(100.0) and abs(dp[0]) < 1e-90 and dp[1] == 0.0
    assert np.array_equal(dn, -dp)


# ------------------------------------------------------------------ the convergence rule

DIODE_DC = """B-source diode fed 1 mA
i1 0 a 1m
bd a 0 I=1e-14*(exp(V(a)/0.02585)-1)
.end
"""


def test_iterate_whose_nodes_pass_is_accepted_although_its_b_current_moved():
    """ngspice 39's rule: the node test alone decides. From 10 mV above the diode's solution
    the update after the third load moves by 5.5e-5 V (tolerance 6.6e-4 V) while the B
    current changed by 6 % between the last two loads and changes by 0.2 % in that update,
    both beyond reltol*|I| + abstol: the third iterate is accepted all the same."""
    sim = Simulator(read_text(DIODE_DC))
    s = sim.system
    tol = Tolerances(s)
    loads = []
    nonlinear = s.nonlinear

    def recording(x):
        loads.append(np.array(x[: s.n]))
        return nonlinear(x)

    s.nonlinear = recording
    v_star = 0.02585 * np.log(1e-3 / 1e-14 + 1.0)
    x0 = np.array([v_star + 0.01])
    x, it = newton(s, LinearSolver(s), tol, x0, 0.0, np.zeros(1), s.source_vector(0.0))
    assert it == 3 and len(loads) == 3
    assert np.array_equal(x, loads[-1])  # the last iterate loaded is the one kept

    def current(v):
        return 1e-14 * (np.exp(v / 0.02585) - 1.0)

    def within(a, b):
        return abs(a - b) <= 1e-3 * max(abs(a), abs(b)) + 1e-12

    x2, x1 = loads[-1][0], loads[-2][0]
    x3 = x2 - (current(x2) - 1e-3) / (current(x2) / 0.02585)  # the update that passed
    assert abs(x3 - x2) <= tol.tolerance(np.array([x3]), np.abs(x))[0]
    assert not within(current(x2), current(x1))  # spice3's in-load B test would go on
    assert not within(current(x3), current(x2))  # so would a test on the final update
    assert abs(x[0] - v_star) < 1e-4


DIODE_TRAN = """B-source diode driven through 1k by a pulse, 10 pF across
v1 in 0 PULSE(0 5 10n 50n 50n 200n 500n)
r1 in a 1k
bd a 0 I=1e-14*(exp(V(a)/0.02585)-1)
c1 a 0 10p
.options method=gear maxord=1 acct
.tran 1n 1u
.end
"""


@pytest.mark.ngspice
def test_newton_iterations_are_ngspices_so_no_b_test_runs(ngspice, tmp_path):
    """ngspice's own count of transient Newton iterations (``.options acct``) equals the
    engine's, which has no B-source test; with one (spice3's test of I against the previous
    load's, or of the final update's I) the engine takes about 13 % or 3 % more."""
    netlist = tmp_path / "diode.cir"
    netlist.write_text(DIODE_TRAN)
    p = run_ngspice(ngspice, netlist, tmp_path / "diode.raw", timeout=120)
    counts = {k: int(v) for k, v in re.findall(r"^(Transient iterations|Rejected timepoints)"
                                              r"\s*=\s*(\d+)", p.stdout, re.M)}
    _, stats, _ = _run(DIODE_TRAN)
    assert stats["newton_iterations"] == counts["Transient iterations"] > 2000
    assert stats["rejected"] == counts["Rejected timepoints"]


# ------------------------------------------------------------------ the oscillator

@pytest.mark.parametrize("name", ["osc_be", "osc_trap"])
def test_oscillator_flips_on_ngspices_time_points(name, engine_runs):
    """Stored ngspice 39 output: the same accepted points (to 1e-15 s) and every flip (0 V
    crossing of the comparator) within max(1e-4 TSTOP, 0.3 % of its time)."""
    case = BY_NAME[name]
    ref = Waves.from_raw(case.raw)
    got, _ = engine_runs(case)
    assert len(got.time) == len(ref.time)
    assert np.abs(got.time - ref.time).max() <= 1e-15
    tstop = float(ref.time[-1])
    _assert_flips_match(ref, got, tstop)


@pytest.mark.ngspice
def test_long_backward_euler_oscillator_against_live_ngspice(ngspice, tmp_path):
    """19 flips in 20 us, live. From the 8th flip on a step across the fold leaves Newton
    wandering for tens of iterations, and where it lands depends on rounding: ngspice against
    itself with r3 changed by one part in 1e15 moves a flip by 0.2 x the tolerance and its
    point count by 3.5 %, so only the flips are held to the tolerance here (the waveforms
    are compared point by point over the first 7 flips, osc_be)."""
    text = oscillator(BE, "20u")
    netlist = tmp_path / "osc.cir"
    netlist.write_text(text)
    run_ngspice(ngspice, netlist, tmp_path / "osc.raw", timeout=120)
    ref = Waves.from_raw(tmp_path / "osc.raw")
    got, _, tr = _run(text)
    _assert_flips_match(ref, got, tr.tstop)
