"""Scale: how setup and solves grow with the array side N (random maps, 10 % obstacles).

    python3 benchmarks/scale.py [--sizes 80,160,320,640,1000] [--what setup,solve,free,ngspice]
                                [--runs 1] [--front on,off] [--corner-bias 0]
                                [--ngspice-max 80] [--png FILE] [--json FILE]

Each measurement is a whole process (peak memory: that process's high-water resident set,
VmHWM). Maps: N x N, each pixel an obstacle with probability 0.1 (seeded), start and
target two far cells of the largest 4-connected region (the target a cell farthest by BFS
from a corner cell of that region, the start a cell farthest from the target).

* ``setup``: loading nothing but the map array, the time until a one-wave solve's chip is
  ready to integrate (compiled circuit, MNA system, the array at rest), in the process.
* ``solve``: the one-wave solve between those cells (``flows.solve.solve_one_wave``, what
  ``cnnpath solve MAP --mode one-wave`` runs): wall and CPU time, peak memory, steps (the
  BFS optimum is the distance column), accepted time points and the active-cell share
  (unknowns swept over sweeps x unknowns, ``mna.front``). ``--front on,off`` runs each size
  with the front machinery on and off in turn (``CNNPATH_FRONT``), one row each.
* ``free``: a free-space wave across an all-free N x N map from the centre: ``cnnpath compile``
  (default TSTOP) then ``cnnpath simulate NET --crossings FILE.npy`` (no rawfile), each a
  whole process; the table gives the simulate time, its peak memory and accepted points.
* ``ngspice``: ``ngspice -b -r`` on that same netlist for N up to ``--ngspice-max``, with the
  worst 1.2 V crossing difference against cnnpath's crossings; for larger N its time is
  extrapolated (marked ``est.``) from the power law fitted to the sizes it ran.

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
chip = Chip(from_free(free, "scale"), [target], reset="ideal",
            corner_bias=json.loads(sys.argv[3]))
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
res = solve_one_wave(from_free(free, "scale"), [start], target,
                     corner_bias=json.loads(sys.argv[4]))[0]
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


def run(cmd, env=None, timeout=None):
    """(wall s, peak RSS bytes, stdout, CPU s) of one whole process; TimeoutExpired past
    ``timeout`` seconds.

    The peak is the child's own high-water mark (VmHWM, read while it runs): the kernel's
    ru_maxrss of a child also counts the pages of this process at the fork."""
    t0 = time.perf_counter()
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        proc = subprocess.Popen(cmd, stdout=out, stderr=err, env=env)
        peak = 0
        while True:
            peak = max(peak, high_water(proc.pid))
            pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
            if pid:
                break
            if timeout is not None and time.perf_counter() - t0 > timeout:
                proc.kill()
                os.wait4(proc.pid, 0)
                raise subprocess.TimeoutExpired(cmd, timeout)
            time.sleep(0.02)
        wall = time.perf_counter() - t0
        if os.waitstatus_to_exitcode(status) != 0:
            err.seek(0)
            sys.exit(f"failed: {' '.join(map(str, cmd))}\n{err.read()[-2000:]}")
        out.seek(0)
        return wall, peak, out.read(), usage.ru_utime + usage.ru_stime


def high_water(pid):
    """VmHWM of process ``pid`` in bytes (0 once it has exited)."""
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


def fit(ns, ts):
    """Exponent p of t ~ N^p (least squares in logs), or None with fewer than two sizes."""
    if len(ns) < 2:
        return None
    return float(np.polyfit(np.log(ns), np.log(ts), 1)[0])


def free_wave(n, work, ngspice, timeout, env=None):
    """Measurements of the free-space wave on the all-free n x n map (``free``, ``ngspice``)."""
    net, cross, stats = work / f"free{n}.cir", work / f"free{n}.npy", work / "stats.json"
    np.save(work / f"open{n}.npy", np.ones((n, n), dtype=bool))
    c = n // 2
    run([sys.executable, "-m", "cnnpath", "compile", str(work / f"open{n}.npy"), "--target",
         f"{c},{c}", "-o", str(net)], env)
    wall, rss, _, cpu = run([sys.executable, "-m", "cnnpath", "simulate", str(net),
                             "--crossings", str(cross), "--stats", str(stats), "-q"], env)
    ours = np.load(cross)
    row = {"free": wall, "free_cpu": cpu, "free_rss": rss, "free_points": json.loads(stats.read_text())["points"],
           "free_last": float(np.nanmax(ours)), "free_crossed": int(np.isfinite(ours).sum())}
    if ngspice and n <= ngspice[0]:
        ng_raw = work / "ng.raw"
        try:
            got = run([ngspice[1], "-b", "-r", str(ng_raw), str(net)], timeout=timeout)
            row["ng"], row["ng_cpu"] = got[0], got[3]
        except subprocess.TimeoutExpired:
            row["ng_note"] = f"> {timeout:g} s"
        if ng_raw.exists():
            row["ng_dev"] = crossing_dev(ng_raw, ours)
            ng_raw.unlink()
    net.unlink()
    return row


def crossing_dev(raw, ours):
    """Worst |ours - ngspice's| 1.2 V crossing over cells, as a fraction of the tolerance."""
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
    from waveforms import Waves, crossing_times, crossing_tolerance

    w = Waves.from_raw(raw)
    h, wd = ours.shape
    theirs = crossing_times(w.time, w.select([f"n{r}_{c}" for r in range(h)
                                              for c in range(wd)])).reshape(ours.shape)
    both = np.isfinite(theirs) & np.isfinite(ours)
    if (np.isfinite(theirs) != np.isfinite(ours)).any():
        return float("inf")
    dev = np.abs(ours - theirs)[both]
    return float((dev / crossing_tolerance(theirs[both])).max()) if dev.size else 0.0


COLUMNS = {  # key: (heading, format of the value)
    "front": ("front", "{}"),
    "ready": ("ready to integrate s", "{:.2f}"), "setup_rss": ("peak MB (setup)", "MB"),
    "solve": ("one-wave solve s", "{:.1f}"), "solve_cpu": ("CPU s", "{:.1f}"),
    "steps": ("steps", "{}"), "points": ("points", "{}"), "share": ("active share", "{:.3f}"),
    "solve_rss": ("peak MB (solve)", "MB"), "solve_kb": ("KB per cell (solve)", "{:.2f}"),
    "free": ("free wave s", "{:.1f}"),
    "free_cpu": ("CPU s (free)", "{:.1f}"), "free_points": ("points (free)", "{}"),
    "free_rss": ("peak MB (free)", "MB"),
    "ng": ("ngspice s", "{:.1f}"), "ng_cpu": ("ngspice CPU s", "{:.1f}"),
    "ratio": ("ngspice / cnnpath", "{:.3g}x"),
    "ng_dev": ("worst crossing dev / tol", "{:.2g}"),
}
FITS = (("ready", "ready to integrate"), ("solve", "one-wave solve"),
        ("free", "free wave (cnnpath simulate)"), ("ng", "free wave (ngspice)"))


def extrapolate(rows):
    """ngspice's time for the sizes it did not run from its fitted power law (``ng_est``), and
    its ratio to each row's free wave (ngspice runs once per size, for every front row)."""
    ran = [r for r in rows if r.get("ng") is not None]
    p = fit([r["n"] for r in ran], [r["ng"] for r in ran])
    by_n = {r["n"]: r["ng"] for r in ran}
    for r in rows:
        if "free" not in r:
            continue
        if r["n"] in by_n:
            r["ratio"] = by_n[r["n"]] / r["free"]
        elif p is not None:
            ref = ran[-1]
            r["ng_est"] = ref["ng"] * (r["n"] / ref["n"]) ** p
            r["ratio"] = r["ng_est"] / r["free"]


def series(rows):
    """(label suffix, rows) per front setting: no suffix when there is one setting."""
    fronts = list(dict.fromkeys(r["front"] for r in rows))
    return [("" if len(fronts) == 1 else f" (front {fr})", [r for r in rows if r["front"] == fr])
            for fr in fronts]


def table(rows):
    """The markdown table of the measured columns, then the fitted exponents."""
    for r in rows:  # the solve's peak per cell (kB = 1000 bytes), from its peak
        if r.get("solve_rss") is not None:
            r["solve_kb"] = r["solve_rss"] / r["n"] ** 2 / 1e3
    keys = [k for k in COLUMNS if any(k in r for r in rows)]
    if any("ng_est" in r for r in rows) and "ng" not in keys:
        keys.insert(keys.index("ratio") if "ratio" in keys else len(keys), "ng")
    dist = any("solve" in r or "ready" in r for r in rows)  # the random map's, if it ran
    head = ["N"] + (["BFS distance (random map)"] if dist else []) + [COLUMNS[k][0] for k in keys]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [str(r["n"])] + ([str(r["dist"])] if dist else [])
        for k in keys:
            v, fmt = r.get(k), COLUMNS[k][1]
            if k == "ng" and v is None:
                cells.append(f"{r['ng_est']:.0f} est." if "ng_est" in r
                             else r.get("ng_note", "-"))
            elif k == "ratio" and "ng_est" in r and v is not None:
                cells.append(f"{v:.3g}x est.")
            elif v is None:
                cells.append("-")
            else:
                cells.append(f"{v / 1e6:.0f}" if fmt == "MB" else fmt.format(v))
        lines.append("| " + " | ".join(cells) + " |")
    for label, have in fitted(rows):
        p = fit([r["n"] for r in have], [r["y"] for r in have])
        if p is not None:
            lines.append(f"\n{label}: time ~ N^{p:.2f} over N = "
                         f"{', '.join(str(r['n']) for r in have)}")
    return "\n".join(lines)


def fitted(rows):
    """(label, [{"n", "y"}]) of every measured wall-time series: per front setting, and
    ngspice's once (it runs once per size)."""
    out = []
    for suffix, sel in series(rows):
        for key, label in FITS[:-1]:
            have = [{"n": r["n"], "y": r[key]} for r in sel if r.get(key) is not None]
            if have:
                out.append((label + suffix, have))
    ng = [{"n": r["n"], "y": r["ng"]} for r in rows if r.get("ng") is not None]
    if ng:
        out.append((FITS[-1][1], ng))
    return out


def plot(rows, path):
    """Log-log wall time against N: each measured series, ngspice's extrapolation dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4.2))
    for label, have in fitted(rows):
        ax.loglog([r["n"] for r in have], [r["y"] for r in have], "o-", label=label)
    ran = [r for r in rows if r.get("ng") is not None]
    est = [r for r in series(rows)[0][1] if "ng_est" in r]
    if est and ran:
        ax.loglog([ran[-1]["n"]] + [r["n"] for r in est],
                  [ran[-1]["ng"]] + [r["ng_est"] for r in est], "k--",
                  label="ngspice, extrapolated")
    ns = sorted({r["n"] for r in rows})
    ax.set_xticks(ns, [str(n) for n in ns])
    ax.minorticks_off()
    ax.set_xlabel("array side N (N x N cells)")
    ax.set_ylabel("whole-process wall time (s)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="80,160,320,640,1000")
    ap.add_argument("--what", default="setup,solve",
                    help="comma list: setup, solve, free, ngspice")
    ap.add_argument("--runs", type=int, default=1, help="runs per measurement (median)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--front", default="on",
                    help="comma list of on, off: the front machinery (CNNPATH_FRONT) per row")
    ap.add_argument("--corner-bias", type=float, default=None,
                    help="setup's and solve's corner bias per notch (default: the compiler's; "
                    "0: the chip without it)")
    ap.add_argument("--ngspice", default="ngspice", help="ngspice executable")
    ap.add_argument("--ngspice-max", type=int, default=80, help="largest N ngspice runs")
    ap.add_argument("--ngspice-timeout", type=float, default=1800.0, help="seconds per run")
    ap.add_argument("--png", help="also plot wall time against N to this file")
    ap.add_argument("--json", help="also write every measurement to this JSON file")
    ap.add_argument("--table-from", metavar="JSON",
                    help="print the table (and --png) of a --json file of an earlier run")
    args = ap.parse_args()
    if args.table_from:
        rows = json.loads(Path(args.table_from).read_text())
        extrapolate(rows)
        print(table(rows))
        if args.png:
            plot(rows, args.png)
        return
    sizes = [int(s) for s in args.sizes.split(",")]
    what = args.what.split(",")
    fronts = args.front.split(",") if {"solve", "free"} & set(what) else ["on"]
    ngspice = (args.ngspice_max, args.ngspice) if "ngspice" in what else None
    cb = json.dumps(args.corner_bias)  # null: the compiler's default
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
                    got = [run([sys.executable, "-c", SETUP, str(path), json.dumps(target),
                                cb], env) for _ in range(args.runs)]
                    info = [json.loads(g[2]) for g in got]
                    row["ready"] = statistics.median(i["ready"] for i in info)
                    row["setup_rss"] = max(g[1] for g in got)
                if "solve" in what:
                    cmd = [sys.executable, "-c", SOLVE, str(path), json.dumps(start),
                           json.dumps(target), cb]
                    got = [run(cmd, env) for _ in range(args.runs)]
                    res = json.loads(got[0][2])
                    row["solve"] = statistics.median(g[0] for g in got)
                    row["solve_cpu"] = statistics.median(g[3] for g in got)
                    row["solve_rss"] = max(g[1] for g in got)
                    row.update(steps=res["steps"], points=res["points"], share=res["share"])
                if "free" in what or ngspice:
                    first = front == fronts[0]  # ngspice once per size
                    row.update(free_wave(n, Path(tmp), ngspice if first else None,
                                         args.ngspice_timeout, env))
                rows.append(row)
                print(json.dumps(row), file=sys.stderr, flush=True)
    extrapolate(rows)
    print(table(rows))
    if args.png:
        plot(rows, args.png)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2) + "\n")

if __name__ == "__main__":
    main()
