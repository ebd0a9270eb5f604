"""ngspice's and the engine's counters on the MOSFET netlists of tests/devices/test_mosfet.py.

    python3 benchmarks/mos_counters.py [--ngspice /usr/bin/ngspice]

Each netlist runs once through ``ngspice -b`` with ``.options acct`` and once through the
engine; the table gives accepted points (ngspice counts t = 0 of a UIC run, the engine does
not), rejected points and transient Newton iterations of both, and the engine's
factorisations and relaxation sweeps.
"""

import argparse
import re
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path[:0] = [str(Path(__file__).resolve().parent.parent / "tests"),
                str(Path(__file__).resolve().parent.parent / "tests" / "devices")]

import test_mosfet as cases  # noqa: E402

from cnnpath.mna import Simulator  # noqa: E402
from cnnpath.netlist.reader import read_text  # noqa: E402


def ngspice_counts(exe, text, folder):
    """(accepted, rejected, transient iterations) that ``.options acct`` reports."""
    net = Path(folder) / "case.cir"
    net.write_text(text.replace(".tran", ".options acct\n.tran", 1))
    out = subprocess.run([exe, "-b", "-r", str(Path(folder) / "case.raw"), str(net)],
                         capture_output=True, text=True, timeout=300, check=True).stdout
    return tuple(int(re.search(key + r" = (\d+)", out).group(1))
                 for key in ("Accepted timepoints", "Rejected timepoints",
                             "Transient iterations"))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ngspice", default="ngspice", help="ngspice executable")
    args = ap.parse_args(argv)
    netlists = dict(cases.RAMPS, inverter=cases.INVERTER, ring=cases.RING,
                    pass10=cases.pass_chain(10), pass10_dominant=cases.dominant_chain(10))
    print("| case | points ngspice / engine | rejected | iterations | factorisations | "
          "sweeps |")
    print("|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as folder:
        for name, text in netlists.items():
            acc, rej, its = ngspice_counts(args.ngspice, text, folder)
            c = read_text(text)
            t = c.tran
            st = Simulator(c).tran(t.tstep, t.tstop, tmax=t.tmax, uic=t.uic, record=False).stats
            print(f"| {name} | {acc} / {st['points']} | {rej} / {st['rejected']} | "
                  f"{its} / {st['newton_iterations']} | {st['factorizations']} | "
                  f"{st['jacobi_sweeps']} |")


if __name__ == "__main__":
    main()
