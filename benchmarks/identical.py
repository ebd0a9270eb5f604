"""Two trees give the same bytes: the outputs of a fixed set of CLI jobs, compared file by file.

    python3 benchmarks/identical.py --before "python3" --before-cwd /tmp \
        --after /path/to/venv/bin/python [--size 200] [--out DIR] [--settings off,front,...]

Each interpreter runs (from its working folder, so it imports its own tree) the jobs of
tests/mna/test_determinism.py, a SIZE x SIZE free wave (``compile`` then ``simulate --crossings
--stats``, the rawfile holding the middle row) and a one-wave ``solve`` of examples/room.png, once per setting of the three
acceleration switches (``off``: CNNPATH_FRONT=0 CNNPATH_LATENT=0 CNNPATH_JIT=0; ``front``:
1 0 0; ``latent``: 1 1 0; ``on``: 1 1 1), with SOURCE_DATE_EPOCH fixed. Rawfiles, netlists
and crossings must be equal byte for byte; JSON documents after dropping wall times
(``WALL``: ``wall_time``, the ``--stats`` CPU and setup times). Both trees write into the
same folder name in turn (a netlist names its map's path). Prints one line per file and
setting, and exits 1 when any differs.
"""

import argparse
import json
import os
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT / "tests"), str(ROOT / "tests" / "mna")]

from test_determinism import EPOCH, JOBS, MAP, RUNNER  # noqa: E402

SETTINGS = {"off": ("0", "0", "0"), "front": ("1", "0", "0"), "latent": ("1", "1", "0"),
            "on": ("1", "1", "1")}  # CNNPATH_FRONT, CNNPATH_LATENT, CNNPATH_JIT
WALL = ("wall_time", "setup_time", "setup_cpu_time", "engine_cpu_time", "import_cpu_time",
        "jit_cpu_time", "process_cpu_time")  # measured, not computed


def jobs(size):
    """[(output file, argv)]: the determinism jobs, the free wave, the one-wave solve."""
    c = size // 2
    return JOBS + [
        ("free.cir", ["compile", "{out}/free.txt", "--target", f"{c},{c}", "-o", "{out}/free.cir"]),
        ("free.raw", ["simulate", "{out}/free.cir", "-o", "{out}/free.raw", "-q",
                      "--save", f"v(n{c}_*)",
                      "--crossings", "{out}/free.npy", "--stats", "{out}/free_stats.json"]),
        ("free.npy", None), ("free_stats.json", None),
        ("room.json", ["solve", str(ROOT / "examples" / "room.png"), "--start", "45,37",
                       "--target", "5,5", "--mode", "one-wave", "--json", "{out}/room.json",
                       "-q"]),
    ]


def run(python, cwd, folder, setting, size):
    """Run every job with ``python`` (a command line) from ``cwd``; the outputs end in
    ``folder``."""
    out = folder.parent / "work"
    out.mkdir(parents=True)
    (out / "map.txt").write_text(MAP)
    (out / "free.txt").write_text(("." * size + "\n") * size)
    argvs = [[a.format(map=out / "map.txt", out=out) for a in argv]
             for _, argv in jobs(size) if argv is not None]
    front, latent, jit = SETTINGS[setting]
    env = {**os.environ, "PYTHONHASHSEED": "1", "SOURCE_DATE_EPOCH": EPOCH,
           "CNNPATH_FRONT": front, "CNNPATH_LATENT": latent, "CNNPATH_JIT": jit}
    t0 = time.perf_counter()
    p = subprocess.run(shlex.split(python) + ["-c", RUNNER.format(jobs=argvs)], cwd=cwd,
                       env=env, capture_output=True, text=True)
    if p.returncode:
        sys.exit(f"{python} ({setting}) failed:\n{p.stderr[-3000:]}")
    out.rename(folder)
    return time.perf_counter() - t0


def without_wall(doc):
    """``doc`` with every wall-clock entry removed (recursively)."""
    if isinstance(doc, dict):
        return {k: without_wall(v) for k, v in doc.items() if k not in WALL}
    if isinstance(doc, list):
        return [without_wall(v) for v in doc]
    return doc


def same(a, b):
    if a.suffix == ".json":
        return without_wall(json.loads(a.read_text())) == without_wall(json.loads(b.read_text()))
    return a.read_bytes() == b.read_bytes()


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--before", required=True, help="python command of the first tree")
    ap.add_argument("--before-cwd", default=str(ROOT))
    ap.add_argument("--after", default=sys.executable, help="python command of the second tree")
    ap.add_argument("--after-cwd", default=str(ROOT))
    ap.add_argument("--size", type=int, default=200)
    ap.add_argument("--settings", default=",".join(SETTINGS))
    ap.add_argument("--out", default=None, help="keep the outputs here (default: a temp dir)")
    args = ap.parse_args()
    base = Path(args.out or tempfile.mkdtemp(prefix="identical-"))
    bad = 0
    for setting in args.settings.split(","):
        ta = run(args.before, args.before_cwd, base / setting / "before", setting, args.size)
        tb = run(args.after, args.after_cwd, base / setting / "after", setting, args.size)
        print(f"{setting}: before {ta:.1f} s, after {tb:.1f} s")
        for name, _ in jobs(args.size):
            a, b = base / setting / "before" / name, base / setting / "after" / name
            ok = same(a, b)
            bad += not ok
            print(f"  {name:16s} {a.stat().st_size:>10d} bytes  {'same' if ok else 'DIFFERENT'}")
    print("all identical" if not bad else f"{bad} files differ")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
