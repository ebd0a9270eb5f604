"""The engine against stored ngspice 39 output (tests/reference, rebuilt by regenerate.py)."""

import numpy as np
import pytest
from conftest import FIDELITY
from reference.regenerate import CASES
from waveforms import Waves, check_faithful, crossing_times

BY_NAME = {c.name: c for c in CASES}


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.name)
def test_matches_stored_ngspice_output(case, engine_runs):
    ref = Waves.from_raw(case.raw)
    got, _ = engine_runs(case)
    r = check_faithful(case.kind, ref, got)
    FIDELITY.append({"case": case.name, "source": "stored", **r})


@pytest.mark.parametrize("name", ["chain40_be", "chain40_trap", "grid9_be", "grid9_trap"])
def test_step_sequence_is_ngspices(name, engine_runs):
    """Same accepted time points as ngspice, crossings to rounding: a faithful step control.

    A changed step rule (LTE, breakpoints, order raising, the Newton iterate kept) moves
    points by far more than 1e-15 s; rounding does not.
    """
    case = BY_NAME[name]
    ref = Waves.from_raw(case.raw)
    got, _ = engine_runs(case)
    assert len(got.time) == len(ref.time)
    assert np.abs(got.time - ref.time).max() <= 1e-15
    cr = crossing_times(ref.time, ref.voltages)
    cg = crossing_times(got.time, got.select(ref.nodes))
    assert np.isfinite(cr).all()
    assert np.abs(cg - cr).max() <= 1e-13


@pytest.mark.parametrize("name, points", [("pwl_corners", 64), ("sin_exp", 208)])
def test_source_cases_take_ngspices_exact_time_points(name, points, engine_runs):
    """Source breakpoints as ngspice schedules them: the same points, to rounding."""
    ref = Waves.from_raw(BY_NAME[name].raw)
    got, _ = engine_runs(BY_NAME[name])
    assert len(ref.time) == points and len(got.time) == points
    assert np.all(np.abs(got.time - ref.time) <= 1e-12 * ref.time)


def test_reference_files_are_current():
    """The stored netlists are exactly what regenerate.py writes (cell law included)."""
    for case in CASES:
        assert case.netlist.read_text() == case.text, f"{case.name}: run regenerate.py"
        assert case.raw.stat().st_size > 0


def test_chain_front_travels_at_the_calibrated_speed():
    """The stored chain is a real trigger wave: every cell switches, one t_p apart."""
    ref = Waves.from_raw(BY_NAME["chain40_be"].raw)
    cr = crossing_times(ref.time, ref.select([f"n{k}" for k in range(40)]))
    assert np.all(np.diff(cr) > 0)
    tp = np.diff(cr[10:30]).mean()
    assert 14e-9 < tp < 20e-9  # Table 1: 16.92 ns at 21 uA (BE at 1 ns is a little slow)
