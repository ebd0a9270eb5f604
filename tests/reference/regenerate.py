"""Rebuild the reference netlists of this folder and their ngspice rawfiles.

    python3 tests/reference/regenerate.py [--ngspice /usr/bin/ngspice] [--only NAME ...]

Each case is written as ``<name>.cir`` and run with ``ngspice -b -r <name>.raw``. ``CASES``
also tells the tests how to compare: ``linear`` waveforms within a fraction of the swing,
``cells`` by the crossing times of 1.2 V. The cell law is the calibrated one
(devices/cell_params.json), written as the closed abs() sum.
"""

import argparse
import sys
from dataclasses import dataclass
from io import StringIO
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE.parent.parent), str(HERE.parent)]

from cnnpath.devices.cell import load_params  # noqa: E402
from cnnpath.netlist.compile_map import law_text, write_map_netlist  # noqa: E402
from cnnpath.netlist.maps import from_free  # noqa: E402
from cnnpath.netlist.units import format_value  # noqa: E402

BE = ".options method=gear maxord=1"
TRAP = ".options method=trap"


@dataclass(frozen=True)
class Case:
    """A reference netlist: its name, how to compare it, and its text."""

    name: str
    kind: str  # "linear" or "cells"
    text: str

    @property
    def netlist(self):
        return HERE / f"{self.name}.cir"

    @property
    def raw(self):
        return HERE / f"{self.name}.raw"


def rc_pulse(options):
    return "\n".join([
        "rc low-pass driven by a pulse (tau = 100 ns)",
        "v1 in 0 PULSE(0 1 10n 2n 2n 200n 500n)",
        "r1 in out 1k",
        "c1 out 0 100p",
        options,
        ".tran 1n 1u",
        ".end", ""])


def rc_ladder(options, sections=10):
    lines = ["rc ladder of %d sections driven by a pulse" % sections,
             "v1 n0 0 PULSE(0 1 5n 5n 5n 300n)"]
    for k in range(sections):
        lines += [f"r{k + 1} n{k} n{k + 1} 1k", f"c{k + 1} n{k + 1} 0 10p"]
    return "\n".join(lines + [options, ".tran 1n 1u", ".end", ""])


def pwl_corners():
    """The PWL whose 20 ns corner a plain step reaches: ngspice schedules no later corner."""
    return "\n".join([
        "rc low-pass driven by a pwl, corners after 20 ns unscheduled (tau = 100 ns)",
        "v1 in 0 PWL(0 0 10n 1 15n 1 20n 0 25n 0.5 30n 0.5 35n 0)",
        "r1 in a 1k",
        "c1 a 0 100p",
        ".tran 2n 100n",
        ".end", ""])


def sin_exp():
    """A damped, delayed SIN voltage and an EXP current (delays off the step grid)."""
    return "\n".join([
        "rc network driven by a sin voltage and an exp current",
        "v1 in 0 SIN(0.5 1 20meg 17.3n 1e7 30)",
        "r1 in a 1k",
        "c1 a 0 100p",
        "i1 0 b EXP(0 1m 10.3n 5n 40.7n 8n)",
        "r2 b a 3k",
        "rb b 0 1k",
        ".tran 1n 200n",
        ".end", ""])


def power_law(options):
    """Power laws driven negative: ngspice's a^b is |a|^b (a cubic load that only sinks
    current, a V^1.5 load defined below 0 V) and its derivative b*pwr(a, b-1)."""
    return "\n".join([
        "power-law B loads driven through 1.5 V of negative swing",
        "v1 in 0 PWL(0 0 100n 1.5 300n -1.5 500n 1.2 700n -1)",
        "r1 in a 1k",
        "c1 a 0 20p",
        "b1 a 0 I=1e-4*V(a)^3",
        "r2 in b 1k",
        "c2 b 0 20p",
        "b2 b 0 I=3e-4*V(b)^1.5",
        options,
        ".tran 1n 800n",
        ".end", ""])


def cell_chain(options, cells=40, tstop="1u"):
    """A chain of bistable cells at V_L, cell 0 kicked by a 40 uA pulse."""
    p = load_params()
    vl, _ = p.stable_states()
    lines = [f"chain of {cells} bistable cells (calibrated law), 40 uA kick into cell 0",
             f".param ci={format_value(p.c_i)} ib={format_value(p.ib)}",
             ".subckt cell n", "ci n 0 {ci}", "ib 0 n {ib}",
             f"bj n 0 I={{{law_text(p)}}}", ".ends cell"]
    lines += [f"x{k} n{k} cell" for k in range(cells)]
    lines += [f"r{k} n{k} n{k + 1} {format_value(1.0 / p.g)}" for k in range(cells - 1)]
    lines.append("istim 0 n0 PULSE(0 40u 1n 1n 1n 100n 0)")
    vals = [f"V(n{k})={format_value(vl)}" for k in range(cells)]
    lines += [".ic " + " ".join(vals[i:i + 8]) for i in range(0, cells, 8)]
    return "\n".join(lines + [options, f".tran 1n {tstop} uic", ".end", ""])


def diode_jump():
    """An exponential diode whose conductance jumps from 4e-11 S by 20 orders or more in one
    Newton step (8.2e20 S in the first transient step; about 1e40 S in the operating point
    without uic): a diagonal change no low-rank update survives. Default trapezoidal, uic."""
    return "\n".join([
        "exponential diode: its conductance jumps by 20 orders or more in one newton step",
        "v1 in 0 DC 3",
        "r1 in a 1k",
        "b1 a 0 I=1e-12*(exp(V(a)/0.026)-1)",
        "c1 a 0 1f",
        "r2 a b 2k",
        "c2 b 0 5p",
        ".tran 1n 200n uic",
        ".end", ""])


def oscillator(options, tstop):
    """A relaxation oscillator: a B-source comparator (gain 100, output +-1 V), p from a
    divider of its output, n from an RC integrator (1 us) of it; period about 2 us. Each flip
    is a step across a fold of the implicit equation o1 = f(o1/2 - n): Newton wanders for tens
    of iterations, its exp() argument far beyond 700 (ngspice's limited exp)."""
    return "\n".join([
        "relaxation oscillator: B-source comparator, divider to p, RC integrator to n",
        "bop o1 0 V=2/(1+exp(-200*(V(p)-V(n))))-1",
        "r1 o1 p 10k", "r2 p 0 10k", "r3 o1 n 10k", "c1 n 0 100p",
        ".ic V(n)=0.1", options, f".tran 10n {tstop} uic", ".end", ""])


def reader_forms():
    """Forms ngspice 39 reads that a reader may reject: braces inside a B expression, ``AC``
    on a source in a transient, options given as ``.opt``."""
    return "\n".join([
        "diode with braced parameters, a source with AC, .opt options",
        ".param is=1e-14 vt=0.026",
        "v1 in 0 DC 0 AC 1 PULSE(0 1 2n 3n 3n 20n 0)",
        "r1 in a 1k",
        "b1 a 0 I={is}*(exp(V(a)/{vt})-1)",
        "c1 a 0 10p",
        ".opt reltol=1e-4 trtol=7",
        ".tran 0.5n 60n",
        ".end", ""])


MOS_MODELS = (".model nch nmos (level=1 vto=0.7 kp=110u gamma=0.4 phi=0.65 lambda=0.04)",
              ".model pch pmos (level=1 vto=-0.7 kp=50u gamma=0.5 phi=0.65 lambda=0.05 "
              "is=1e-13)")


def mos_ring():
    """A 5-stage ring oscillator of level-1 CMOS inverters with 20 fF loads, started from
    alternating initial conditions (UIC), the supply drifting from 3.3 V to 3.4 V (held
    constant, it would differ from ngspice's by a rounding unit against a zero swing)."""
    return "\n".join([
        "5-stage ring oscillator",
        "v1 vdd 0 pwl(0 3.3 20n 3.4)",
        ".subckt inv a y vdd",
        "mn y a 0 0 nch w=2u l=1u",
        "mp y a vdd vdd pch w=5u l=1u",
        "c1 y 0 20f",
        ".ends inv",
        *[f"x{k} n{k} n{k % 5 + 1} vdd inv" for k in range(1, 6)],
        ".ic v(n1)=0 v(n2)=3.3 v(n3)=0 v(n4)=3.3 v(n5)=0",
        *MOS_MODELS,
        ".tran 0.05n 20n uic", ".end", ""])


def cell_grid(n=9, options=BE):
    """An all-free n x n map compiled by the map compiler, target at the centre."""
    out = StringIO()
    m = from_free(np.ones((n, n), dtype=bool), source=f"open {n}x{n}")
    write_map_netlist(m, (n // 2, n // 2), out)
    text = out.getvalue()
    return text if options == BE else text.replace(BE, options)


CASES = [
    Case("rc_pulse_be", "linear", rc_pulse(BE)),
    Case("rc_pulse_trap", "linear", rc_pulse(TRAP)),
    Case("rc_ladder_be", "linear", rc_ladder(BE)),
    Case("rc_ladder_trap", "linear", rc_ladder(TRAP)),
    Case("power_law_trap", "linear", power_law(TRAP)),
    Case("chain40_be", "cells", cell_chain(BE)),
    Case("chain40_trap", "cells", cell_chain(TRAP)),
    Case("grid9_be", "cells", cell_grid(9, BE)),
    Case("grid9_trap", "cells", cell_grid(9, TRAP)),
    Case("diode_jump", "linear", diode_jump()),
    Case("pwl_corners", "linear", pwl_corners()),
    Case("sin_exp", "linear", sin_exp()),
    Case("reader_forms", "linear", reader_forms()),
    # compared as "linear": every node within 0.5 % of its swing on ngspice's time points; BE
    # stops after 7 flips (later flips hang on Newton's wandering, see test_bsource_conv.py)
    Case("osc_be", "linear", oscillator(BE, "7.5u")),
    Case("osc_trap", "linear", oscillator(TRAP, "20u")),
    Case("mos_ring_trap", "linear", mos_ring()),
]


def main(argv=None):
    from waveforms import run_ngspice

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ngspice", default="ngspice", help="ngspice executable")
    ap.add_argument("--only", nargs="*", help="case names to rebuild (default: all)")
    args = ap.parse_args(argv)
    for case in CASES:
        if args.only and case.name not in args.only:
            continue
        case.netlist.write_text(case.text)
        run_ngspice(args.ngspice, case.netlist, case.raw)
        print(f"{case.name}: {case.raw.stat().st_size / 1e3:.0f} kB")


if __name__ == "__main__":
    main()
