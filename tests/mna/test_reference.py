"""The engine against stored ngspice 39 output (tests/reference, rebuilt by regenerate.py).

``waveforms.check_faithful`` holds each case to tolerances set at ten times the deviation
achieved; the tests below it inject the smallest faults the project cares about and check
that the comparison sees each one.
"""

import numpy as np
import pytest
from conftest import FIDELITY
from reference.regenerate import CASES
from waveforms import ACHIEVED, Waves, check_faithful, crossing_times, tolerances

BY_NAME = {c.name: c for c in CASES}


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.name)
def test_matches_stored_ngspice_output(case, engine_runs):
    ref = Waves.from_raw(case.raw)
    got, _ = engine_runs(case)
    r = check_faithful(case.name, case.kind, ref, got)
    FIDELITY.append({"case": case.name, "source": "stored", **r})


def test_every_case_has_measured_tolerances():
    assert sorted(ACHIEVED) == sorted(BY_NAME)
    for name in ACHIEVED:  # far below a 0.4 % gain error and one ns of crossing shift
        tol = tolerances(name)
        assert tol.swing < 1e-6 and tol.current < 1e-6 and tol.time < 1e-8
        assert tol.cross < 1e-15


def test_stored_rawfiles_hold_the_vectors_the_checks_need():
    """The linear cases carry a branch current, the cell cases cross 1.2 V everywhere."""
    for case in CASES:
        ref = Waves.from_raw(case.raw)
        if case.kind == "linear":
            assert list(ref.currents) in (["v1"], ["bop"]), case.name
        else:
            assert np.isfinite(crossing_times(ref.time, ref.voltages)).all(), case.name


# --------------------------------------------------------------- faults the comparison must see
def _copy(w, time=None, nodes=None, voltages=None, currents=None):
    return Waves(w.time if time is None else time, w.nodes if nodes is None else nodes,
                 w.voltages if voltages is None else voltages,
                 w.currents if currents is None else currents)


def _gain_on_node(w):
    v = w.voltages.copy()
    v[:, -1] *= 1.004
    return _copy(w, voltages=v)


def _gain_on_current(w):
    return _copy(w, currents={b: 1.004 * i for b, i in w.currents.items()})


def _drop_node(w):
    return _copy(w, nodes=w.nodes[:-1], voltages=w.voltages[:, :-1])


def _rename_nodes(w):
    return _copy(w, nodes=[f"other_{n}" for n in w.nodes])


def _drop_current(w):
    return _copy(w, currents={})


def _extra_point(w):
    k = len(w.time) // 2
    t = np.insert(w.time, k, 0.5 * (w.time[k - 1] + w.time[k]))
    v = np.insert(w.voltages, k, 0.5 * (w.voltages[k - 1] + w.voltages[k]), axis=0)
    i = {b: np.insert(c, k, 0.5 * (c[k - 1] + c[k])) for b, c in w.currents.items()}
    return _copy(w, time=t, voltages=v, currents=i)


def _missing_point(w):
    k = len(w.time) // 2
    return _copy(w, time=np.delete(w.time, k), voltages=np.delete(w.voltages, k, axis=0),
                 currents={b: np.delete(c, k) for b, c in w.currents.items()})


def _shift_one_point(w):
    t = w.time.copy()
    k = len(t) // 2
    t[k] += 1e-3 * (t[k + 1] - t[k])
    return _copy(w, time=t)


FAULTS = {  # name -> (fault, the failure message it must produce)
    "gain 0.4 % on one node": (_gain_on_node, "voltages off"),
    "gain 0.4 % on the current": (_gain_on_current, "currents off"),
    "a node dropped": (_drop_node, "missing"),
    "no node shared": (_rename_nodes, "missing"),
    "the current dropped": (_drop_current, r"missing: \['i\(v1\)'\]"),
    "one extra time point": (_extra_point, "accepted points"),
    "one time point missing": (_missing_point, "accepted points"),
    "one time point moved": (_shift_one_point, "time points off"),
}


@pytest.mark.parametrize("fault", list(FAULTS), ids=list(FAULTS))
@pytest.mark.parametrize("name", ["rc_pulse_be", "rc_ladder_trap"])
def test_comparison_fails_on_an_injected_fault(name, fault, engine_runs):
    case = BY_NAME[name]
    ref = Waves.from_raw(case.raw)
    got, _ = engine_runs(case)
    check_faithful(name, case.kind, ref, got)  # the fault, not the run, makes it fail
    inject, message = FAULTS[fault]
    with pytest.raises(AssertionError, match=message):
        check_faithful(name, case.kind, ref, inject(got))


@pytest.mark.parametrize("fault", ["gain 0.4 % on one node", "a node dropped",
                                   "one extra time point", "one time point moved"])
def test_cell_comparison_fails_on_an_injected_fault(fault, engine_runs):
    case = BY_NAME["chain40_trap"]
    ref = Waves.from_raw(case.raw)
    got, _ = engine_runs(case)
    inject, message = FAULTS[fault]
    with pytest.raises(AssertionError, match=message):
        check_faithful(case.name, case.kind, ref, inject(got))


def test_a_crossing_shifted_by_a_femtosecond_fails(engine_runs):
    """Crossings are held to 10 x achieved: moving one cell's wave by 1 fs is seen."""
    case = BY_NAME["chain40_trap"]
    ref = Waves.from_raw(case.raw)
    got, _ = engine_runs(case)
    k = ref.nodes.index("n20")
    v = got.voltages.copy()
    v[:, k] = np.interp(got.time - 1e-15, got.time, v[:, k])
    assert tolerances(case.name).cross < 1e-15
    with pytest.raises(AssertionError, match="crossing off|voltages off"):
        check_faithful(case.name, case.kind, ref, _copy(got, voltages=v))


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
