"""Table 1 of the paper through ngspice: the calibration checked by an independent simulator.

For each bias of Table 1, cnnpath writes the t_p measurement chain (``flows.speed.strip_circuit``:
30 cells at V_L, cell 0 held high by 40 uA, trapezoidal integration at TMAX = 0.1 ns) as a
netlist; ngspice runs the six netlists (two at a time); t_p is read from ngspice's waveforms
as the mean interval between the 1.2 V crossings of cells 12..24. The law is fitted to
Table 1 to within 1 % (docs/cell-model.md: max |residual| 0.58 %); ngspice must reproduce
Table 1 to that accuracy, and the reference integrator the calibration used (RK4,
``devices/chain.py``) to 2e-4, ten times the 1.7e-5 measured.
"""

import dataclasses
import subprocess

import numpy as np
import pytest
from waveforms import Waves, crossing_times

from cnnpath.devices.calibrate import TABLE1_IB, TABLE1_TP
from cnnpath.devices.cell import load_params
from cnnpath.devices.chain import FIRST, LAST, reference_tp
from cnnpath.flows.speed import TSTEP, strip_circuit
from cnnpath.netlist.model import Tran
from cnnpath.netlist.writer import write_text

pytestmark = pytest.mark.ngspice

#: The calibration's stated accuracy against Table 1 (docs/cell-model.md, design notes).
CALIBRATION_ACCURACY = 0.01
#: Long enough for the front to pass cell LAST + 1 at the slowest bias (18 uA: ~36 ns a cell).
TSTOP = 1.6e-6


def chain_netlist(params, ib):
    """The speed measurement's chain at ``ib`` as netlist text, with its .tran and options."""
    c = strip_circuit(params, ib)
    c = dataclasses.replace(c, tran=Tran(TSTEP, TSTOP, tmax=TSTEP, uic=True),
                            options={"method": "trap"})
    return write_text(c)


@pytest.fixture(scope="module")
def ngspice_tp(ngspice, tmp_path_factory):
    """t_p (s) at each Table 1 bias, measured from ngspice's waveforms."""
    folder = tmp_path_factory.mktemp("table1")
    params = load_params()
    jobs = []
    for ib in TABLE1_IB:
        net = folder / f"chain_{ib * 1e6:.0f}uA.cir"
        net.write_text(chain_netlist(params, ib))
        jobs.append((net, net.with_suffix(".raw")))
    tp, running = [], []
    for k, (net, raw) in enumerate(jobs):
        running.append(subprocess.Popen([ngspice, "-b", "-r", raw.name, net.name], cwd=folder,
                                        stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                        text=True))
        if len(running) == 2 or k == len(jobs) - 1:
            for p in running:
                out, _ = p.communicate(timeout=300)
                assert p.returncode == 0, out[-2000:]
            running = []
    for net, raw in jobs:
        w = Waves.from_raw(raw)
        cross = crossing_times(w.time, w.select([f"n0_{FIRST}", f"n0_{LAST}"]), params.vw)
        assert np.isfinite(cross).all(), f"{net.name}: the front did not reach cell {LAST}"
        tp.append((cross[1] - cross[0]) / (LAST - FIRST))
    return np.array(tp)


def test_the_netlist_is_the_speed_measurement_chain():
    text = chain_netlist(load_params(), 21e-6)
    assert text.count("\nbj0_") == 30 and text.count("\nrh0_") == 29
    assert "istim0 0 n0_0 dc 4e-05" in text and ".tran 1e-10 1.6e-06 0 1e-10 uic" in text
    assert ".options method=trap" in text


def test_ngspice_reproduces_table1(ngspice_tp):
    dev = ngspice_tp / TABLE1_TP - 1
    for ib, tp, d in zip(TABLE1_IB, ngspice_tp, dev):
        print(f"  {ib * 1e6:.0f} uA: ngspice t_p = {tp * 1e9:.3f} ns ({d:+.2%} from Table 1)")
    assert np.abs(dev).max() <= CALIBRATION_ACCURACY


def test_ngspice_agrees_with_the_calibration_integrator(ngspice_tp):
    ref = reference_tp([load_params()], TABLE1_IB)[0]
    print(f"  ngspice against the reference integrator: {np.abs(ngspice_tp / ref - 1).max():.1e}")
    assert np.abs(ngspice_tp / ref - 1).max() < 2e-4
