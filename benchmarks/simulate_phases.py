"""Where the wall time of one ``cnnpath simulate`` goes, phase by phase, in one process.

    python3 benchmarks/simulate_phases.py NETLIST [--runs 3]
    python3 benchmarks/simulate_phases.py --grid 80 --tstop 3u     # grid.py's netlist

Times, as ``cnnpath simulate NETLIST -o OUT.raw`` does them: the imports, reading the netlist,
building the simulator (flattening and the MNA system), the transient run with the binary
rawfile streamed, and closing the file; then the engine's counters. With ``--runs`` the file
is read and simulated that many times in fresh simulators (imports once) and the medians are
printed.
"""

import time

T0 = time.perf_counter()
import argparse  # noqa: E402
import statistics  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import sys  # noqa: E402

from cnnpath.flows.cmd_simulate import raw_variables  # noqa: E402
from cnnpath.mna import RawWriter, Simulator  # noqa: E402
from cnnpath.netlist.reader import read_file  # noqa: E402

T_IMPORT = time.perf_counter() - T0


def run(netlist, out):
    t = [time.perf_counter()]
    c = read_file(netlist)
    t.append(time.perf_counter())
    sim = Simulator(c)
    t.append(time.perf_counter())
    names, types = raw_variables(sim)
    w = RawWriter(out, c.title, names, types)
    buf = []

    def flush():
        if buf:
            w.add_points(buf)
            buf.clear()

    def on_point(tt, x):
        buf.append((tt, x))
        if len(buf) >= 256:
            flush()

    tr = c.tran
    res = sim.tran(tr.tstep, tr.tstop, tstart=tr.tstart, tmax=tr.tmax, uic=tr.uic,
                   record=False, on_point=on_point)
    t.append(time.perf_counter())
    flush()
    w.close()
    t.append(time.perf_counter())
    return np.diff(t), res.stats


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("netlist", nargs="?")
    ap.add_argument("--grid", type=int, help="instead of NETLIST: grid.py's open N x N grid")
    ap.add_argument("--tstop", default="3u", help="TSTOP of the --grid netlist")
    ap.add_argument("--runs", type=int, default=3)
    args = ap.parse_args()
    if (args.netlist is None) == (args.grid is None):
        ap.error("give a NETLIST or --grid N")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        netlist = args.netlist
        if args.grid:
            sys.path.insert(0, str(Path(__file__).resolve().parent))
            from grid import write_grid
            from cnnpath.netlist.units import parse_value
            netlist = Path(tmp) / "grid.cir"
            write_grid(netlist, args.grid, parse_value(args.tstop))
        for _ in range(args.runs):
            dt, stats = run(netlist, Path(tmp) / "out.raw")
            rows.append(dt)
    med = [statistics.median(col) for col in zip(*rows)]
    print("| phase | s (median of %d) |" % args.runs)
    print("|---|---|")
    print(f"| imports (once) | {T_IMPORT:.3f} |")
    for name, v in zip(("read netlist", "flatten + MNA system", "transient (rawfile streamed)",
                        "close rawfile"), med):
        print(f"| {name} | {v:.3f} |")
    keys = ("accepted", "newton_iterations", "newton_reused", "solves", "solves_skipped",
            "jacobi_sweeps", "factorizations")
    print("\n" + ", ".join(f"{k} {stats.get(k, 0)}" for k in keys))


if __name__ == "__main__":
    main()
