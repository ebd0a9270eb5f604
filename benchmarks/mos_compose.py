"""Calibration of MOS pass gates composed with 8 neighbours and cost maps, and ngspice.

    python3 benchmarks/mos_compose.py diagonal [--size 41]
    python3 benchmarks/mos_compose.py cost
    python3 benchmarks/mos_compose.py ngspice [--ngspice /usr/bin/ngspice]
    python3 benchmarks/mos_compose.py lines [--n 24] [--runs 3]
    python3 benchmarks/mos_compose.py table [-o devices/tp_coupling_mos.json] [--ib 19u,...]

``diagonal``: one wave from the centre of a free SIZE x SIZE map (ideal reset, the default
stimulus and bias) with 8 neighbours, resistor and MOS gates; over the cells at 10 < d <=
SIZE/2 - 2 from the centre, the time per axis and per diagonal step and v_diag / v_axis (the
slopes of distance against crossing time of ``benchmarks/diag_ron.py``'s ``measures``).
The MOS diagonal gates are sized as the axis ones (their on-conductance at V_L is
1/R_on,d); the MOS row says how close that leaves the diagonal delay to the resistor
array's. ``cost``: the travel-time factor a cost asks (1 + c) against the one it gets: on
the 1D chain (``cnnpath speed``'s t_p; MOS gates sized for the terrain law's resistor
coupling G, and for the MOS relation's G' the compiler uses) and in 2D (the costly band of
tests/netlist/test_terrain.py: mean crossing interval along its middle row with cost 1 over
the same row without, resistor and MOS gates as compiled). ``ngspice``: the compiled MOS
arrays of tests/netlist/test_mos_compose.py through ``ngspice -b`` and the compiled circuit:
every free cell's V_W crossing against the tolerance max(0.5 ns, 0.3 %). ``lines``: the
free N x N MOS array (target at a corner) with shared program lines and with one line per
gate, runs alternating in this process: engine counters and median CPU time. ``table``:
the MOS chain's t_p(G) relation of the default gate (``flows.speed.mos_tp_table``), the
file netlist/mos_cost.py ships; biases run in parallel processes (``--workers``).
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

from cnnpath.devices.cell import load_params  # noqa: E402
from cnnpath.netlist.couplings import R_ON  # noqa: E402
from cnnpath.netlist.maps import from_free  # noqa: E402
from cnnpath.netlist.mos_gates import gate_design  # noqa: E402
from cnnpath.netlist.terrain import relation  # noqa: E402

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
    from cnnpath.flows.speed import measure_tp
    from cnnpath.netlist import mos_cost

    p = load_params()
    rel, g0 = relation(p, p.ib), 1 / R_ON
    tp0 = rel.tp_at(g0)
    d = gate_design(p)
    mos = mos_cost.relation(p, p.ib, d)
    base = {"resistor": measure_tp(p, p.ib, g=g0), "mos": measure_tp(p, p.ib, g=g0, gates=d)}
    print(f"1D chain at I_B = {p.ib * 1e6:g} uA (trapezoidal, TMAX 0.1 ns): t_p at the nominal "
          f"coupling {base['resistor'] * 1e9:.3f} ns (resistor), {base['mos'] * 1e9:.3f} ns "
          "(MOS). G/G0: the terrain law's resistor coupling; G'/G0: the MOS gate's size from "
          "the MOS chain's relation (netlist/mos_cost.py), what the compiler uses.")
    print()
    print("| cost | asked 1 + c | G / G0 | resistor chain at G | MOS chain at G | G' / G0 | "
          "MOS chain at G' | MOS at G' / asked |")
    print("|---|---|---|---|---|---|---|---|")
    for c in COSTS:
        f = 1 + c
        s = float(rel.g_for(tp0 * f) / g0)
        s_mos = float(mos_cost.mos_scale((np.array([s]),), rel, mos, g0)[0][0])
        r = measure_tp(p, p.ib, g=g0 * s) / base["resistor"]
        m = measure_tp(p, p.ib, g=g0 * s, gates=d) / base["mos"]
        m2 = measure_tp(p, p.ib, g=g0 * s_mos, gates=d) / base["mos"]
        print(f"| {c:g} | {f:.3f} | {s:.4f} | {r:.4f} | {m:.4f} | {s_mos:.4f} | {m2:.4f} | "
              f"{m2 / f - 1:+.2%} |")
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


def _one_table(ib):
    from cnnpath.flows.speed import mos_tp_table

    p = load_params()
    return mos_tp_table(p, [ib], gate_design(p))


def table(args):
    import concurrent.futures as cf
    import json
    import multiprocessing

    from cnnpath.netlist.fileio import write_text_atomic
    from cnnpath.netlist.units import parse_value

    ibs = sorted(parse_value(v) for v in args.ib.split(","))
    ctx = multiprocessing.get_context("spawn")
    with cf.ProcessPoolExecutor(args.workers, mp_context=ctx) as pool:
        docs = list(pool.map(_one_table, ibs))
    doc = {**docs[0], "tables": [d["tables"][0] for d in docs],
           "note": "written by `python3 benchmarks/mos_compose.py table`; see docs/compose.md"}
    write_text_atomic(args.out, json.dumps(doc, indent=2) + "\n")
    for t in doc["tables"]:
        print(f"I_B = {t['ib'] * 1e6:g} uA: {len(t['g'])} couplings, {t['g'][0] * 1e6:.3g} .. "
              f"{t['g'][-1] * 1e6:.3g} uS")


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
    n = sub.add_parser("table")
    n.add_argument("-o", "--out", default=str(ROOT / "devices" / "tp_coupling_mos.json"))
    n.add_argument("--ib", default="19u,20u,21u,22u,23u")
    n.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    {"diagonal": diagonal, "cost": cost, "ngspice": ngspice, "lines": lines,
     "table": table}[args.what](args)


if __name__ == "__main__":
    main()
