"""The front machinery on and off (``mna.front``) on the start of a one-wave flood, one process.

    python3 benchmarks/front_ab.py [--sizes 100,300] [--tstop 300n] [--runs 1]

Random N x N maps with 10 % obstacles and the target of ``benchmarks/scale.py``; the wave
from the target (ideal reset, crossings recorded as ``solve --mode one-wave`` records them)
runs until TSTOP, with ``CNNPATH_FRONT`` 0 and 1 in turn, ``--runs`` times each. Prints the
engine's counters, the active share (unknowns swept over sweeps x unknowns), the share of
resting cells (within 1 nV of V_L at two successive points) whose value changed from one to
the next, CPU and wall medians (the CPU includes counting those), and the largest difference
of the crossings and of the final state between the two.
"""

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from scale import random_map  # noqa: E402

from cnnpath.flows.controller import Chip  # noqa: E402
from cnnpath.netlist.maps import from_free  # noqa: E402
from cnnpath.netlist.units import parse_value  # noqa: E402


def wave(mapdata, target, tstop, setting):
    """(counters, CPU s, wall s, crossings, final state) of one wave with CNNPATH_FRONT set."""
    os.environ["CNNPATH_FRONT"] = setting
    chip = Chip(mapdata, [target], reset="ideal")
    chip.arm()
    cells = chip.nodes.ravel()
    rest = {"v": None, "pairs": 0, "changed": 0}

    def stop(t, v):
        """At each accepted point: count the resting cells (within 1 nV of V_L at both
        points) whose value changed at all."""
        v = v[cells]
        if rest["v"] is not None:
            at_rest = (np.abs(v - chip.vl) < 1e-9) & (np.abs(rest["v"] - chip.vl) < 1e-9)
            rest["pairs"] += int(at_rest.sum())
            rest["changed"] += int((at_rest & (v != rest["v"])).sum())
        rest["v"] = v
        return t > tstop
    t0, c0 = time.perf_counter(), time.process_time()
    res = chip._run(target, stop, crossing_level=chip.vw)
    cpu, wall = time.process_time() - c0, time.perf_counter() - t0
    e = dict(chip.sim.totals)
    e["resting changed"] = f"{rest['changed'] / max(1, rest['pairs']):.3f}"
    e["share"] = e["unknown_sweeps"] / max(1, e["jacobi_sweeps"] * chip.sim.system.n)
    reach = chip.sim._solver.dominant._reach
    e["builds"] = reach.builds if reach is not None else 0
    return e, cpu, wall, np.asarray(res.crossings), res.final


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="100,300")
    ap.add_argument("--tstop", default="300n")
    ap.add_argument("--runs", type=int, default=1)
    args = ap.parse_args()
    tstop = parse_value(args.tstop)
    keys = ("accepted", "newton_iterations", "solves", "jacobi_sweeps", "front_solves",
            "builds", "resting changed")
    print("| N | front | " + " | ".join(keys) + " | active share | CPU s | wall s |")
    print("|" + "---|" * (len(keys) + 5))
    for n in (int(s) for s in args.sizes.split(",")):
        free, _, target, _ = random_map(n)
        m = from_free(free, "scale")
        got = {"0": [], "1": []}
        for _ in range(args.runs):
            for setting in ("0", "1"):
                got[setting].append(wave(m, target, tstop, setting))
        for setting, label in (("1", "on"), ("0", "off")):
            runs = got[setting]
            e = runs[0][0]
            print(f"| {n} | {label} | " + " | ".join(str(e[k]) for k in keys) +
                  f" | {e['share']:.3f} | {statistics.median(r[1] for r in runs):.2f} | "
                  f"{statistics.median(r[2] for r in runs):.2f} |")
        on, off = got["1"][0], got["0"][0]
        print(f"\nN = {n}: crossings max difference "
              f"{float(np.nanmax(np.abs(on[3] - off[3]), initial=0.0)):.2g} s, same crossed "
              f"{bool(np.array_equal(np.isnan(on[3]), np.isnan(off[3])))}; final state max "
              f"difference {float(np.abs(on[4] - off[4]).max()):.2g} V\n")


if __name__ == "__main__":
    main()
