"""Wave speed with the circuit engine: Table 1, step convergence, stability, pinning, CLI."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from cnnpath.devices.calibrate import TABLE1_IB, TABLE1_TP
from cnnpath.devices.cell import CellParams, load_params
from cnnpath.devices.chain import reference_tp
from cnnpath.flows import speed
from cnnpath.flows.cli import main
from cnnpath.mna import Simulator

# Tiny chain: 12 cells, t_p from the crossings of cells 4..8, at I_B = 15 uA, law below.
# Stored from the reference integrator at a 0.05 ns step; regenerate with
#   python3 -c "from cnnpath.devices.chain import reference_tp; from tests.test_speed import TINY;
#   print(reference_tp([TINY], [15e-6], n_cells=12, first=4, last=8, h=0.05e-9)[0, 0])"
TINY = CellParams(j_v=(0.0, 1.0, 1.5, 2.0), j_i=(0.0, 20e-6, 4e-6, 30e-6), ib=15e-6)
TINY_TP = 6.587044023080839e-08


def test_tiny_chain_matches_the_stored_reference():
    cross, stats = speed.front(TINY, 15e-6, n_cells=12, last=8)
    assert (cross[8] - cross[4]) / 4 == pytest.approx(TINY_TP, rel=1e-4)
    assert stats["rejected"] == 0 and np.all(np.diff(cross[:9]) > 0)


@pytest.mark.slow
def test_engine_reproduces_table1_at_every_bias():
    p = load_params()
    tp = np.array([speed.measure_tp(p, ib) for ib in TABLE1_IB])
    assert np.all(np.isfinite(tp))  # a stimulated wave propagates at every Table 1 bias
    assert np.abs(tp / TABLE1_TP - 1).max() < 0.03
    ref = reference_tp([p], TABLE1_IB)[0]
    assert np.abs(tp / ref - 1).max() < 0.005  # engine and reference integrator agree


def test_default_step_is_converged():
    p = load_params()
    a = speed.measure_tp(p, 23e-6)
    b = speed.measure_tp(p, 23e-6, tstep=speed.TSTEP / 2)
    assert abs(a / b - 1) < 0.005
    be = speed.measure_tp(p, 23e-6, method="gear", tstep=1e-9)
    assert abs(be / b - 1) > 0.01  # backward Euler at 1 ns is visibly off


def test_a_strip_front_travels_like_the_chain():
    p = load_params()
    cross1, _ = speed.front(p, 22e-6, n_cells=16, last=12)
    cross3, _ = speed.front(p, 22e-6, n_cells=16, last=12, rows=3)
    assert cross3[4:13] == pytest.approx(cross1[4:13], rel=1e-6)


def test_no_spontaneous_switching_at_23uA_without_stimulus():
    p = load_params()
    sim = Simulator(speed.strip_circuit(p, 23e-6, rows=4, cols=4, stim=0.0))
    res = sim.tran(1e-9, 2e-6, uic=True, record=False, crossing_level=p.vw)
    assert np.all(np.isnan(res.crossings))
    assert np.abs(res.final - p.stable_states(23e-6)[0]).max() < 1e-6


def test_pinning_coupling_brackets_the_reference():
    p = load_params()
    gmin = speed.pinning_coupling(p, 21e-6, rtol=1e-2)
    assert 0.1 * p.g < gmin < p.g
    above = reference_tp([p], [21e-6], n_cells=14, first=5, last=10, g=1.03 * gmin)[0, 0]
    below = reference_tp([p], [21e-6], n_cells=14, first=5, last=10, g=0.97 * gmin)[0, 0]
    assert np.isfinite(above) and np.isnan(below)
    assert not speed.propagates(p, 21e-6, 0.9 * gmin) and speed.propagates(p, 21e-6, 1.1 * gmin)


def test_speed_json_keys_and_units(tmp_path):
    out = tmp_path / "speed.json"
    r = CliRunner().invoke(main, ["speed", "--ib", "21u,23u", "--json", str(out)])
    assert r.exit_code == 0, r.output
    doc = json.loads(out.read_text())
    assert set(doc) == {"VL", "VH", "points"}
    assert doc["VL"] == pytest.approx(0.97, abs=0.01) and doc["VH"] == pytest.approx(1.75, abs=0.01)
    assert [pt["ib"] for pt in doc["points"]] == [21e-6, 23e-6]
    for pt in doc["points"]:
        assert set(pt) == {"ib", "tp", "cp"} and pt["cp"] == pytest.approx(1 / pt["tp"])
    assert doc["points"][0]["tp"] == pytest.approx(16.92e-9, rel=0.03)
    assert "Table 1" in r.output  # the terminal table is still printed


def test_speed_json_to_stdout_is_pure_json():
    r = CliRunner().invoke(main, ["speed", "--ib", "22u", "--reference", "--json", "-"])
    assert r.exit_code == 0
    assert json.loads(r.output)["points"][0]["tp"] == pytest.approx(13.43e-9, rel=0.03)


@pytest.mark.parametrize("bad", ["abc", "21u,x", "30u", "-1u", ","])
def test_bad_ib_values_exit_2(bad):
    r = CliRunner().invoke(main, ["speed", "--ib", bad])
    assert r.exit_code == 2
    assert "Traceback" not in r.output


def test_bad_params_file_exits_2(tmp_path):
    f = tmp_path / "p.json"
    f.write_text("{")
    r = CliRunner().invoke(main, ["speed", "--params", str(f)])
    assert r.exit_code == 2 and "p.json" in r.output
