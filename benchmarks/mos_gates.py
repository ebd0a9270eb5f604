"""MOS pass gates against the resistor model: engine counters, wave speed, room and maze paths.

    python3 benchmarks/mos_gates.py grid [--n 80] [--tstop 3u] [--runs 3]
    python3 benchmarks/mos_gates.py speed [--ib 18u,19u,20u,21u,22u,23u]
    python3 benchmarks/mos_gates.py paths
    python3 benchmarks/mos_gates.py ngspice [--ngspice /usr/bin/ngspice]
    python3 benchmarks/mos_gates.py design

``grid``: the open N x N array (target at the centre, the compiler's defaults) integrated in
this process with resistor gates and with MOS gates, runs alternating A, B, A, B, ...; the
table gives the engine's counters (identical from run to run), the median wall and CPU times
of the integration and their ratio, and the wave's completion time (last cell's 1.2 V
crossing). ``speed``: t_p and c_p = 1/t_p of the 1D chain (``cnnpath speed``'s measurement)
with both gate kinds beside Table 1. ``paths``: the one-wave paths of the room and the maze
(the starts of docs/reproduction.md) with both gate kinds, their lengths against BFS, and
whether any path differs. ``ngspice``: the compiled 8 x 8 MOS array of tests/netlist/test_mos_gates.py
through ``ngspice -b`` and the engine: points, worst 1.2 V crossing deviation against the
project's tolerance max(0.5 ns, 0.3 %). ``design``: the default gate's threshold, overdrive
and on-conductance (against G) at V_L, V_W and V_H for two gate drives.
"""

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "tests"), str(ROOT / "tests" / "netlist")]

from cnnpath.devices.calibrate import TABLE1_IB, TABLE1_TP  # noqa: E402
from cnnpath.devices.cell import load_params  # noqa: E402
from cnnpath.mna import Simulator  # noqa: E402
from cnnpath.netlist.compile_map import compile_map  # noqa: E402
from cnnpath.netlist.maps import from_free, load_map  # noqa: E402
from cnnpath.netlist.mos_gates import W_GATE, gate_design  # noqa: E402
from cnnpath.netlist.units import parse_value  # noqa: E402

KINDS = ("resistor", "mos")
COUNTERS = ("points", "rejected", "newton_iterations", "factorizations", "jacobi_sweeps")
ROOM = ("examples/room.png", (5, 5), [(41, 4), (45, 37), (77, 16), (76, 77), (2, 40)])
MAZE = ("examples/maze.png", (3, 3), [(11, 25), (35, 46), (55, 8), (77, 77), (8, 62)])


def grid_run(circuit):
    """(stats, wall s, CPU s, completion time s) of one integration of ``circuit``."""
    sim = Simulator(circuit)
    t = circuit.tran
    c0, w0 = time.process_time(), time.perf_counter()
    res = sim.tran(t.tstep, t.tstop, uic=True, record=False, crossing_level=1.2)
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    cells = [k for k, name in enumerate(sim.nodes) if name.startswith("n")]
    cross = np.asarray(res.crossings)[cells]
    done = float(np.nanmax(cross)) if np.isfinite(cross).all() else float("nan")
    return res.stats, wall, cpu, done


def grid(args):
    n = args.n
    m = from_free(np.ones((n, n), dtype=bool), source=f"open {n}x{n}")
    circuits = {kind: compile_map(m, (n // 2, n // 2), tstop=args.tstop, gates=kind)
                for kind in KINDS}
    runs = {kind: [] for kind in KINDS}
    for _ in range(args.runs):
        for kind in KINDS:
            runs[kind].append(grid_run(circuits[kind]))
    print(f"| {n}x{n}, {args.tstop * 1e6:g} us | " + " | ".join(COUNTERS) +
          " | wall s (median) | CPU s (median) | wave complete |")
    print("|---" * (len(COUNTERS) + 4) + "|")
    med = {}
    for kind in KINDS:
        stats = runs[kind][0][0]
        same = all(r[0][c] == stats[c] for r in runs[kind] for c in COUNTERS)
        med[kind] = (statistics.median(r[1] for r in runs[kind]),
                     statistics.median(r[2] for r in runs[kind]))
        print(f"| {kind} gates | " + " | ".join(str(stats[c]) for c in COUNTERS) +
              f" | {med[kind][0]:.2f} | {med[kind][1]:.2f} | {runs[kind][0][3] * 1e6:.3f} us |"
              + ("" if same else " (counters varied)"))
    print(f"\nMOS / resistor over {args.runs} alternating runs each: wall "
          f"{med['mos'][0] / med['resistor'][0]:.2f}x, CPU "
          f"{med['mos'][1] / med['resistor'][1]:.2f}x; per Newton iteration: CPU "
          f"{med['mos'][1] / runs['mos'][0][0]['newton_iterations'] * 1e3:.2f} ms (MOS) against "
          f"{med['resistor'][1] / runs['resistor'][0][0]['newton_iterations'] * 1e3:.2f} ms")


def speed(args):
    from cnnpath.flows.speed import measure_tp

    p = load_params()
    d = gate_design(p)
    ibs = [parse_value(s) for s in args.ib.split(",")]
    print("| I_B | Table 1 t_p | resistor t_p | MOS t_p | MOS / resistor | c_p resistor | "
          "c_p MOS |")
    print("|---|---|---|---|---|---|---|")
    for ib in ibs:
        tr = measure_tp(p, ib)
        tm = measure_tp(p, ib, gates=d)
        hit = np.isclose(TABLE1_IB, ib, rtol=0, atol=1e-12)
        ref = f"{TABLE1_TP[hit][0] * 1e9:.2f} ns" if hit.any() else "-"
        print(f"| {ib * 1e6:g} uA | {ref} | {tr * 1e9:.2f} ns | {tm * 1e9:.2f} ns | "
              f"{tm / tr:.3f} | {1e-6 / tr:.1f} cells/us | {1e-6 / tm:.1f} cells/us |", flush=True)
    print(f"\nMOS gates: model {d.model.name}, W = {W_GATE * 1e6:g} um, L = "
          f"{float(d.lengths(1 / p.g)) * 1e6:.3f} um (G = 1/R_on at V_L = {d.v_size:.4f} V), "
          f"V_gate = {d.vgate:g} V")


def paths(args):
    from cnnpath.flows.solve import solve_one_wave

    print("| map | start | BFS | steps, resistor gates | steps, MOS gates | same path |")
    print("|---|---|---|---|---|---|")
    changed = 0
    for file, target, starts in (ROOM, MAZE):
        m = load_map(str(ROOT / file))
        res = {kind: solve_one_wave(m, starts, target,
                                    gates=None if kind == "resistor" else {"gates": "mos"})
               for kind in KINDS}
        for a, b, s in zip(res["resistor"], res["mos"], starts):
            same = a.path == b.path
            changed += not same
            print(f"| {Path(file).stem} | {s[0]},{s[1]} | {a.bfs_optimum} | "
                  f"{a.steps if a.reached else 'not reached'} | "
                  f"{b.steps if b.reached else 'not reached'} | {'yes' if same else 'no'} |",
                  flush=True)
    print(f"\n{changed} of {len(ROOM[2]) + len(MAZE[2])} paths differ between the gate kinds")


def ngspice(args):
    import test_mos_gates as case
    from waveforms import Waves, compare, run_ngspice

    from cnnpath.netlist.maps import from_ascii
    from cnnpath.netlist.reader import read_text

    m = from_ascii(case.ROOM8)
    print("| 8x8 array, MOS gates | points ngspice / engine | factorisations | cells crossed | "
          "worst crossing deviation |")
    print("|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        net = Path(tmp) / "m8.cir"
        net.write_text(case.text_of(m, (0, 0), gates="mos", tstop=800e-9))
        run_ngspice(args.ngspice, net, Path(tmp) / "ng.raw", timeout=300)
        c = read_text(net.read_text())
        sim = Simulator(c)
        res = sim.tran(c.tran.tstep, c.tran.tstop, uic=True)
        r = compare(Waves.from_raw(Path(tmp) / "ng.raw"), Waves.from_result(sim, res))
    # the open program line gon is above 1.2 V throughout: a crossing at t = 0, not a cell
    print(f"| {int((~m.free).sum())} obstacle cells | {r['points'][0]} / {r['points'][1]} | "
          f"{res.stats['factorizations']} | {r['crossed'] - 1} of {int(m.free.sum())} free | "
          f"{r['worst_cross'] * 1e9:.3g} ns ({r['worst_ratio']:.2g} of the tolerance) |")


def design(args):
    p = load_params()
    vl, vh = p.stable_states(p.ib)
    print("| V_gate | at | V_S = V_D | V_th | V_GS - V_th | on-conductance / G |")
    print("|---|---|---|---|---|---|")
    for vgate in (3.3, 5.0):
        d = gate_design(p, vgate)
        length = float(d.lengths(1 / p.g))
        for what, v in (("V_L", vl), ("V_W", p.vw), ("V_H", vh)):
            print(f"| {vgate:g} V | {what} | {v:.3f} V | {float(d.threshold(v)):.3f} V | "
                  f"{float(d.overdrive(v)):.3f} V | {d.conductance(length, v) * (1 / p.g):.4f} |")
    d = gate_design(p)
    print(f"\nDefault: {d.model.name}, V_gate = {d.vgate:g} V, W = {W_GATE * 1e6:g} um, "
          f"L = {float(d.lengths(1 / p.g)) * 1e6:.3f} um for G = {p.g * 1e6:g} uS at I_B = "
          f"{p.ib * 1e6:g} uA")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="what", required=True)
    g = sub.add_parser("grid")
    g.add_argument("--n", type=int, default=80)
    g.add_argument("--tstop", type=parse_value, default=3e-6)
    g.add_argument("--runs", type=int, default=3)
    s = sub.add_parser("speed")
    s.add_argument("--ib", default="18u,19u,20u,21u,22u,23u")
    sub.add_parser("paths")
    n = sub.add_parser("ngspice")
    n.add_argument("--ngspice", default="ngspice")
    sub.add_parser("design")
    args = ap.parse_args(argv)
    {"grid": grid, "speed": speed, "paths": paths, "ngspice": ngspice,
     "design": design}[args.what](args)


if __name__ == "__main__":
    main()
