"""Shared fixtures: the ngspice executable, engine runs of the reference netlists, a summary.

The ``ngspice`` fixture skips with a visible reason when ngspice is missing, except under
``CI=true`` where its absence fails the test. ``FIDELITY`` collects rows that the test
session prints at the end (accepted points and worst deviation against ngspice).
"""

import os
import shutil

import pytest

NGSPICE = "/usr/bin/ngspice"
FIDELITY = []


def find_ngspice():
    """Path of the ngspice executable, or None."""
    if os.access(NGSPICE, os.X_OK):
        return NGSPICE
    return shutil.which("ngspice")


@pytest.fixture(scope="session")
def ngspice():
    exe = find_ngspice()
    if exe is None:
        if os.environ.get("CI") == "true":
            pytest.fail(f"ngspice is required under CI=true but neither {NGSPICE} nor "
                        "ngspice on PATH exists")
        pytest.skip(f"ngspice is not installed ({NGSPICE} missing): live cross-check skipped")
    return exe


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
    if not FIDELITY:
        return
    tr = terminalreporter
    tr.section("engine fidelity against ngspice")
    tr.write_line(f"{'case':<16} {'source':<7} {'points ng':>9} {'points cnn':>10} "
                  f"{'worst crossing (s)':>18} {'swing dev':>10}")
    for row in FIDELITY:
        tr.write_line(f"{row['case']:<16} {row['source']:<7} {row['points'][0]:>9} "
                      f"{row['points'][1]:>10} {row['worst_cross']:>18.3g} {row['swing']:>10.2e}")
