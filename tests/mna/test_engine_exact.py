"""The engine against exact results: integration recurrences, step-control rules, API contracts."""

import time
import warnings

import numpy as np
import pytest
from waveforms import crossing_times

from cnnpath.mna import Simulator
from cnnpath.netlist.errors import CnnpathWarning, SimulationError
from cnnpath.netlist.reader import read_text

R, C = 1e3, 100e-12  # tau = 100 ns
TAU = R * C


def rc_step(options="", tran=".tran 1n 1u uic", extra=""):
    """A 1 V DC source switched onto R-C at t=0 (uic: everything starts at 0 V)."""
    return read_text(f"rc step\nv1 in 0 1\nr1 in out {R:g}\nc1 out 0 {C:g}\n{extra}\n"
                     f"{options}\n{tran}\n.end\n")


def run(circuit, **kw):
    sim = Simulator(circuit)
    tr = circuit.tran
    kw.setdefault("uic", tr.uic)
    kw.setdefault("tmax", tr.tmax)
    return sim, sim.tran(tr.tstep, tr.tstop, **kw)


def be_next(v, h, vin):
    a = h / TAU
    return (v + a * vin) / (1 + a)


def trap_next(v, h, vin):
    a = h / TAU
    return (v * (1 - a / 2) + a * vin) / (1 + a / 2)


def rel_err(pred, got):
    return np.abs(pred - got) / np.abs(got)


# ----------------------------------------------------------------------------- recurrences

def test_backward_euler_follows_its_recurrence():
    _, res = run(rc_step(".options method=gear maxord=1", ".tran 1n 1u 0 2n uic"))
    t, v, vin = res.time, res.v("out"), res.v("in")
    assert np.all(vin == 1.0)
    h = np.diff(t)
    assert np.all(rel_err(be_next(v[:-1], h, 1.0), v[1:]) <= 1e-12)
    assert rel_err(be_next(0.0, t[0], 1.0), v[0]) <= 1e-12  # first step from the uic state
    # TMAX forces a constant step once the LTE allows more: most steps are exactly TMAX
    fixed = np.isclose(h, 2e-9, rtol=1e-9, atol=0)
    assert fixed.sum() > 0.9 * len(h)
    assert v[-1] == pytest.approx(1 - np.exp(-1e-6 / TAU), abs=2e-4)


def test_trapezoidal_follows_its_recurrence_where_order_is_two():
    _, res = run(rc_step(".options method=trap", ".tran 1n 1u 0 2n uic"))
    t, v = res.time, res.v("out")
    h = np.diff(t)
    be = rel_err(be_next(v[:-1], h, 1.0), v[1:]) <= 1e-12
    tr = rel_err(trap_next(v[:-1], h, 1.0), v[1:]) <= 1e-12
    assert np.all(be | tr), "a step follows neither the BE nor the trapezoidal update"
    assert tr[-200:].all()  # order 2 reached and kept
    distinct = np.abs(be_next(v[:-1], h, 1.0) - trap_next(v[:-1], h, 1.0)) > 1e-9 * v[1:]
    assert (tr & distinct).sum() > 0.9 * len(h)  # the trap update, not a lookalike
    # second order: far closer to the exact exponential than BE on the same TMAX
    _, be = run(rc_step(".options method=gear maxord=1", ".tran 1n 1u 0 2n uic"))
    err_tr = np.abs(v - (1 - np.exp(-t / TAU))).max()
    err_be = np.abs(be.v("out") - (1 - np.exp(-be.time / TAU))).max()
    assert err_tr < 0.01 * err_be


def test_trap_with_maxord_one_steps_as_backward_euler():
    _, be = run(rc_step(".options method=gear maxord=1"))
    _, t1 = run(rc_step(".options method=trap maxord=1"))
    np.testing.assert_array_equal(be.time, t1.time)
    np.testing.assert_allclose(be.v("out"), t1.v("out"), rtol=1e-14, atol=0)


# ----------------------------------------------------------------------------- step control

@pytest.mark.parametrize("tstep,tstop,tmax,first", [
    (10e-9, 5e-6, 10e-9, 10e-9 / 100),    # TSTEP < span/50: TMAX = TSTEP
    (1e-6, 5e-6, 100e-9, 50e-9 / 100),    # TSTEP >= span/50: TMAX = span/50; first TSTOP/100
])
def test_first_step_and_default_tmax(tstep, tstop, tmax, first):
    slow = read_text(f"slow rc\nv1 in 0 1\nr1 in out 1meg\nc1 out 0 1n\n"
                     f".tran {tstep:g} {tstop:g}\n.end\n")  # tau 1 ms: LTE never binds
    _, res = run(slow)
    t = res.time
    assert t[0] == 0.0  # operating point first without uic
    assert t[1] == pytest.approx(first, rel=1e-12)
    h = np.diff(t)
    assert h.max() <= tmax * (1 + 1e-12)
    assert h.max() == pytest.approx(tmax, rel=1e-9)  # the clamp is what limits the step
    assert t[-1] == tstop


def test_explicit_tmax_clamps_every_step():
    _, res = run(rc_step(tran=".tran 10n 1u 0 3n uic"))
    assert np.diff(res.time).max() <= 3e-9 * (1 + 1e-12)


def test_pulse_corners_are_time_points():
    c = read_text("pulse\nv1 in 0 PULSE(0 1 10n 2n 3n 200n 500n)\nr1 in out 1k\n"
                  "c1 out 0 100p\n.tran 1n 1.2u\n.end\n")
    _, res = run(c)
    corners = [base + d for base in (10e-9, 510e-9, 1010e-9) for d in (0, 2e-9, 202e-9, 205e-9)]
    corners = [x for x in corners if x <= 1.2e-6]
    t = res.time
    for x in corners:
        k = np.argmin(np.abs(t - x))
        assert abs(t[k] - x) <= 2 * np.spacing(x), f"corner {x:g} s missed (nearest {t[k]:g})"
    # the source is sampled exactly on its corners: flat top reached on the corner itself
    vin = res.v("in")
    k = np.argmin(np.abs(t - 12e-9))
    assert vin[k] == pytest.approx(1.0, abs=1e-12) and vin[k - 1] < 1.0


def test_uic_puts_a_breakpoint_at_tstep():
    _, res = run(rc_step(tran=".tran 7n 1u uic"))
    assert np.min(np.abs(res.time - 7e-9)) <= 2 * np.spacing(7e-9)


# ----------------------------------------------------------------------------- initial state

def test_uic_starts_from_zero_and_the_operating_point_from_dc():
    _, uic = run(rc_step(), uic=True)
    _, op = run(rc_step(), uic=False)
    assert uic.time[0] > 0  # as ngspice: no t=0 point with uic
    assert uic.v("out")[0] < 1e-3
    assert op.time[0] == 0.0
    np.testing.assert_allclose(op.v("out"), 1.0, rtol=1e-12)


def test_ic_is_held_during_the_operating_point_without_uic():
    c = rc_step(tran=".tran 1n 1u", extra=".ic V(out)=0.3")
    _, res = run(c, uic=False)
    assert res.time[0] == 0.0
    assert res.v("out")[0] == pytest.approx(0.3, abs=1e-6)
    assert res.v("in")[0] == pytest.approx(1.0, abs=1e-12)
    exact = 1 - 0.7 * np.exp(-res.time / TAU)
    assert np.abs(res.v("out") - exact).max() < 5e-3 * 0.7  # 0.5 % of the swing


def test_ic_with_uic_is_the_start_value():
    _, res = run(rc_step(tran=".tran 1n 1u uic", extra=".ic V(out)=0.3"))
    assert res.v("out")[0] == pytest.approx(be_next(0.3, res.time[0], 1.0), rel=1e-12)


# ----------------------------------------------------------------------------- API contracts

def test_stop_callback_ends_the_run_at_the_first_point_past_the_event():
    sim = Simulator(rc_step())
    k = sim.node_index("out")
    res = sim.tran(1e-9, 1e-6, uic=True, stop=lambda t, v: v[k] > 0.5)
    v = res.v("out")
    assert res.stopped_at == res.time[-1]
    assert v[-1] > 0.5 and np.all(v[:-1] <= 0.5)
    assert res.stopped_at == pytest.approx(TAU * np.log(2), rel=0.02)
    full = sim.tran(1e-9, 1e-6, uic=True)
    assert full.stopped_at is None and full.time[-1] == 1e-6
    np.testing.assert_array_equal(full.time[: len(res.time)], res.time)


def test_crossing_level_interpolates_each_node_once():
    c = rc_step(extra="r2 out mid 1k\nc2 mid 0 1p\nr3 out far 1meg\nc3 far 0 1n")
    sim = Simulator(c)
    res = sim.tran(1e-9, 1e-6, uic=True, crossing_level=0.5)
    got = dict(zip(sim.nodes, res.crossings))
    # with uic the t=0 state (all 0 V) is the start of the first interval
    t0 = np.concatenate([[0.0], res.time])
    ref = crossing_times(t0, np.vstack([np.zeros(len(sim.nodes)), res.voltages]), 0.5)
    np.testing.assert_allclose(res.crossings, ref, rtol=1e-12)
    assert got["out"] == pytest.approx(TAU * np.log(2), rel=0.02)  # BE at 1 ns, light loads
    assert got["mid"] > got["out"]
    assert got["in"] == pytest.approx(res.time[0] / 2, rel=1e-12)  # 0 -> 1 V in one step
    assert np.isnan(got["far"])  # tau 1 ms never reaches 0.5 V in 1 us
    lean = sim.tran(1e-9, 1e-6, uic=True, crossing_level=0.5, record=False)
    np.testing.assert_array_equal(lean.crossings, res.crossings)
    np.testing.assert_array_equal(lean.final, res.voltages[-1])


def test_set_resistances_changes_the_next_run():
    sim = Simulator(rc_step())
    base = sim.tran(1e-9, 1e-6, uic=True, crossing_level=0.5).crossings[sim.node_index("out")]
    sim.set_resistances(["r1"], [2 * R])
    slow = sim.tran(1e-9, 1e-6, uic=True, crossing_level=0.5).crossings[sim.node_index("out")]
    assert slow / base == pytest.approx(2.0, rel=0.01)
    sim.set_resistances(["r1"], [R])
    again = sim.tran(1e-9, 1e-6, uic=True, crossing_level=0.5).crossings[sim.node_index("out")]
    assert again == base


# ----------------------------------------------------------------------------- failures

FLOATING = "floating\nv1 in 0 1\nr1 in 0 1k\nc1 in lonely 1p\n{options}\n.tran 1n 10n\n.end\n"


@pytest.mark.parametrize("options, said", [
    ("", ["singular matrix: node lonely has no DC path to ground", "gmin stepping failed",
          "source stepping failed"]),
    (".options gminsteps=0 srcsteps=0", ["singular matrix: node lonely has no DC path to ground"]),
    (".options noopiter gminsteps=0", ["singular matrix: node lonely has no DC path to ground",
                                        "source stepping failed"]),
    (".options noopiter gminsteps=0 srcsteps=0", []),
])
def test_a_node_without_dc_path_takes_the_transient_operating_point(options, said):
    # as ngspice 39: each stage that fails is one warning, then optran starts from the zero
    # state with the sources at their t = 0 values: the charge on c1 stays 0, lonely = in,
    # but for gmin (1e-12 S, left on by source stepping) discharging c1 for 10 us
    c = read_text(FLOATING.format(options=options))
    with pytest.warns(CnnpathWarning) as caught:
        _, res = run(c, uic=False)
    assert [str(w.message) for w in caught] == said + [
        "the operating point is the transient operating point (optran)"]
    leak = "srcsteps=0" not in options
    expected = np.exp(-1e-12 * 10e-6 / 1e-12) if leak else 1.0
    assert res.v("lonely")[0] == pytest.approx(expected, abs=1e-9)


def test_a_loop_of_voltage_sources_is_a_one_line_error_after_every_stage():
    c = read_text("loop\nv1 a 0 1\nv2 a 0 2\nr1 a 0 1k\n.tran 1n 10n\n.end\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the error line says it all
        with pytest.raises(SimulationError) as e:
            run(c, uic=False)
    msg = str(e.value)
    assert "\n" not in msg
    assert "transient op failed" in msg and "singular matrix" in msg


def test_timestep_too_small_names_time_and_node():
    # 0^-1 at the uic start: every attempt fails, the step is divided by 8 down to delmin
    # (1/V would not: ngspice divides by V + 1e-32 there)
    c = read_text("no start\ni1 0 nx 1m\nb1 nx 0 I={1m*V(nx)^-1}\nc1 nx 0 1p\n"
                  ".tran 1n 10n uic\n.end\n")
    with pytest.raises(SimulationError) as e:
        run(c)
    msg = str(e.value)
    assert "\n" not in msg
    assert "timestep too small" in msg and "t=0" in msg and "nx" in msg


def test_infinite_derivative_is_not_a_converged_point():
    c = read_text("sqrt at zero\ni1 nx 0 1m\nb1 nx 0 I={sqrt(V(nx))}\nc1 nx 0 1p\n"
                  ".tran 1n 10n uic\n.end\n")
    with pytest.raises(SimulationError, match="timestep too small"):
        run(c)


# ----------------------------------------------------------------------------- counters

def test_counters_are_plausible_and_bounded_on_an_rc_ladder():
    lines = ["ladder", "v1 n0 0 PULSE(0 1 5n 5n 5n 300n)"]
    for k in range(10):
        lines += [f"r{k} n{k} n{k + 1} 1k", f"c{k} n{k + 1} 0 10p"]
    c = read_text("\n".join(lines + [".tran 1n 1u", ".end", ""]))
    t0 = time.perf_counter()
    _, res = run(c)
    elapsed = time.perf_counter() - t0
    st = res.stats
    assert st["accepted"] == len(res.time) - 1  # the t=0 operating point is not a step
    attempts = st["accepted"] + st["rejected"]
    assert st["rejected"] < 0.2 * st["accepted"]
    assert 2 * attempts <= st["newton_iterations"] <= 4 * attempts  # linear: two loads each
    assert 1 <= st["factorizations"] <= st["newton_iterations"]
    assert 0 < st["wall_time"] <= elapsed  # the transient's own time, inside the call's
