"""MOSFET reverse mode (drain below source for NMOS, above it for PMOS) against ngspice 39,
with the bulk diodes reverse-biased all the run (the bulk beyond every other terminal) and the
drain fed through a resistor, so that the channel current sets a node voltage. Every branch
current is compared against its own peak (a forward bulk diode would otherwise set the scale),
every node voltage within 1 nV, the same accepted points."""

import numpy as np
import pytest
from reference.regenerate import MOS_MODELS
from test_mosfet import run_both
from waveforms import compare

NMOS, PMOS = MOS_MODELS

CASES = {
    "nmos": f"""nmos reverse mode through a drain resistor, bulk diodes off
m1 d g s b nch w=10u l=1u m=2
vdd dd 0 pwl(0 3 10n -2)
rd dd d 500
vg g 0 dc 2.5
vs s 0 dc 0.3
vb b 0 dc -3
{NMOS}
.tran 0.1n 10n
.end
""",
    "pmos": f"""pmos reverse mode through a drain resistor, bulk diodes off
m1 d g s b pch w=20u l=2u
vdd dd 0 pwl(0 -1 10n 4)
rd dd d 500
vg g 0 dc -1
vs s 0 dc 2
vb b 0 dc 5
{PMOS}
.tran 0.1n 10n
.end
""",
}


@pytest.mark.ngspice
@pytest.mark.parametrize("name", list(CASES))
def test_reverse_mode_matches_ngspice(name, ngspice, tmp_path):
    ref, got, _ = run_both(ngspice, CASES[name], tmp_path)
    r = compare(ref, got)
    assert not r["missing"] and r["points"][0] == r["points"][1], r["points"]
    assert r["time"] <= 1e-12
    for n in ref.nodes:
        assert float(np.max(np.abs(got.v(n) - ref.v(n)))) <= 1e-9, n
    # the drain swings through the source: both modes are in the run
    vds = ref.v("d") - ref.v("s")
    assert vds.min() < -0.5 and vds.max() > 0.5
    for b, v in ref.currents.items():
        peak = float(np.max(np.abs(v)))
        err = float(np.max(np.abs(got.currents[b] - v)))
        assert err <= 1e-6 * peak + 1e-15, f"i({b}) off by {err:.3g} A, peak {peak:.3g} A"
    # the channel carries milliamperes; the reverse-biased diodes leak next to nothing
    assert float(np.max(np.abs(ref.currents["vdd"]))) > 1e-4
    assert float(np.max(np.abs(ref.currents["vb"]))) < 1e-9
