"""Shared fixtures: the ngspice executable, engine runs of the reference netlists, a summary.

The ``ngspice`` fixture skips with a visible reason when ngspice is missing, except under
CI (``CI`` set to true, 1 or yes) where its absence fails the test. Hypothesis runs
derandomised under CI (profile "ci") and prints the blob that reproduces a failure in both
profiles ("dev" otherwise; ``HYPOTHESIS_PROFILE`` picks one). ``FIDELITY`` collects rows that
the test session prints at the end (figures against ngspice and their tolerances).
"""

import os
import shutil

import pytest
from hypothesis import settings

NGSPICE = "/usr/bin/ngspice"
FIDELITY = []


def under_ci():
    """True when the environment says this is a CI run (CI=true, 1 or yes)."""
    return os.environ.get("CI", "").strip().lower() in ("true", "1", "yes")


settings.register_profile("ci", derandomize=True, print_blob=True)
settings.register_profile("dev", derandomize=False, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci" if under_ci() else "dev"))


def find_ngspice():
    """Path of the ngspice executable, or None."""
    if os.access(NGSPICE, os.X_OK):
        return NGSPICE
    return shutil.which("ngspice")


def require_ngspice(exe):
    """``exe``, or (None) fail under CI, skip with the reason otherwise."""
    if exe is None:
        if under_ci():
            pytest.fail(f"ngspice is required under CI but neither {NGSPICE} nor "
                        "ngspice on PATH exists")
        pytest.skip(f"ngspice is not installed ({NGSPICE} missing): live cross-check skipped")
    return exe


@pytest.fixture(scope="session")
def ngspice():
    return require_ngspice(find_ngspice())


@pytest.fixture(scope="session")
def engine_runs():
    """Engine waveforms of every reference case, computed once: name -> (Waves, stats)."""
    from cnnpath.mna import Simulator
    from cnnpath.netlist.reader import read_file
    from waveforms import Waves

    cache = {}

    def run(case):
        if case.name not in cache:
            c = read_file(case.netlist)
            sim = Simulator(c)
            tr = c.tran
            res = sim.tran(tr.tstep, tr.tstop, tstart=tr.tstart, tmax=tr.tmax, uic=tr.uic,
                           max_wall=600.0)  # a regression fails, never hangs
            cache[case.name] = (Waves.from_result(sim, res), res.stats)
        return cache[case.name]

    return run


def pytest_terminal_summary(terminalreporter):
    from regression3.check import REPORT

    if REPORT:
        terminalreporter.section("third round against ngspice (worst / allowed)")
        for case, swing, cross, note in REPORT:
            terminalreporter.write_line(f"{case:<32} waveform {swing:9.2e}  crossing "
                                        f"{cross:9.2e}  {note}")
    if not FIDELITY:
        return
    from waveforms import tolerances

    tr = terminalreporter
    tr.section("engine fidelity against ngspice (figure / tolerance)")
    tr.write_line(f"{'case':<15} {'source':<6} {'points':>9} {'time (rel)':>19} "
                  f"{'voltage / swing':>19} {'current / swing':>19} {'crossing (s)':>19}")
    for row in FIDELITY:
        tol = tolerances(row["case"])
        def pair(value, limit, applies=True):
            return f"{value:.1e}/{limit:.1e}" if applies else "-"

        tr.write_line(f"{row['case']:<15} {row['source']:<6} {row['points'][1]:>4}/{row['points'][0]:<4} "
                      f"{pair(row['time'], tol.time):>19} {pair(row['swing'], tol.swing):>19} "
                      f"{pair(row['current'], tol.current, row['branches'] > 0):>19} "
                      f"{pair(row['worst_cross'], tol.cross, row['crossed'] > 0):>19}")
