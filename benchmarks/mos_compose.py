"""Calibration of MOS pass gates composed with 8 neighbours and cost maps, and ngspice.

    python3 benchmarks/mos_compose.py diagonal [--size 41]
    python3 benchmarks/mos_compose.py cost
    python3 benchmarks/mos_compose.py ngspice [--ngspice /usr/bin/ngspice]
    python3 benchmarks/mos_compose.py lines [--n 24] [--runs 3]

``diagonal``: one wave from the centre of a free SIZE x SIZE map (ideal reset, the default
stimulus and bias) with 8 neighbours, resistor and MOS gates; over the cells at 10 < d <=
SIZE/2 - 2 from the centre, the time per axis and per diagonal step and v_diag / v_axis (the
slopes of distance against crossing time of ``benchmarks/diag_ron.py``'s ``measures``).
The MOS diagonal gates are sized as the axis ones (their on-conductance at V_L is
1/R_on,d); the MOS row says how close that leaves the diagonal delay to the resistor
array's. ``cost``: the travel-time factor a cost asks (1 + c) against the one it gets in 2D
(the costly band of tests/netlist/test_terrain.py: mean crossing interval along its middle
row with cost 1 over the same row without, resistor and MOS gates as compiled; the cost
scales the cells' capacitances, docs/terrain.md). ``ngspice``: the compiled MOS
arrays of tests/netlist/test_mos_compose.py through ``ngspice -b`` and the compiled circuit:
every free cell's V_W crossing against the tolerance max(0.5 ns, 0.3 %). ``lines``: the
free N x N MOS array (target at a corner) with shared program lines and with one line per
gate, runs alternating in this process: engine counters and median CPU time.
"""

import argparse
import math
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "tests"), str(ROOT / "tests" / "netlist"),
                str(ROOT / "benchmarks")]

from cnnpath.netlist.maps import from_free  # noqa: E402

COSTS = (0.25, 0.5, 1.0)


def diagonal(args):
    from diag_ron import measures

    from cnnpath.flows.controller import Chip

    size, c = args.size, args.size // 2
    print(f"Free {size} x {size} map, 8 neighbours, wave from the centre; cells at 10 < d <= "
          f"{c - 2}; R_on = 40 kOhm, R_on,d = 100 kOhm; the MOS gates at the default drive.")
    print()
    print("| gates | axis ns per step | diagonal ns per step | diagonal / axis step time | "
          "v_diag / v_axis | engine points |")
    print("|---|---|---|---|---|---|")
    ratios = {}
    for name, gates in (("resistor", None), ("mos", {"gates": "mos"})):
        chip = Chip(from_free(np.ones((size, size), bool)), [(c, c)], reset="ideal",
                    neighbours=8, gates=gates)
        chip.arm()
        w = chip.flood((c, c), [(0, 0)])
        m = measures(w.crossings, size)
        ta, td = m["ns_per_cell"], math.sqrt(2) * m["ns_per_cell"] / m["aniso"]
        ratios[name] = td / ta
        print(f"| {name} | {ta:.3f} | {td:.3f} | {td / ta:.4f} | {m['aniso']:.4f} | "
              f"{chip.sim.totals['points']} |")
    print()
    print(f"MOS diagonal / axis step time against the resistor array's: "
          f"{ratios['mos'] / ratios['resistor']:.4f}")


def cost(args):
    from cnnpath.flows.solve import solve_one_wave

    from test_terrain import BAND_START, BAND_TARGET, band_map

    free, cmap = band_map()
    m = from_free(free, "band")
    print()
    print("2D: the costly band (cost 1, asked 2.000), mean crossing interval along row 5, "
          "columns 8..16, with the cost over without.")
    print()
    print("| gates | factor | path cost | Dijkstra |")
    print("|---|---|---|---|")
    for name, gates in (("resistor", None), ("mos", {"gates": "mos"})):
        res = solve_one_wave(m, [BAND_START], BAND_TARGET, cost=cmap, gates=gates)[0]
        plain = solve_one_wave(m, [BAND_START], BAND_TARGET, gates=gates)[0]
        k = np.mean(np.diff(res.crossings[5, 8:17])) / np.mean(np.diff(plain.crossings[5, 8:17]))
        doc = res.to_json()
        print(f"| {name} | {k:.4f} | {doc['cost']:g} | {doc['cost_optimum']:g} |")


def ngspice(args):
    from test_mos_compose import COST, MOS, ROOM, WALL, ngspice_vs_cnnpath

    exe = args.ngspice
    cases = [("room, 8 neighbours", ROOM, {"neighbours": 8}),
             ("room, cost map", ROOM, {"cost": COST}),
             ("room, 8 neighbours, one line per gate", ROOM, {"neighbours": 8, "lines": "gate"}),
             ("wall frame, one line per gate (re-programmed)", WALL, {"lines": "gate"})]
    print("6 x 6 maps, MOS gates, target 0,0, 700 ns: ngspice -b on the written netlist against "
          "the compiled circuit.")
    print()
    print("| case | free cells compared | worst crossing deviation | of the tolerance |")
    print("|---|---|---|---|")
    for name, m, kw in cases:
        with tempfile.TemporaryDirectory() as tmp:
            n, worst, ratio = ngspice_vs_cnnpath(Path(tmp), exe, m, (0, 0), tstop=700e-9,
                                                 **MOS, **kw)
        print(f"| {name} | {n} of {int(m.free.sum())} | {worst * 1e9:.3g} ns | {ratio:.3g} |")


def lines(args):
    import statistics
    import time

    from cnnpath.mna import Simulator
    from cnnpath.netlist.compile_map import compile_map

    m = from_free(np.ones((args.n, args.n), bool))
    kinds = {"shared": {}, "one per gate": {"lines": "gate"}}
    cpu, stats = {k: [] for k in kinds}, {}
    for _ in range(args.runs):
        for name, kw in kinds.items():
            c = compile_map(m, (0, 0), gates="mos", **kw)
            sim = Simulator(c)
            t = time.process_time()
            res = sim.tran(c.tran.tstep, c.tran.tstop, uic=True, record=False)
            cpu[name].append(time.process_time() - t)
            stats[name] = (res.stats, len(sim.nodes))
    print(f"Free {args.n} x {args.n} array, MOS gates, target 0,0, the compiler's TSTOP; "
          f"{args.runs} alternating runs.")
    print()
    print("| program lines | nodes | points | newton_iterations | factorizations | "
          "CPU s (median) |")
    print("|---|---|---|---|---|---|")
    for name in kinds:
        st, n = stats[name]
        print(f"| {name} | {n} | {st['points']} | {st['newton_iterations']} | "
              f"{st['factorizations']} | {statistics.median(cpu[name]):.2f} |")
    print()
    print(f"one per gate / shared CPU: "
          f"{statistics.median(cpu['one per gate']) / statistics.median(cpu['shared']):.2f}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="what", required=True)
    d = sub.add_parser("diagonal")
    d.add_argument("--size", type=int, default=41)
    sub.add_parser("cost")
    n = sub.add_parser("ngspice")
    n.add_argument("--ngspice", default="/usr/bin/ngspice")
    n = sub.add_parser("lines")
    n.add_argument("--n", type=int, default=24)
    n.add_argument("--runs", type=int, default=3)
    args = ap.parse_args()
    {"diagonal": diagonal, "cost": cost, "ngspice": ngspice, "lines": lines}[args.what](args)


if __name__ == "__main__":
    main()
