"""Independent sources against ngspice 39: PULSE/PWL breakpoints, SIN and EXP waves.

ngspice's source accept routines ask for the next corner only at a time that a step cut to a
breakpoint reached; a step that arrives on a corner without being cut leaves the later corners
unscheduled (docs/engine.md, "Breakpoints"). The live cases compare the accepted time points
(same count, equal within 1e-12 relative) and every node voltage, within 10 times the deviation
from ngspice's achieved (``ACHIEVED``, as the reference cases' ``waveforms.tolerances``).
"""

import numpy as np
import pytest
from click.testing import CliRunner
from waveforms import FLOOR_SWING, MARGIN, Waves, run_ngspice, swing_deviation

from cnnpath.devices.sources import (almost_equal_ulps, exp_value, pulse_break, pulse_value,
                                     pwl_break, pwl_value, sin_value)
from cnnpath.flows.cli import main
from cnnpath.mna import Simulator
from cnnpath.netlist.errors import NetlistError
from cnnpath.netlist.model import Exp, Pulse, Pwl, Sin
from cnnpath.netlist.reader import read_text
from cnnpath.netlist.units import parse_value
from cnnpath.netlist.writer import write_text


PWL_CORNERS = "v1 in 0 PWL(0 0 10n 1 15n 1 20n 0 25n 0.5 30n 0.5 35n 0)"


def rc(source, tran, extra=""):
    """An RC low-pass (1 k, 100 p) driven at node ``in`` by ``source``."""
    return f"source check\n{source}\n{extra}r1 in a 1k\nc1 a 0 100p\n{tran}\n.end\n"


def isource(wave):
    """A current source into a 1 k load at node ``in``."""
    return f"i1 0 in {wave}\nr0 in 0 1k"


LIVE = {
    # PWL and PULSE corners that a step reaches without being cut to them
    "pwl_corners": rc(PWL_CORNERS, ".tran 2n 100n"),
    "pwl_corners_uic": rc(PWL_CORNERS, ".tran 2n 100n uic"),
    "pwl_current": rc(isource("PWL(0 0 10n 1m 15n 1m 20n 0 25n 0.5m 30n 0.5m 35n 0)"),
                      ".tran 2n 100n"),
    "pwl_late_start": rc("v1 in 0 PWL(5n 0 10n 1 15n 1 21n 0 25n 0.5)", ".tran 1n 60n"),
    "pwl_before_zero": rc("v1 in 0 PWL(-1n -1 7n 1 13n 0.3)", ".tran 1n 40n"),
    "pulse_reached": rc("v1 in 0 PULSE(0 1 0 10n 5n 5n 40n)", ".tran 2n 100n"),
    "pulse_reached_td": rc("v1 in 0 PULSE(0 1 10n 5n 5n 5n 40n)", ".tran 2n 100n"),
    "pulse_reached_current": rc(isource("PULSE(0 1m 10n 5n 5n 5n 40n)"), ".tran 2n 100n"),
    # PULSE shapes
    "pulse_edges_zero": rc("v1 in 0 PULSE(0 1 10n 0 0 20n 50n)", ".tran 1n 200n"),
    "pulse_edges_tiny": rc("v1 in 0 PULSE(0 1 5n 1p 1p 10n 30n)", ".tran 1n 100n"),
    "pulse_periods": rc("v1 in 0 PULSE(0 1 3n 2n 2n 7n 20n)", ".tran 1n 100n"),
    "pulse_periods_uic": rc("v1 in 0 PULSE(0 1 3n 2n 2n 7n 20n)", ".tran 1n 100n uic"),
    "pulse_width_below_step": rc("v1 in 0 PULSE(0 1 5n 1n 1n 0.5n 10n)", ".tran 2n 50n"),
    "pulse_on_step_grid": rc("v1 in 0 PULSE(0 1 10n 10n 10n 30n 100n)", ".tran 2n 300n"),
    "pulse_on_step_grid_uic": rc("v1 in 0 PULSE(0 1 10n 10n 10n 30n 100n)",
                                 ".tran 2n 300n uic"),
    "pulse_no_delay": rc("v1 in 0 PULSE(0 1 0 2n 2n 10n 25n)", ".tran 1n 100n uic"),
    "pulse_defaults": rc("v1 in 0 PULSE(0 1 5n)", ".tran 1n 50n"),
    "pulse_count": rc("v1 in 0 PULSE(0 1 2n 1n 1n 3n 10n 3)", ".tran 0.5n 60n"),
    "pulse_current": rc(isource("PULSE(0 1m 3n 2n 2n 7n 20n)"), ".tran 1n 100n"),
    # SIN and EXP: defaults, delays off the step grid (neither asks for breakpoints)
    "sin_two_values": rc("v1 in 0 SIN(0 1)", ".tran 1n 200n"),
    "sin_freq": rc("v1 in 0 SIN(0.5 1 20meg)", ".tran 1n 200n"),
    "sin_delay": rc("v1 in 0 SIN(0.5 1 20meg 17.3n)", ".tran 1n 200n"),
    "sin_all": rc("v1 in 0 SIN(0.5 1 20meg 17.3n 1e7 30)", ".tran 1n 200n"),
    "sin_all_uic": rc("v1 in 0 SIN(0.5 1 20meg 17.3n 1e7 30)", ".tran 1n 200n uic"),
    "sine_keyword": rc("v1 in 0 dc 0 sine(0 1 10meg 0 0 90)", ".tran 1n 200n"),
    "sin_current": rc(isource("SIN(0 1m 20meg 5.5n 1e6 45)"), ".tran 1n 200n"),
    "exp_two_values": rc("v1 in 0 EXP(0 1)", ".tran 1n 100n"),
    "exp_rise": rc("v1 in 0 EXP(0 1 10.3n 5n)", ".tran 1n 100n"),
    "exp_all": rc("v1 in 0 EXP(0 1 10.3n 5n 40.7n 8n)", ".tran 1n 100n"),
    "exp_all_uic": rc("v1 in 0 EXP(0 1 10.3n 5n 40.7n 8n)", ".tran 1n 100n uic"),
    "exp_zero_delays": rc("v1 in 0 EXP(1 -1 0 5n 0 3n)", ".tran 1n 100n"),
    "exp_current": rc(isource("EXP(0 1m 10.3n 5n 40.7n 8n)"), ".tran 1n 100n"),
}


def run_engine(text):
    c = read_text(text)
    sim = Simulator(c)
    t = c.tran
    res = sim.tran(t.tstep, t.tstop, tstart=t.tstart, tmax=t.tmax, uic=t.uic)
    return Waves.from_result(sim, res)


# the worst node voltage deviation from ngspice achieved, as a fraction of its swing, per case
# (measured with ngspice 39 on the project's machine; a 0.4 % amplitude error is 3e-3)
ACHIEVED = {
    "pwl_corners": 4.6e-15, "pwl_corners_uic": 3.8e-15, "pwl_current": 4e-15,
    "pwl_late_start": 1.5e-15, "pwl_before_zero": 3.8e-15, "pulse_reached": 2.6e-15,
    "pulse_reached_td": 1.7e-15, "pulse_reached_current": 1.8e-15,
    "pulse_edges_zero": 2.1e-15, "pulse_edges_tiny": 2.4e-15, "pulse_periods": 3e-15,
    "pulse_periods_uic": 2.4e-15, "pulse_width_below_step": 1.8e-15,
    "pulse_on_step_grid": 7.5e-15, "pulse_on_step_grid_uic": 6.7e-15,
    "pulse_no_delay": 2.4e-15, "pulse_defaults": 1.4e-15, "pulse_count": 7.8e-15,
    "pulse_current": 1.1e-14, "sin_two_values": 1.6e-15, "sin_freq": 1.2e-14,
    "sin_delay": 8.2e-15, "sin_all": 6.7e-15, "sin_all_uic": 2.9e-15, "sine_keyword": 1.7e-15,
    "sin_current": 7.9e-15, "exp_two_values": 2.4e-15, "exp_rise": 2.4e-15,
    "exp_all": 1.5e-15, "exp_all_uic": 4e-15, "exp_zero_delays": 1.4e-13,
    "exp_current": 1.6e-15, "written": 3.6e-15,
}


def swing_tolerance(name):
    """10 times the deviation achieved in case ``name``, at least ``FLOOR_SWING``."""
    return max(MARGIN * ACHIEVED[name], FLOOR_SWING)


def assert_same_run(ref, got, name):
    assert len(got.time) == len(ref.time), (len(got.time), len(ref.time))
    rel = np.abs(got.time - ref.time) / np.maximum(np.abs(ref.time), 1e-300)
    assert rel.max() <= 1e-12, f"time point {int(rel.argmax())} off by {rel.max():.2e}"
    nodes = [n for n in ref.nodes if n in got.nodes]
    assert nodes
    dev = swing_deviation(ref.time, ref.select(nodes), got.time, got.select(nodes))
    tol = swing_tolerance(name)
    assert dev <= tol, f"off by {dev:.3g} of the swing (> {tol:.2g})"


@pytest.mark.ngspice
@pytest.mark.parametrize("name", LIVE)
def test_time_points_and_waves_are_ngspices(name, ngspice, tmp_path):
    deck = tmp_path / f"{name}.cir"
    deck.write_text(LIVE[name])
    run_ngspice(ngspice, deck, tmp_path / "out.raw", timeout=120)
    assert_same_run(Waves.from_raw(tmp_path / "out.raw"), run_engine(LIVE[name]), name)


@pytest.mark.ngspice
def test_written_sin_and_exp_run_the_same_in_ngspice(ngspice, tmp_path):
    """The writer's text of SIN and EXP sources means the same to ngspice."""
    text = rc("v1 in 0 SIN(0.5 1 20meg 17.3n 1e7 30)", ".tran 1n 200n",
              extra="i1 0 b EXP(0 1m 10.3n 5n)\nr2 b a 3k\nrb b 0 1k\n")
    deck = tmp_path / "written.cir"
    deck.write_text(write_text(read_text(text)))
    run_ngspice(ngspice, deck, tmp_path / "out.raw", timeout=120)
    assert_same_run(Waves.from_raw(tmp_path / "out.raw"), run_engine(text), "written")


def test_every_live_case_has_its_achieved_deviation():
    assert sorted(ACHIEVED) == sorted(list(LIVE) + ["written"])
    assert all(swing_tolerance(name) < 1e-11 for name in ACHIEVED)


# ------------------------------------------------------------- the bookkeeping itself

def test_a_corner_reached_without_a_cut_leaves_the_rest_unscheduled():
    """The issue's example: 20 ns is reached by a plain 2 ns step, so 25, 30 and 35 ns are
    never breakpoints (64 points, as ngspice 39; every corner would give 74)."""
    got = run_engine(rc(PWL_CORNERS, ".tran 2n 100n"))
    assert len(got.time) == 64
    for corner in (10e-9, 15e-9, 20e-9):
        assert np.isclose(got.time, corner, rtol=0, atol=1e-20).any()
    k = int(np.abs(got.time - 20e-9).argmin())
    steps = np.diff(got.time[k - 1:])
    assert np.allclose(steps, 2e-9, rtol=1e-6, atol=0)  # reached by TMAX, never cut again


def test_pwl_break_asks_for_the_corner_after_the_one_it_is_on():
    w = Pwl(((5e-9, 0.0), (10e-9, 1.0), (20e-9, 0.0)))
    assert pwl_break(w, 0.0) == 5e-9            # before the first corner: that corner
    assert pwl_break(w, 5e-9) == 10e-9
    assert pwl_break(w, np.nextafter(10e-9, 1)) == 20e-9  # within 3 doubles
    assert pwl_break(w, 12e-9) is None          # between corners: nothing
    assert pwl_break(w, 20e-9) is None          # the last corner: nothing after it


def test_pulse_break_walks_the_corners_of_each_period():
    p = Pulse(0.0, 1.0, 3e-9, 2e-9, 2e-9, 7e-9, 20e-9)
    chain, t = [], 0.0
    for _ in range(9):
        t = pulse_break(p, t, 1e-9, 100e-9)
        chain.append(t)
    expected = [3, 5, 12, 14, 23, 25, 32, 34, 43]
    assert np.allclose(chain, np.array(expected) * 1e-9, rtol=1e-15, atol=0)
    assert pulse_break(p, 4e-9, 1e-9, 100e-9) is None  # inside the rise


def test_pulse_count_ends_the_train():
    p = Pulse(0.0, 1.0, 2e-9, 1e-9, 1e-9, 3e-9, 10e-9, 3)
    assert pulse_value(p, 24e-9, 1e-9, 60e-9) == 1.0   # third pulse
    assert pulse_value(p, 34e-9, 1e-9, 60e-9) == 0.0   # no fourth
    assert pulse_break(p, 33e-9, 1e-9, 60e-9) is None
    unlimited = Pulse(0.0, 1.0, 2e-9, 1e-9, 1e-9, 3e-9, 10e-9, 0)  # 0: unlimited
    assert pulse_value(unlimited, 34e-9, 1e-9, 60e-9) == 1.0


def test_pwl_value_at_and_between_corners():
    w = Pwl(((0.0, 0.0), (10e-9, 1.0), (20e-9, -1.0)))
    assert pwl_value(w, 10e-9) == 1.0
    assert pwl_value(w, 15e-9) == pytest.approx(0.0, abs=1e-15)
    assert pwl_value(w, 1.0) == -1.0 and pwl_value(w, -1.0) == 0.0
    near = np.nextafter(10e-9, 1)
    assert pwl_value(w, near, ulps=3) == 1.0   # a V source takes the corner's value
    assert pwl_value(w, near, ulps=0) != 1.0   # an I source interpolates


def test_almost_equal_ulps_across_zero():
    assert almost_equal_ulps(0.0, -0.0, 3)
    assert almost_equal_ulps(5e-324, -5e-324, 3)
    assert not almost_equal_ulps(1.0, np.nextafter(1.0, 2) + 1e-15, 3)


def test_sin_and_exp_defaults_are_ngspices():
    tstep, tstop = 1e-9, 200e-9
    # FREQ 0 -> 1/TSTOP: a quarter period at TSTOP/4
    assert sin_value(Sin(0.0, 1.0), tstop / 4, tstop) == pytest.approx(1.0)
    # before TD: VO + VA sin(PHASE)
    assert sin_value(Sin(0.5, 1.0, 1e6, 10e-9, 0.0, 30.0), 5e-9, tstop) == pytest.approx(1.0)
    # TD1 0 -> TSTEP, TAU1 0 -> TSTEP, TD2 0 -> TD1 + TSTEP
    e = Exp(0.0, 1.0)
    assert exp_value(e, tstep, tstep) == 0.0
    assert exp_value(e, 2 * tstep, tstep) == pytest.approx(1 - np.exp(-1))
    fall = (1 - np.exp(-2)) - (1 - np.exp(-1))
    assert exp_value(e, 3 * tstep, tstep) == pytest.approx(fall)


# ------------------------------------------------------------- reading and writing

def test_reader_takes_sin_and_exp_on_v_and_i_sources():
    c = read_text("t\nv1 a 0 SIN(0 1 1meg)\ni1 0 b sine(1 2, 3 4 5 6)\n"
                  "v2 c 0 dc 0.25 EXP(0 1 1n 2n 3n 4n)\ni2 0 d exp 1 0\n.tran 1n 1u\n.end\n")
    e = {x.name: x for x in c.elements}
    assert e["v1"].wave == Sin(0.0, 1.0, 1e6) and e["v1"].value == 0.0
    assert e["i1"].wave == Sin(1.0, 2.0, 3.0, 4.0, 5.0, 6.0)
    assert e["i1"].value == pytest.approx(1.0 + 2.0 * np.sin(6.0 * np.pi / 180))
    n = [parse_value(f"{k}n") for k in range(1, 5)]
    assert e["v2"].wave == Exp(0.0, 1.0, *n) and e["v2"].value == 0.25
    assert e["i2"].wave == Exp(1.0, 0.0) and e["i2"].value == 1.0


@pytest.mark.parametrize("card, message", [
    ("v1 a 0 sin(1)", "SIN takes 2 to 6 values, got 1"),
    ("v1 a 0 sin(0 1 2 3 4 5 6)", "SIN takes 2 to 6 values, got 7"),
    ("i1 a 0 exp()", "EXP takes 2 to 6 values, got 0"),
    ("v1 a 0 exp(0 1 2 3 4 5 6)", "EXP takes 2 to 6 values, got 7"),
    ("v1 a 0 sin(0 one 1meg)", "malformed number 'one'"),
    ("i1 a 0 exp(0 1 {x})", "unknown"),
    ("v1 a 0 sinus(0 1)", "malformed number 'sinus'"),
])
def test_bad_sin_and_exp_cards(card, message):
    with pytest.raises(NetlistError, match=message) as e:
        read_text(f"t\n{card}\nr1 a 0 1k\n.tran 1n 1u\n.end\n")
    assert e.value.line == 2


def test_bad_sin_through_the_cli_is_one_line_exit_2(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "bad.cir").write_text("t\nv1 a 0 sin(0 1 1meg 0 0 0 7)\nr1 a 0 1k\n"
                                      ".tran 1n 1u\n.end\n")
    r = CliRunner().invoke(main, ["simulate", "bad.cir", "-o", "o.raw"], prog_name="cnnpath")
    assert r.exit_code == 2, (r.stdout, r.stderr)
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("cnnpath: error: ")
    assert "bad.cir:2:" in r.stderr and "SIN takes 2 to 6 values, got 7" in r.stderr
    assert not (tmp_path / "o.raw").exists()


@pytest.mark.parametrize("wave", [Sin(0.5, -1.0, 2e7, 1.7e-8, 1e7, -30.0), Sin(0.0, 1.0),
                                  Exp(0.0, 1.0, 1.03e-8, 5e-9, 4.07e-8, 8e-9), Exp(1.0, -1.0)])
def test_writer_round_trip(wave):
    from cnnpath.netlist.model import Circuit, Element, Tran
    c = Circuit(title="w", elements=(Element("v1", "V", ("a", "0"), 0.0, wave),
                                     Element("i1", "I", ("0", "a"), 0.0, wave),
                                     Element("r1", "R", ("a", "0"), 1e3)),
                tran=Tran(1e-9, 1e-6))
    assert read_text(write_text(c)) == c
