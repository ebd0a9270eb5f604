"""The Table 1 fit: construction of the law, the reference integrator, the shipped result.

These hold the fit to the project's own integrator and to its earlier output (the shipped
devices/cell_params.json): regression checks. The independent check of the shipped law
against Table 1, through ngspice, is tests/devices/test_table1_ngspice.py.
"""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from cnnpath.devices.calibrate import (IB0, LOWER, START, TABLE1_IB, TABLE1_TP, UPPER, VH, VL,
                               calibrate, law_from)
from cnnpath.devices.cell import load_params
from cnnpath.devices.chain import reference_tp
from cnnpath.flows.cli import main


@pytest.mark.parametrize("corner", [START, LOWER, UPPER, 0.5 * (LOWER + UPPER)])
def test_every_theta_in_the_bounds_gives_a_plausible_law_with_exact_states(corner):
    p = law_from(corner)
    assert p.problems() == []
    vl, vh = p.stable_states(IB0)
    assert vl == pytest.approx(VL, abs=1e-6) and vh == pytest.approx(VH, abs=1e-6)
    assert p.peak[1] > 23e-6 and p.J(0.0) == 0.0


def test_reference_integrator_is_step_and_geometry_converged():
    p = load_params()
    ibs = [18e-6, 23e-6]
    base = reference_tp([p], ibs)[0]
    half = reference_tp([p], ibs, h=0.1e-9)[0]
    longer = reference_tp([p], ibs, n_cells=50, first=20, last=40)[0]
    assert np.abs(half / base - 1).max() < 1e-4
    assert np.abs(longer / base - 1).max() < 1e-4


def test_shipped_parameters_reproduce_table1_with_the_reference_integrator():
    tp = reference_tp([load_params()], TABLE1_IB)[0]
    assert np.abs(tp / TABLE1_TP - 1).max() < 0.01


def test_batched_chains_equal_single_runs():
    p, q = load_params(), law_from(START)
    both = reference_tp([p, q], [19e-6, 22e-6])
    assert both[1] == pytest.approx(reference_tp([q], [19e-6, 22e-6])[0], rel=1e-12)
    assert both[0] == pytest.approx(reference_tp([p], [19e-6, 22e-6])[0], rel=1e-12)


@pytest.mark.slow
def test_calibrate_command_is_deterministic_and_reproduces_the_shipped_file(tmp_path):
    out = tmp_path / "params.json"
    r = CliRunner().invoke(main, ["calibrate", "-o", str(out)])
    assert r.exit_code == 0, r.output
    assert "max |residual|" in r.output
    assert all(f"{ib * 1e6:8.1f}   " in r.output for ib in TABLE1_IB)
    written = json.loads(out.read_text())
    shipped = json.loads(load_params().to_json())
    assert written == shipped
    assert not written["provisional"]


def test_calibrate_progress_reports_and_bounded_evaluations():
    seen = []
    fit = calibrate(progress=lambda k, n: seen.append(k), max_evals=4)
    assert seen == [1, 2, 3, 4][:len(seen)] and 2 <= len(seen) <= 4
    assert fit.params.problems() == [] and len(fit.report()) == 9
