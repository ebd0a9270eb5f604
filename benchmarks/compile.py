"""Map compiler speed: `cnnpath compile` as whole processes, wall time and peak memory.

    python3 benchmarks/compile.py [--runs 3] [--big 1000]

Cases: the 80 x 80 room (examples/room.png) and a BIG x BIG PNG of random 4 x 4 blocks (about
5 % of the area blocked, seeded), target near the top left corner. Each is run ``--runs``
times; the table gives the median wall time, the largest peak resident memory of the runs
(the kernel's accounting of the finished process) and the netlist's size.
"""

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from PIL import Image

ROOT = Path(__file__).resolve().parents[1]


def random_blocks(path, n, seed=1):
    """A free n x n map with random 4 x 4 obstacle blocks over about 5 % of its area."""
    rng = np.random.default_rng(seed)
    img = np.full((n, n), 255, np.uint8)
    for r, c in rng.integers(8, n - 4, size=(n * n // 320, 2)):
        img[r:r + 4, c:c + 4] = 0
    Image.fromarray(img).save(path)


def timed(cmd):
    """Wall seconds and peak resident bytes of one whole process."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    if os.waitstatus_to_exitcode(status) != 0:
        sys.exit(f"failed: {' '.join(map(str, cmd))}\n{proc.stderr.read().decode()}")
    return wall, usage.ru_maxrss * 1024


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3, help="runs per case (median)")
    ap.add_argument("--big", type=int, default=1000, help="side of the large random map")
    args = ap.parse_args()
    exe = [sys.executable, "-m", "cnnpath"]
    with tempfile.TemporaryDirectory() as tmp:
        big = Path(tmp) / f"random{args.big}.png"
        random_blocks(big, args.big)
        cases = [("80x80 room", ROOT / "examples" / "room.png"),
                 (f"{args.big}x{args.big} random blocks", big)]
        print(f"| `cnnpath compile` of | wall s (median of {args.runs}) | peak memory MB "
              "| netlist MB |")
        print("|---|---|---|---|")
        for name, src in cases:
            out = Path(tmp) / "out.cir"
            runs = [timed([*exe, "compile", str(src), "--target", "5,5", "-o", str(out)])
                    for _ in range(args.runs)]
            wall = statistics.median(w for w, _ in runs)
            peak = max(m for _, m in runs)
            print(f"| {name} | {wall:.2f} | {peak / 1e6:.0f} | {out.stat().st_size / 1e6:.1f} |",
                  flush=True)


if __name__ == "__main__":
    main()
