"""Scale: how setup and solves grow with the array side N (random maps, 10 % obstacles).

    python3 benchmarks/scale.py [--sizes 80,160,320,640,1000] [--what setup,solve] [--runs 1]
                                [--front on,off]

Each measurement is a whole process (peak memory: the kernel's maximum resident set size of
that process). Maps: N x N, each pixel an obstacle with probability 0.1 (seeded), start and
target two far cells of the largest 4-connected region (the target a cell farthest by BFS
from a corner cell of that region, the start a cell farthest from the target).

* ``setup``: loading nothing but the map array, the time until a one-wave solve's chip is
  ready to integrate (compiled circuit, MNA system, the array at rest), in the process.
* ``solve``: the one-wave solve between those cells (``flows.solve.solve_one_wave``, what
  ``cnnpath solve MAP --mode one-wave`` runs): wall and CPU time, peak memory, steps (the
  BFS optimum is the distance column), accepted time points and the active-cell share
  (unknowns swept over sweeps x unknowns, ``mna.front``). ``--front on,off`` runs each size
  with the front machinery on and off in turn (``CNNPATH_FRONT``), one row each.

The table ends with the exponent p of a least-squares fit time ~ N^p over the sizes given.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

SETUP = """\
import json, sys, time
import numpy as np
t0 = time.perf_counter()
from cnnpath.flows.controller import Chip
from cnnpath.netlist.maps import from_free
free = np.load(sys.argv[1])
target = tuple(json.loads(sys.argv[2]))
t1 = time.perf_counter()
chip = Chip(from_free(free, "scale"), [target], reset="ideal")
chip.arm()
t2 = time.perf_counter()
print(json.dumps({"imports": t1 - t0, "ready": t2 - t1, "unknowns": chip.sim.system.n}))
"""

SOLVE = """\
import json, sys
import numpy as np
from cnnpath.flows.solve import solve_one_wave
from cnnpath.netlist.maps import from_free
free = np.load(sys.argv[1])
start, target = (tuple(json.loads(a)) for a in sys.argv[2:4])
res = solve_one_wave(from_free(free, "scale"), [start], target)[0]
e = res.engine
n = free.size
print(json.dumps({"steps": len(res.path) - 1, "reached": res.reached, "points": e["accepted"],
                  "share": e["unknown_sweeps"] / max(1, e["jacobi_sweeps"] * n)}))
"""


def random_map(n, seed=1, density=0.1):
    """(free, start, target) for side n."""
    from cnnpath.netlist.couplings import bfs_distances, free_regions

    rng = np.random.default_rng([seed, n])
    free = rng.random((n, n)) >= density
    _, lab = free_regions(free)
    big = np.bincount(lab[lab >= 0]).argmax()
    cells = np.argwhere(lab == big)
    corner = tuple(int(v) for v in cells[np.argmin(cells.sum(axis=1))])
    d = bfs_distances(free, corner)
    target = tuple(int(v) for v in np.unravel_index(np.argmax(d), d.shape))
    d = bfs_distances(free, target)
    start = tuple(int(v) for v in np.unravel_index(np.argmax(d), d.shape))
    return free, start, target, int(d[start])


def run(cmd, env=None):
    """(wall s, peak RSS bytes, stdout, CPU s) of one whole process."""
    t0 = time.perf_counter()
    with tempfile.TemporaryFile("w+") as out:
        proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.PIPE, env=env)
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t0
        err = proc.stderr.read().decode()
        if os.waitstatus_to_exitcode(status) != 0:
            sys.exit(f"failed: {' '.join(map(str, cmd))}\n{err}")
        out.seek(0)
        return wall, usage.ru_maxrss * 1024, out.read(), usage.ru_utime + usage.ru_stime


def fit(ns, ts):
    """Exponent p of t ~ N^p (least squares in logs), or None with fewer than two sizes."""
    if len(ns) < 2:
        return None
    return float(np.polyfit(np.log(ns), np.log(ts), 1)[0])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="80,160,320,640,1000")
    ap.add_argument("--what", default="setup,solve", help="comma list: setup, solve")
    ap.add_argument("--runs", type=int, default=1, help="runs per measurement (median)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--front", default="on",
                    help="comma list of on, off: the front machinery (CNNPATH_FRONT) per row")
    args = ap.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    what = args.what.split(",")
    fronts = args.front.split(",") if "solve" in what else ["on"]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            free, start, target, dist = random_map(n, args.seed)
            path = Path(tmp) / f"map{n}.npy"
            np.save(path, free)
            for front in fronts:
                row = {"n": n, "dist": dist, "front": front}
                env = {**os.environ, "CNNPATH_FRONT": "1" if front == "on" else "0"}
                if "setup" in what:
                    got = [run([sys.executable, "-c", SETUP, str(path), json.dumps(target)], env)
                           for _ in range(args.runs)]
                    info = [json.loads(g[2]) for g in got]
                    row["ready"] = statistics.median(i["ready"] for i in info)
                    row["setup_rss"] = max(g[1] for g in got)
                if "solve" in what:
                    cmd = [sys.executable, "-c", SOLVE, str(path), json.dumps(start),
                           json.dumps(target)]
                    got = [run(cmd, env) for _ in range(args.runs)]
                    res = json.loads(got[0][2])
                    row["solve"] = statistics.median(g[0] for g in got)
                    row["solve_cpu"] = statistics.median(g[3] for g in got)
                    row["solve_rss"] = max(g[1] for g in got)
                    row.update(steps=res["steps"], points=res["points"], share=res["share"])
                rows.append(row)
                print(json.dumps(row), file=sys.stderr, flush=True)
    head = ["N", "BFS distance"] + (["front"] if "solve" in what else [])
    if "setup" in what:
        head += ["ready to integrate s", "peak MB (setup)"]
    if "solve" in what:
        head += ["one-wave solve s", "CPU s", "steps", "points", "active share",
                 "peak MB (solve)"]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for r in rows:
        cells = [str(r["n"]), str(r["dist"])] + ([r["front"]] if "solve" in what else [])
        if "setup" in what:
            cells += [f"{r['ready']:.2f}", f"{r['setup_rss'] / 1e6:.0f}"]
        if "solve" in what:
            cells += [f"{r['solve']:.1f}", f"{r['solve_cpu']:.1f}", str(r["steps"]),
                      str(r["points"]),
                      f"{r['share']:.3f}", f"{r['solve_rss'] / 1e6:.0f}"]
        print("| " + " | ".join(cells) + " |")
    for front in fronts:
        sel = [r for r in rows if r["front"] == front]
        ns = [r["n"] for r in sel]
        for key, label in (("ready", "ready to integrate"), ("solve", "one-wave solve")):
            if key in sel[0]:
                p = fit(ns, [r[key] for r in sel])
                if p is not None:
                    which = f" (front {front})" if "solve" in what else ""
                    print(f"\n{label}{which}: time ~ N^{p:.2f} over N = "
                          f"{', '.join(map(str, ns))}")


if __name__ == "__main__":
    main()
