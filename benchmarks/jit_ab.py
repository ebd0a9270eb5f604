"""The numba kernels (mna/jit.py) against the NumPy code: CPU time per point and start-up.

    python3 benchmarks/jit_ab.py [--grid 80] [--tstop 3u] [--runs 3] [--startup-runs 3]

In one process, the open N x N grid (grid.py's netlist) is simulated ``--runs`` times with
each path in turn, after one warm-up run of each; the medians of CPU seconds per accepted
point are compared (the rawfile is not written). Then ``cnnpath simulate`` of the 20 x 20,
1 us grid runs as whole processes with CNNPATH_JIT=1 and a fresh numba cache (the kernels
compiled), with a warm cache, and with CNNPATH_JIT=0, in turn; CPU medians (user + system).
"""

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "benchmarks")]

from grid import write_grid  # noqa: E402
from cnnpath.mna import Simulator, jit  # noqa: E402
from cnnpath.netlist.reader import read_file  # noqa: E402
from cnnpath.netlist.units import parse_value  # noqa: E402


def per_point(netlist, runs):
    """Median CPU seconds per point with the NumPy code and with the kernels, the points."""
    c = read_file(netlist)
    tr = c.tran
    jit.MIN_SIZE = 0
    kern = jit.kernels()
    if kern is None:
        raise SystemExit("numba is not installed (or CNNPATH_JIT=0): nothing to compare")
    times = {False: [], True: []}
    for r in range(runs + 1):
        for on in (False, True):
            jit._KERNELS = kern if on else False
            sim = Simulator(c)
            t0 = time.process_time()
            res = sim.tran(tr.tstep, tr.tstop, tstart=tr.tstart, tmax=tr.tmax, uic=tr.uic,
                           record=False, on_point=lambda t, x: None)
            if r:  # the first round warms both up
                times[on].append((time.process_time() - t0) / res.stats["accepted"])
    return statistics.median(times[False]), statistics.median(times[True]), res.stats


def _children_cpu():
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def startup(runs, tmp):
    """CPU medians of whole ``cnnpath simulate`` processes: fresh cache, warm cache, off."""
    net = Path(tmp) / "g20.cir"
    write_grid(net, 20, 1e-6)
    cmd = [sys.executable, "-m", "cnnpath", "simulate", str(net), "-o", str(Path(tmp) / "o.raw")]
    warm = tempfile.mkdtemp(dir=tmp)
    base = dict(os.environ, PYTHONPATH=str(ROOT))
    subprocess.run(cmd, env=dict(base, NUMBA_CACHE_DIR=warm, CNNPATH_JIT="1"), check=True,
                   capture_output=True)
    cases = {"CNNPATH_JIT=1, fresh cache": None, "CNNPATH_JIT=1, warm cache": warm,
             "CNNPATH_JIT=0": warm}
    cpu = {k: [] for k in cases}
    for _ in range(runs):
        for name, cache in cases.items():
            env = dict(base, NUMBA_CACHE_DIR=cache or tempfile.mkdtemp(dir=tmp),
                       CNNPATH_JIT="0" if name == "CNNPATH_JIT=0" else "1")
            c0 = _children_cpu()
            subprocess.run(cmd, env=env, check=True, capture_output=True)
            cpu[name].append(_children_cpu() - c0)
    return {k: statistics.median(v) for k, v in cpu.items()}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grid", type=int, default=80)
    ap.add_argument("--tstop", default="3u")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--startup-runs", type=int, default=3)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        net = Path(tmp) / "grid.cir"
        write_grid(net, args.grid, parse_value(args.tstop))
        a, b, stats = per_point(net, args.runs)
        print(f"{args.grid} x {args.grid}, {args.tstop}: {stats['accepted']} points, "
              f"{stats['jacobi_sweeps']} sweeps; CPU per point (median of {args.runs}): "
              f"NumPy {a * 1e6:.0f} us, kernels {b * 1e6:.0f} us, ratio {b / a:.3f}")
        if args.startup_runs:
            st = startup(args.startup_runs, tmp)
            print(f"cnnpath simulate, 20 x 20, 1 us, CPU s (median of {args.startup_runs}): "
                  + ", ".join(f"{k} {v:.2f}" for k, v in st.items()))


if __name__ == "__main__":
    main()
