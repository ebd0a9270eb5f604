"""Engine counters on the reference netlists of tests/reference, as a markdown table.

    python3 benchmarks/reference_stats.py
"""

from pathlib import Path

from cnnpath.mna import Simulator
from cnnpath.netlist.reader import read_file

REF = Path(__file__).resolve().parent.parent / "tests" / "reference"
KEYS = ("accepted", "rejected", "newton_iterations", "newton_reused", "factorizations",
        "solves", "solves_skipped", "jacobi_sweeps", "woodbury_columns")


def main():
    print("| case | " + " | ".join(k.replace("_", " ") for k in KEYS) + " |")
    print("|---" * (len(KEYS) + 1) + "|")
    for path in sorted(REF.glob("*.cir")):
        c = read_file(path)
        t = c.tran
        st = Simulator(c).tran(t.tstep, t.tstop, tstart=t.tstart, tmax=t.tmax, uic=t.uic,
                               record=False).stats
        print(f"| {path.stem} | " + " | ".join(str(st[k]) for k in KEYS) + " |")


if __name__ == "__main__":
    main()
