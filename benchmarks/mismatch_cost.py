"""What mismatch costs the engine: the room's one-wave solve, nominal against mismatched chips.

    python3 benchmarks/mismatch_cost.py [--start 2,40] [--runs 3]

Runs, in turn, the nominal chip and a chip drawn with sigma_j 2 %, sigma_v 5 mV, sigma_g 5 %,
sigma_ib 1 % (seed 7), ``--runs`` times each in this process; prints the median wall time of
each, their ratio, and the engine counters of one run (they do not vary between runs).
"""

import argparse
import statistics
import time
from pathlib import Path

from cnnpath.flows.solve import solve
from cnnpath.netlist.maps import load_map
from cnnpath.netlist.mismatch import Mismatch

ROOT = Path(__file__).resolve().parents[1]
CHIPS = {"nominal": None,
         "mismatched": Mismatch(sigma_j=0.02, sigma_v=5e-3, sigma_g=0.05, sigma_ib=0.01, seed=7)}
COUNTERS = ("accepted", "newton_iterations", "solves", "jacobi_sweeps")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--start", default="2,40")
    ap.add_argument("--runs", type=int, default=3)
    args = ap.parse_args()
    start = tuple(int(v) for v in args.start.split(","))
    room = load_map(ROOT / "examples" / "room.png")
    walls = {k: [] for k in CHIPS}
    info = {}
    for _ in range(args.runs):
        for name, mm in CHIPS.items():
            t0 = time.perf_counter()
            res = solve([room], start, [(5, 5)], mode="one-wave", mismatch=mm)
            walls[name].append(time.perf_counter() - t0)
            info[name] = res
    print(f"| chip | steps (BFS) | wall s (median of {args.runs}) | "
          + " | ".join(COUNTERS) + " |")
    print("|---" * (3 + len(COUNTERS)) + "|")
    for name, res in info.items():
        print(f"| {name} | {res.steps} ({res.bfs_optimum}) | {statistics.median(walls[name]):.2f} | "
              + " | ".join(str(res.engine.get(k, "-")) for k in COUNTERS) + " |")
    ratio = statistics.median(m / n for m, n in zip(walls["mismatched"], walls["nominal"]))
    print(f"\nmismatched / nominal wall time, median of {args.runs} pairs: {ratio:.3f}")


if __name__ == "__main__":
    main()
