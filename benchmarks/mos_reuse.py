"""How many transistors of the MOS room keep their last results at each load, and the loads' CPU.

    python3 benchmarks/mos_reuse.py [--tstop 3u] [--runs 3] [--baseline DIR|COMMIT]

A level-1 load is a function of ten numbers per transistor and its fixed parameters (the
voltages it limits, the state it limits them against, the threshold it reads, the
iterate's voltages); a transistor whose ten are the bits of its last evaluation keeps its
results (``devices.mosfet.MosGroup.eval``). The run (``cnnpath simulate`` of the room with
MOS gates, ``examples/room.png --target 5,5``, until ``--tstop``, as
``benchmarks/general.py`` runs it) counts ``MosGroup.reused`` at each load: the mean
fraction kept over the loads, by kind of load (from the iterate, a time point's first from
the prediction), and over each tenth of the loads in turn; and the CPU time (this thread's)
of the loads: their sum and the median load. Each run is a process of its own, the first
untimed (numba compiles a fresh tree's kernels into its cache there), then ``--runs``
timed; with ``--baseline`` (a source checkout DIR or a commit of this
repository) alternated with the same run of that tree's loads: medians of both, and
whether the rawfiles are the same bytes but their date line.
"""

import argparse
import json
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
# ``--tree DIR``: the cnnpath of that source checkout (a run of the baseline)
TREE = sys.argv[sys.argv.index("--tree") + 1] if "--tree" in sys.argv else str(ROOT)
sys.path.insert(0, TREE)
sys.path.insert(1, str(ROOT / "benchmarks"))


def room(folder, tstop):
    """The room's netlist with MOS gates, simulated until ``tstop``."""
    net = folder / "room_mos.cir"
    subprocess.run([sys.executable, "-m", "cnnpath", "compile", str(ROOT / "examples" / "room.png"),
                    "--target", "5,5", "--gates", "mos", "-o", str(net)], check=True,
                   capture_output=True, cwd=ROOT)
    lines = [f".tran 1n {tstop}" if s.lower().startswith(".tran") else s
             for s in net.read_text().splitlines()]
    net.write_text("\n".join(lines) + "\n")
    return net


def counted_run(net):
    """(kind, fraction kept, CPU seconds) of every load of the run of ``net`` but a junction
    start's (the fraction 0.0 in a tree that keeps nothing)."""
    from cnnpath.devices import mosfet
    from cnnpath.flows.cli import main as cli

    rows = []
    real = mosfet.MosGroup.eval

    def counted(grp, x_ext):
        kind = "iterate" if grp.init is None else grp.init[0]
        before = getattr(grp, "reused", 0)
        t0 = time.thread_time()
        out = real(grp, x_ext)
        cpu = time.thread_time() - t0
        if kind != "jct":
            rows.append((kind, (getattr(grp, "reused", 0) - before) / len(grp), cpu))
        return out

    mosfet.MosGroup.eval = counted
    try:
        cli(["simulate", str(net), "-q", "-o", str(net.with_suffix(".raw"))],
            standalone_mode=False)
    finally:
        mosfet.MosGroup.eval = real
    return rows


def one(net, out):
    """A run of ``net`` in this process: its loads' rows as JSON in ``out``."""
    out.write_text(json.dumps(counted_run(net)))


def report(rows, tstop):
    kept = np.array([f for _, f, _ in rows])
    print(f"{len(rows)} loads, TSTOP {tstop}: {kept.mean():.3f} of the transistors kept "
          "their last results on average")
    for kind, name in (("iterate", "from the iterate"), ("pred", "from the prediction")):
        part = np.array([f for c, f, _ in rows if c == kind])
        if len(part):
            print(f"  loads {name}: {len(part)}, {part.mean():.3f} kept")
    print("  by tenth of the loads: " + ", ".join(f"{p.mean():.2f}"
                                                 for p in np.array_split(kept, 10) if len(p)))


def same_raw(a, b):
    """Whether two rawfiles are the same bytes but their date line."""
    a, b = (re.sub(rb"Date: [^\n]*\n", b"", Path(f).read_bytes(), count=1) for f in (a, b))
    return a == b


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tstop", default="3u", help="TSTOP of the room run")
    ap.add_argument("--runs", type=int, default=1, help="runs (medians of the loads' CPU)")
    ap.add_argument("--baseline", metavar="DIR|COMMIT",
                    help="also run the loads of this source checkout or commit, alternated")
    ap.add_argument("--tree", help=argparse.SUPPRESS)  # read above: the tree a run imports
    ap.add_argument("--one", nargs=2, type=Path, help=argparse.SUPPRESS)  # NET OUT: one run
    args = ap.parse_args(argv)
    if args.one:
        return one(*args.one)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        net = room(tmp, args.tstop)
        trees = [("now", str(ROOT))]
        if args.baseline:
            base = Path(args.baseline)
            if not base.is_dir():
                from general import checkout
                base = checkout(args.baseline, tmp / "baseline")
            trees.insert(0, ("baseline", str(base)))
        cpu = {name: [] for name, _ in trees}
        for run in range(args.runs + 1):  # the first untimed: numba compiles and caches
            for name, tree in trees:
                out = tmp / f"{name}.json"
                subprocess.run([sys.executable, __file__, "--tree", tree, "--one", str(net),
                                str(out)], check=True, cwd=ROOT)
                rows = json.loads(out.read_text())
                if run:
                    cpu[name].append((sum(r[2] for r in rows),
                                      statistics.median(r[2] for r in rows)))
                net.with_suffix(".raw").rename(tmp / f"{name}.raw")
        report(rows, args.tstop)
        for name, _ in trees:
            total = statistics.median(c[0] for c in cpu[name])
            each = statistics.median(c[1] for c in cpu[name])
            print(f"{name}: the loads' CPU {total:.2f} s, a load {each * 1e6:.0f} us "
                  f"(medians of {args.runs} runs)")
        if args.baseline:
            print("rawfiles identical: " + ("yes" if same_raw(tmp / "baseline.raw",
                                                             tmp / "now.raw") else "NO"))


if __name__ == "__main__":
    main()
