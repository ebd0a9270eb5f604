"""Setup of a compiled netlist from its text: read, flatten and ``Simulator`` build, per phase.

    python3 benchmarks/read_setup.py [--sizes 100,300,600] [--runs 3] [--mismatch]

Each size N compiles a free N x N map with random 4 x 4 obstacle blocks (benchmarks/compile.py)
to a netlist, then runs ``--runs`` fresh processes that read it (``read_file``), flatten it and
build the ``Simulator`` (no transient). The table gives the median CPU seconds of each phase
(``time.process_time``: on a shared machine wall time mostly measures the wait for a core),
the median wall seconds of the three together and the largest peak resident memory of the
runs (the kernel's accounting of the finished process). ``--mismatch`` compiles with ``sigma_j=2%,sigma_g=5%`` (a law per cell).
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from compile import random_blocks  # noqa: E402 (benchmarks/ is the script's folder)

CHILD = r"""
import json, sys, time
from cnnpath.netlist.reader import read_file
from cnnpath.netlist.flatten import flatten
from cnnpath.mna import Simulator
w0, t0 = time.perf_counter(), time.process_time()
c = read_file(sys.argv[1])
t1 = time.process_time()
f = flatten(c)
t2 = time.process_time()
sim = Simulator(f)
t3 = time.process_time()
print(json.dumps({"read": t1 - t0, "flatten": t2 - t1, "system": t3 - t2,
                  "wall": time.perf_counter() - w0, "unknowns": int(sim.system.n)}))
"""


def run_child(path):
    """Phase seconds and peak resident bytes of one setup process."""
    proc = subprocess.Popen([sys.executable, "-c", CHILD, str(path)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    out = proc.stdout.read()
    _, status, usage = os.wait4(proc.pid, 0)
    if os.waitstatus_to_exitcode(status) != 0:
        sys.exit(f"setup of {path} failed:\n{proc.stderr.read().decode()}")
    return json.loads(out), usage.ru_maxrss * 1024


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="100,300,600", help="map sides, comma separated")
    ap.add_argument("--runs", type=int, default=3, help="setup processes per size (median)")
    ap.add_argument("--mismatch", action="store_true", help="compile with device mismatch")
    args = ap.parse_args()
    print(f"| N x N | netlist MB | CPU s (medians of {args.runs}): read | flatten | Simulator "
          "| total | wall s | peak MB |")
    print("|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for n in (int(s) for s in args.sizes.split(",")):
            png, cir = Path(tmp) / f"r{n}.png", Path(tmp) / f"r{n}.cir"
            random_blocks(png, n)
            extra = ["--mismatch", "sigma_j=2%,sigma_g=5%", "--seed", "3"] if args.mismatch else []
            subprocess.run([sys.executable, "-m", "cnnpath", "compile", str(png), "--target",
                            "2,2", "-o", str(cir)] + extra, check=True,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            runs = [run_child(cir) for _ in range(args.runs)]
            med = {k: statistics.median(r[k] for r, _ in runs)
                   for k in ("read", "flatten", "system")}
            total = statistics.median(r["read"] + r["flatten"] + r["system"] for r, _ in runs)
            wall = statistics.median(r["wall"] for r, _ in runs)
            peak = max(p for _, p in runs) / 2**20
            print(f"| {n}x{n} | {cir.stat().st_size / 2**20:.0f} | {med['read']:.2f} | "
                  f"{med['flatten']:.2f} | {med['system']:.2f} | {total:.2f} | {wall:.1f} | "
                  f"{peak:.0f} |", flush=True)


if __name__ == "__main__":
    main()
