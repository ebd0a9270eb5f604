"""The front machinery on and off (``mna.front``, ``mna.latent``) on the start of a one-wave
flood, one process.

    python3 benchmarks/front_ab.py [--sizes 100,300] [--tstop 300n] [--runs 1]
                                   [--modes on,off]

Random N x N maps with 10 % obstacles and the target of ``benchmarks/scale.py``; the wave
from the target (ideal reset, crossings recorded as ``solve --mode one-wave`` records them)
runs until TSTOP in each mode in turn, ``--runs`` times each. Modes: ``latent`` (the front
and the latent rows: ``CNNPATH_FRONT=1``, the default), ``on`` (the front alone:
``CNNPATH_LATENT=0``), ``off`` (``CNNPATH_FRONT=0``). Prints the engine's counters, the
active share (unknowns swept over sweeps x unknowns), the rows share (rows whose residual was
formed over Newton iterations x unknowns; 1 without latent rows), the share of resting cells
(within 1 nV of V_L at two successive points) whose value changed from one to the next, CPU
and wall medians (the CPU includes counting those), and the largest difference of the
crossings and of the final state between the first mode and each other.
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


MODES = {"latent": ("1", "1"), "on": ("1", "0"), "off": ("0", "0")}  # FRONT, LATENT


def wave(mapdata, target, tstop, mode):
    """(counters, CPU s, wall s, crossings, final state) of one wave in ``mode``."""
    os.environ["CNNPATH_FRONT"], os.environ["CNNPATH_LATENT"] = MODES[mode]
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
    n = chip.sim.system.n
    e["share"] = e["unknown_sweeps"] / max(1, e["jacobi_sweeps"] * n)
    e["rows"] = e.get("latent_row_work", 0) / max(1, e["newton_iterations"] * n) \
        if "latent_row_work" in e else 1.0
    reach = chip.sim._solver.dominant._reach
    e["builds"] = reach.builds if reach is not None else 0
    return e, cpu, wall, np.asarray(res.crossings), res.final


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="100,300")
    ap.add_argument("--tstop", default="300n")
    ap.add_argument("--runs", type=int, default=1)
    ap.add_argument("--modes", default="on,off", help="latent, on, off (comma-separated)")
    args = ap.parse_args()
    tstop = parse_value(args.tstop)
    modes = args.modes.split(",")
    if not modes or any(m not in MODES for m in modes):
        sys.exit(f"--modes: a comma-separated choice of {', '.join(MODES)}")
    keys = ("accepted", "newton_iterations", "solves", "jacobi_sweeps", "front_solves",
            "builds", "resting changed")
    print("| N | front | " + " | ".join(keys) +
          " | active share | rows share | CPU s | wall s |")
    print("|" + "---|" * (len(keys) + 6))
    for n in (int(s) for s in args.sizes.split(",")):
        free, _, target, _ = random_map(n)
        m = from_free(free, "scale")
        got = {mode: [] for mode in modes}
        for _ in range(args.runs):
            for mode in modes:
                got[mode].append(wave(m, target, tstop, mode))
        for mode in modes:
            runs = got[mode]
            e = runs[0][0]
            print(f"| {n} | {mode} | " + " | ".join(str(e[k]) for k in keys) +
                  f" | {e['share']:.3f} | {e['rows']:.3f} | "
                  f"{statistics.median(r[1] for r in runs):.2f} | "
                  f"{statistics.median(r[2] for r in runs):.2f} |")
        first = got[modes[0]][0]
        for mode in modes[1:]:
            other = got[mode][0]
            print(f"\nN = {n}, {modes[0]} against {mode}: crossings max difference "
                  f"{float(np.nanmax(np.abs(first[3] - other[3]), initial=0.0)):.2g} s, "
                  f"same crossed {bool(np.array_equal(np.isnan(first[3]), np.isnan(other[3])))}"
                  f"; final state max difference {float(np.abs(first[4] - other[4]).max()):.2g} V")
        print()


if __name__ == "__main__":
    main()
