"""The reference netlists run live through the installed ngspice and the engine, compared."""

import shutil

import pytest
from conftest import FIDELITY, require_ngspice, under_ci
from reference.regenerate import CASES
from waveforms import Waves, check_faithful, run_ngspice

pytestmark = pytest.mark.ngspice


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.name)
def test_engine_matches_installed_ngspice(case, ngspice, engine_runs, tmp_path):
    netlist = tmp_path / case.netlist.name
    shutil.copy(case.netlist, netlist)
    raw = tmp_path / "out.raw"
    run_ngspice(ngspice, netlist, raw, timeout=120)
    got, _ = engine_runs(case)
    r = check_faithful(case.name, case.kind, Waves.from_raw(raw), got)
    FIDELITY.append({"case": case.name, "source": "live", **r})


@pytest.mark.parametrize("ci, outcome", [
    ("true", pytest.fail.Exception), ("1", pytest.fail.Exception),
    ("", pytest.skip.Exception), ("false", pytest.skip.Exception)])
def test_missing_ngspice_fails_under_ci_and_skips_otherwise(monkeypatch, ci, outcome):
    monkeypatch.setenv("CI", ci)
    assert under_ci() == (outcome is pytest.fail.Exception)
    with pytest.raises(outcome, match="ngspice"):
        require_ngspice(None)
    assert require_ngspice("/opt/ngspice") == "/opt/ngspice"
