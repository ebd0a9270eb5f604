"""Sweep throughput: cases per second on 1 and 2 local Dask workers, and the scheduling overhead.

    python3 benchmarks/sweep.py [--samples 8] [--workers 1,2]

One spec (the room, two start/target pairs, one-wave mode, sigma_j in {0, 2 %}, ``--samples``
chips) is run into a fresh results file once per worker count, as a whole ``cnnpath sweep
run`` process. The table gives the wall time, cases per second, the speed-up over one worker,
the mean case time (the cases' own ``wall_time``) and the overhead: the share of the workers'
time (wall x workers) not spent inside cases (process and cluster start-up, scheduling,
result writes).
"""

import argparse
import sqlite3
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SPEC = """\
seed = 1
samples = {samples}
mode = "one-wave"

[[maps]]
path = "{room}"
pairs = [[41, 4, 5, 5], [45, 37, 5, 5]]

[grid]
sigma_j = [0, 0.02]
"""


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=8, help="chips per grid point")
    ap.add_argument("--workers", default="1,2", help="worker counts, comma list")
    args = ap.parse_args()
    counts = [int(w) for w in args.workers.split(",")]
    print("| workers | cases | wall s | cases / s | speed-up | mean case s | overhead |")
    print("|---|---|---|---|---|---|---|")
    base = None
    with tempfile.TemporaryDirectory() as tmp:
        spec = Path(tmp) / "spec.toml"
        spec.write_text(SPEC.format(samples=args.samples, room=ROOT / "examples" / "room.png"))
        for n in counts:
            db = Path(tmp) / f"r{n}.sqlite"
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "cnnpath", "sweep", "run", str(spec), "-o",
                            str(db), "--workers", str(n), "-q"], check=True)
            wall = time.perf_counter() - t0
            with sqlite3.connect(db) as c:
                cases, busy = c.execute("SELECT count(*), sum(wall_time) FROM cases").fetchone()
            rate = cases / wall
            base = base or rate
            print(f"| {n} | {cases} | {wall:.1f} | {rate:.3f} | {rate / base:.2f}x | "
                  f"{busy / cases:.2f} | {1 - busy / (wall * n):.1%} |", flush=True)


if __name__ == "__main__":
    main()
