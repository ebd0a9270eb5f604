"""Hardware mode on the live rows: the first iterations of a hardware solve under the engine's
switches, each run a process of its own.

    python3 benchmarks/hardware_rows.py [--size 200] [--distance 80] [--iterations 2]
                                        [--modes default,front] [--runs 1] [--map FILE]
                                        [--reset physical]

An N x N random map with 10 % obstacles (``benchmarks/scale.py``'s, its target), or
``--map`` (with ``--target R,C``); the start is the first free cell ``--distance`` BFS steps
from the target. Each mode runs ``--iterations`` iterations of hardware mode (arming, the
wave stopped at the winner's detection, the reset: ``--reset``, physical by default; ideal
starts every wave exactly at V_L, what a wave without the arming's residue costs),
``--runs`` times, the modes in turn. Modes (``mna.accel``): ``default`` (the size rules),
``latent`` (front and latent rows at any size), ``front`` (the front alone,
``CNNPATH_LATENT=0``), ``off`` (neither). Prints
CPU medians (the whole solve, then its waves, resets and armings), the engine's counters,
the rows share (rows whose residual was formed over Newton iterations x unknowns, counting
points of the full computation as every row), the share of points on latent rows, and
whether each mode's winners, wave, detection and reset times equal the first mode's (the
largest relative difference of the wave and of the reset times).
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

MODES = {"default": {}, "latent": {"CNNPATH_FRONT": "1", "CNNPATH_LATENT": "1"},
         "front": {"CNNPATH_LATENT": "0"}, "off": {"CNNPATH_FRONT": "0", "CNNPATH_LATENT": "0"}}
KEYS = ("accepted", "rejected", "newton_iterations", "solves", "jacobi_sweeps",
        "front_solves", "latent_points")


def coord(text):
    r, c = (int(v) for v in text.split(","))
    return (r, c)


def problem(args):
    """(map, start, target): the start ``args.distance`` BFS steps from the target."""
    from cnnpath.netlist.couplings import bfs_distances
    from cnnpath.netlist.maps import from_free, load_map

    if args.map:
        mapdata, target = load_map(args.map), args.target
    else:
        from scale import random_map
        free, _, target, _ = random_map(args.size)
        mapdata = from_free(free, source=f"random {args.size}")
    d = bfs_distances(mapdata.free, target)
    cells = np.argwhere(d == args.distance)
    if not len(cells):
        sys.exit(f"no free cell {args.distance} steps from the target")
    return mapdata, tuple(int(v) for v in cells[0]), target


def time_phases():
    """CPU seconds spent in ``Chip.wave``, ``Chip.reset`` and ``Chip.arm``, summed into the
    returned dict as the solve runs."""
    from cnnpath.flows.controller import Chip

    spent = {"wave": 0.0, "reset": 0.0, "arm": 0.0}

    def timed(name, f):
        def run(self, *a, **k):
            t0 = time.process_time()
            try:
                return f(self, *a, **k)
            finally:
                spent[name] += time.process_time() - t0
        return run
    for name in spent:
        setattr(Chip, name, timed(name, getattr(Chip, name)))
    return spent


def one(args):
    """One run in this process: a JSON line of CPU time, counters and the iterations."""
    from cnnpath.flows.solve import solve_hardware

    mapdata, start, target = problem(args)
    phases = time_phases()
    t0 = time.process_time()
    res = solve_hardware([mapdata], start, [target], max_iterations=args.iterations,
                         reset=args.reset)
    cpu = time.process_time() - t0
    e = res.engine
    n = mapdata.shape[0] * mapdata.shape[1]
    # rows formed: the latent points' rows, plus every row at the other iterations
    its_all = e.get("newton_iterations", 0)
    full_its = its_all - e.get("latent_iterations", 0)
    rows = (e.get("latent_row_work", 0) + full_its * n) / max(its_all * n, 1)
    its = [(list(it.winner) if it.winner else None, it.wave, it.detection, it.reset,
            it.settling) for it in res.per_iteration]
    print(json.dumps({"cpu": cpu, "phases": phases, "engine": {k: e.get(k, 0) for k in KEYS}, "rows": rows,
                      "iterations": its, "n": n, "start": start, "target": target}))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=200)
    ap.add_argument("--map", help="a map file instead of the random one (with --target)")
    ap.add_argument("--target", type=coord, default=(5, 5))
    ap.add_argument("--distance", type=int, default=80)
    ap.add_argument("--iterations", type=int, default=2)
    ap.add_argument("--modes", default="default,front")
    ap.add_argument("--runs", type=int, default=1)
    ap.add_argument("--reset", choices=("physical", "ideal"), default="physical",
                    help="the reset (ideal: every wave starts exactly at V_L, no residue)")
    ap.add_argument("--one", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        return one(args)
    modes = args.modes.split(",")
    for m in modes:
        if m not in MODES:
            sys.exit(f"unknown mode {m!r} (choose from {', '.join(MODES)})")
    argv = [sys.executable, __file__, "--one", "--size", str(args.size), "--distance",
            str(args.distance), "--iterations", str(args.iterations),
            "--target", "%d,%d" % args.target, "--reset", args.reset]
    argv += ["--map", args.map] if args.map else []
    got = {m: [] for m in modes}
    for _ in range(args.runs):
        for m in modes:
            env = {k: v for k, v in os.environ.items() if k not in ("CNNPATH_FRONT",
                                                                     "CNNPATH_LATENT")}
            env.update(MODES[m])
            out = subprocess.run(argv, env=env, capture_output=True, text=True, check=True)
            got[m].append(json.loads(out.stdout.strip().splitlines()[-1]))
    first = got[modes[0]][0]
    print(f"{first['n']} cells, start {tuple(first['start'])}, target {tuple(first['target'])}, "
          f"{args.iterations} hardware iterations ({args.reset} reset), {args.runs} run(s) a mode")
    print("| mode | CPU (s, median) | waves / resets / arming (s) | " + " | ".join(k.replace("_", " ") for k in KEYS) +
          " | rows share | same winners | wave times vs first (rel) | reset times vs first (rel) |")
    print("|---" * (len(KEYS) + 7) + "|")
    ref = first["iterations"]
    for m in modes:
        r = got[m][0]
        its = r["iterations"]
        same = [a[0] for a in its] == [b[0] for b in ref]
        dw = max(abs(a[1] - b[1]) / b[1] for a, b in zip(its, ref)) if same else float("nan")
        dr = max(abs(a[3] - b[3]) / b[3] if b[3] else abs(a[3])
                 for a, b in zip(its, ref)) if same else float("nan")
        cpu = statistics.median(x["cpu"] for x in got[m])
        split = " / ".join(f"{statistics.median(x['phases'][p] for x in got[m]):.2f}"
                           for p in ("wave", "reset", "arm"))
        print(f"| {m} | {cpu:.2f} | {split} | " + " | ".join(str(r["engine"][k]) for k in KEYS) +
              f" | {r['rows']:.3f} | {'yes' if same else 'NO'} | {dw:.2g} | {dr:.2g} |")


if __name__ == "__main__":
    main()
