"""The third fidelity round, live: generated netlists (``tests/regression3/generate.py``)
through the installed ngspice and ``cnnpath simulate``, held to the round's criterion
(``tests/regression3/check.py``): every vector ngspice writes, waveforms within 0.5 % of
their swing, crossings within max(0.3 % of their time, 1e-4 TSTOP), each case in 240 s.

An ill-conditioned oscillator is run as what it is: it must complete with every vector, and
its deviation from ngspice is reported beside ngspice's own, with one resistor changed by
1e-12 relative, not asserted small.
"""

import time

import pytest
from click.testing import CliRunner
from regression3.check import REPORT, failures, figures
from regression3.generate import CASES, relaxation
from waveforms import Waves, run_ngspice

from cnnpath.flows.cli import main
from cnnpath.netlist.reader import read_text

pytestmark = pytest.mark.ngspice

LIMIT = 240.0  # seconds per case, ngspice and cnnpath together


def simulate(netlist, raw):
    """``cnnpath simulate netlist -o raw``; the result (exit code checked by the caller)."""
    return CliRunner().invoke(main, ["simulate", str(netlist), "-o", str(raw), "-q"])


def run_both(exe, text, tmp_path, name="case"):
    """ngspice's and cnnpath's Waves of netlist ``text``, and the seconds both took."""
    netlist = tmp_path / f"{name}.cir"
    netlist.write_text(text)
    start = time.perf_counter()
    run_ngspice(exe, netlist, tmp_path / f"{name}.ng.raw", timeout=LIMIT)
    r = simulate(netlist, tmp_path / f"{name}.cp.raw")
    took = time.perf_counter() - start
    assert r.exit_code == 0, r.output[-2000:]
    return (Waves.from_raw(tmp_path / f"{name}.ng.raw"),
            Waves.from_raw(tmp_path / f"{name}.cp.raw"), took)


@pytest.mark.parametrize("name", list(CASES))
def test_generated_netlist_matches_ngspice(name, ngspice, tmp_path):
    text = CASES[name]
    ref, got, took = run_both(ngspice, text, tmp_path)
    f = figures(ref, got, read_text(text).tran.tstop)
    REPORT.append((name, f["swing"], f["cross"], f"{took:.1f} s"))
    assert not failures(f), failures(f)
    assert took < LIMIT, f"{took:.0f} s"


ILL_CONDITIONED = {
    # one relaxation oscillator whose comparator is a sigmoid of gain 200, gear order 1,
    # about nine periods in 10 us
    "osc_gain200_gear1": (relaxation(1, 200, "gear", tstop="10u").replace("maxord=2",
                                                                           "maxord=1"), 10e-6),
    # twenty of gain 20 in one circuit: each one's edges set the steps of all the others
    "osc20_gain20_trap": (relaxation(20, 20, "trap"), 3e-6),
}


@pytest.mark.parametrize("name", list(ILL_CONDITIONED))
def test_ill_conditioned_oscillator_is_reported_against_ngspice_sensitivity(name, ngspice,
                                                                           tmp_path, capsys):
    text, tstop = ILL_CONDITIONED[name]
    ref, got, _ = run_both(ngspice, text, tmp_path, "osc")
    moved = text.replace("x0 c0 osc rr=10k", "x0 c0 osc rr=10000.00000001")  # 1e-12 relative
    assert moved != text
    netlist = tmp_path / "moved.cir"
    netlist.write_text(moved)
    run_ngspice(ngspice, netlist, tmp_path / "moved.raw", timeout=LIMIT)
    own = figures(ref, Waves.from_raw(tmp_path / "moved.raw"), tstop)
    ours = figures(ref, got, tstop)
    assert not ours["missing"] and ours["vectors"] == len(got.nodes) + len(got.currents)
    REPORT.append((f"{name} (reported)", ours["swing"], ours["cross"],
                   f"ngspice's own {own['swing']:.2g} / {own['cross']:.2g}"))
    with capsys.disabled():
        print(f"\n{name}: worst crossing {ours['cross']:.3g} x tolerance (ngspice against "
              f"itself, one resistor 1e-12 off: {own['cross']:.3g} x); worst waveform "
              f"{ours['swing']:.3g} x 0.5 % of the swing (ngspice's own: {own['swing']:.3g} x)")
