"""What one Newton iteration of a general circuit costs, function by function (cProfile).

    python3 benchmarks/iteration_profile.py [--cases adder_2,inv_40,roessler_17] [--top 25]

Writes each case of benchmarks/general.py (the same seeded netlist), runs its transient once
in this process (numba, SciPy's modules and the caches loaded), then again under cProfile, and
prints the engine CPU per Newton iteration without the profiler, the Python function calls per
iteration with it, and the functions with the most own time: calls and microseconds per
iteration (the profiler's overhead included: read them as shares, not absolute costs).
"""

import argparse
import cProfile
import pstats
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from general import CASES, write_case  # noqa: E402
from small import selected  # noqa: E402

from cnnpath.mna import Simulator  # noqa: E402
from cnnpath.netlist.reader import read_file  # noqa: E402


def run(circuit):
    tr = circuit.tran
    sim = Simulator(circuit)
    t = time.process_time()
    res = sim.tran(tr.tstep, tr.tstop, tstart=tr.tstart, tmax=tr.tmax, uic=tr.uic,
                   record=False)
    return time.process_time() - t, res.stats["newton_iterations"]


def profile(name, work, top):
    net = work / f"{name}.cir"
    write_case(name, net)
    circuit = read_file(str(net))
    run(circuit)  # loads what the run needs once
    cpu, its = run(circuit)
    prof = cProfile.Profile()
    prof.enable()
    run(circuit)
    prof.disable()
    stats = pstats.Stats(prof).stats
    calls = sum(v[1] for v in stats.values())
    lines = [f"## {name}: {its} Newton iterations, {1e6 * cpu / its:.0f} us of CPU each "
             f"(unprofiled), {calls / its:.0f} function calls each", "",
             "| function | calls / iteration | own us / iteration (profiled) |", "|---|---|---|"]
    rows = sorted(stats.items(), key=lambda kv: -kv[1][2])[:top]
    for (path, line, func), (_, ncalls, own, _, _) in rows:
        where = f"{Path(path).parent.name}/{Path(path).name}:{line}" if line else "~"
        lines.append(f"| {where} {func} | {ncalls / its:.2f} | {1e6 * own / its:.1f} |")
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default="adder_2,inv_40,roessler_17",
                    help="comma-separated: " + ", ".join(CASES))
    ap.add_argument("--top", type=int, default=25, help="functions listed per case")
    args = ap.parse_args()
    names = selected(ap, args.cases, CASES)
    with tempfile.TemporaryDirectory() as tmp:
        print("\n\n".join(profile(n, Path(tmp), args.top) for n in names))


if __name__ == "__main__":
    main()
