"""Path quality on generated benchmark maps with `cnnpath bench run` (docs/path-quality.md).

    python3 benchmarks/path_bench.py --make DIR [--seed 101] [--sides 16,24,32] [--count 4]
    python3 benchmarks/path_bench.py --run DIR [--neighbours 4,8] [--windows 6n,0] [--workers 2]
    python3 benchmarks/path_bench.py --dump DIR --json docs/data/path-bench.json
    python3 benchmarks/path_bench.py --table-from docs/data/path-bench.json

``--make`` writes one map per kind and side, N x N (``KINDS``: random maps at 10, 20, 30 and
35 % obstacles, rooms, a maze, a warehouse, and open maps with a few straight walls), each
with a scenario file of ``--count`` instances at least N/2 apart (flows/bench_maps.py); map k
of a kind uses seed ``--seed`` + k. ``--run`` runs `cnnpath bench run` on every scenario of
DIR once per neighbour count and tie window (``DIR/r<n>-<window>.sqlite``; a second run
resumes). ``--dump`` keeps the rows of those files as JSON, ``--table-from`` prints the tables
of such a file: per map kind and chip, the share of optimal paths and the mean and worst
excess, then the worst instances.
"""

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # run from a checkout without installing

from cnnpath.flows.bench_maps import make_map, write_benchmark  # noqa: E402

KINDS = ("random10", "random20", "random30", "random35", "rooms", "maze", "warehouse", "open")


def kind_map(kind, n, seed):
    """The boolean map of ``kind`` (``KINDS``), n x n."""
    if kind.startswith("random"):
        return make_map("random", n, n, seed=seed, density=int(kind[6:]) / 100)
    if kind == "open":  # a few straight walls, a quarter to half the side long
        rng = np.random.default_rng(seed)
        free = np.ones((n, n), dtype=bool)
        for _ in range(max(2, n // 8)):
            length = int(rng.integers(n // 4, n // 2 + 1))
            r, c = (int(v) for v in rng.integers(0, n, 2))
            if rng.random() < 0.5:
                free[r, c:c + length] = False
            else:
                free[r:r + length, c] = False
        return free
    kw = {"rooms": dict(room=max(n // 4, 3)), "maze": dict(corridor=max(n // 16, 1)),
          "warehouse": dict(shelf=max(n // 4, 3))}[kind]
    return make_map(kind, n, n, seed=seed, **kw)


def make(folder, sides, count, seed, maps=1):
    folder.mkdir(parents=True, exist_ok=True)
    for n in sides:
        for j in range(maps):
            for k, kind in enumerate(KINDS):
                name = f"{kind}-{n}.map" if maps == 1 else f"{kind}-{n}-{j}.map"
                s = seed + k + len(KINDS) * j
                write_benchmark(folder, name, kind_map(kind, n, s), count, s, n / 2)
    print(f"{folder}: {len(sides) * len(KINDS) * maps} maps, {count} instances each")


def results_name(n, window):
    return f"r{n}-{window}.sqlite"


def run(folder, neighbours, windows, workers, extra=(), tag=""):
    exe = Path(sys.executable).with_name("cnnpath")
    scens = sorted(str(p) for p in folder.glob("*.scen"))
    for n in neighbours:
        for w in windows:
            cmd = [str(exe), "bench", "run", *scens, "-o",
                   str(folder / results_name(n, w + tag)), "--neighbours", str(n),
                   "--tie-window", w, "-q", *extra]
            if workers:
                cmd += ["--workers", str(workers)]
            print(" ".join(cmd[:3]) + f" DIR/*.scen --neighbours {n} --tie-window {w} " +
                  " ".join(extra), flush=True)
            subprocess.run(cmd, check=True)


def dump(folders, out):
    """Keep the runs of ``folders`` as JSON; files of the same name in several folders (one
    run split over processes, the same options) are one run, each instance once."""
    from cnnpath.flows.bench_db import read_instances, read_meta

    runs = {}
    keep = ("map", "index", "start_row", "start_col", "target_row", "target_col",
            "optimal", "length", "steps", "excess", "reached", "outcome", "chip_time")
    for folder in folders:
        for f in sorted(folder.glob("r*-*.sqlite")):
            n, w = f.stem[1:].split("-", 1)
            run = runs.setdefault(f.name, {"neighbours": int(n), "tie_window": w,
                                           "options": read_meta(f).get("options"), "rows": {}})
            if run["options"] != read_meta(f).get("options"):
                sys.exit(f"{f}: other options than {f.name} of an earlier folder")
            for r in read_instances(f):
                if r["outcome"] is not None:
                    run["rows"].setdefault((r["map"], r["index"]), {k: r[k] for k in keep})
    doc = {"runs": [{**run, "rows": list(run["rows"].values())} for run in runs.values()]}
    Path(out).write_text(json.dumps(doc, indent=1) + "\n")


def kind_of(row):
    return row["map"].split("-", 1)[0]


def label(run):
    """A run's chip: neighbours, tie window, the bias when not the nominal, with 4 neighbours
    the corner bias (when the run names one), and with 8 the door gain (when the run names
    one), the diagonal delay and the diagonal R_on when not the default."""
    from cnnpath.netlist.couplings import DIAG_RON

    opts = run.get("options") or {}
    ib, gain, corner = opts.get("ib"), opts.get("door_gain"), opts.get("corner_bias")
    extra = ""
    if run["neighbours"] == 4 and corner is not None:
        extra = f", corner bias {corner * 100:g} % a notch" if corner else ", no corner bias"
    if run["neighbours"] == 8:
        extra = (f", doors x{gain:g}" if gain is not None else ", no door gain") + \
            f", diagonal delay {opts['timing']['diag_delay'] * 1e9:g} ns"
        ron = opts.get("diag_ron", DIAG_RON)
        extra += f", diagonal R_on {ron / 1e3:g} kOhm" if ron != DIAG_RON else ""
    return (f"{run['neighbours']} neighbours, window {run['tie_window'].split('-')[0]}" +
            (f", I_B = {ib * 1e6:g} uA" if ib else "") + extra)


def table(doc, worst=8):
    runs = doc["runs"]
    print(f"{len({(r['map'], r['index']) for run in runs for r in run['rows']})} instances on "
          f"{len({r['map'] for run in runs for r in run['rows']})} maps; one-wave mode.\n")
    print("| map kind | chip | instances | reached | optimal | mean excess | worst excess | "
          "median chip time (us) |")
    print("|---|---|---|---|---|---|---|---|")
    for kind in KINDS + ("all",):
        for run in runs:
            rs = [r for r in run["rows"] if kind in ("all", kind_of(r))]
            if not rs:
                continue
            ok = [r for r in rs if r["reached"]]
            exc = [r["excess"] for r in ok if r["excess"] is not None]
            times = [r["chip_time"] for r in ok if r["chip_time"] is not None]
            mean = f"{np.mean(exc) * 100:.2f} %" if exc else "-"
            top = f"{max(exc) * 100:.2f} %" if exc else "-"
            print(f"| {kind} | {label(run)} | "
                  f"{len(rs)} | {len(ok)} | {sum(r['outcome'] == 'optimal' for r in rs)} | "
                  f"{mean} | {top} | "
                  f"{np.median(times) * 1e6 if times else math.nan:.2f} |")
    for run in runs:
        rs = sorted(run["rows"], key=lambda r: (r["reached"], -(r["excess"] or 0)))[:worst]
        print(f"\nWorst instances, {label(run)}:\n")
        for r in rs:
            what = (f"excess {r['excess'] * 100:.2f} % ({r['length']:.2f} against "
                    f"{r['optimal']:.2f})" if r["reached"] else r["outcome"])
            print(f"* {r['map']} #{r['index']}: {r['start_row']},{r['start_col']} to "
                  f"{r['target_row']},{r['target_col']}: {what}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--make", metavar="DIR", type=Path, help="write maps and scenarios here")
    ap.add_argument("--sides", default="16,24,32", help="map sides N for --make")
    ap.add_argument("--count", type=int, default=4, help="instances per map for --make")
    ap.add_argument("--seed", type=int, default=101, help="first map seed for --make")
    ap.add_argument("--maps", type=int, default=1, help="maps per kind and side for --make")
    ap.add_argument("--run", metavar="DIR", type=Path, help="run cnnpath bench on DIR")
    ap.add_argument("--neighbours", default="4,8", help="neighbour counts for --run "
                    "(and the runs --table-from shows)")
    ap.add_argument("--windows", default="6n,0", help="tie windows for --run")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--options", default="", help="more `bench run` options for --run")
    ap.add_argument("--tag", default="", help="results name suffix for --run (r<n>-<window><tag>)")
    ap.add_argument("--dump", metavar="DIR", help="keep DIR's results (DIR,DIR...: one run "
                    "split over folders) ...")
    ap.add_argument("--json", metavar="FILE", help="... as JSON here")
    ap.add_argument("--table-from", metavar="FILE",
                    help="print the tables of a --dump file (FILE,FILE...: their runs together)")
    a = ap.parse_args()
    if a.make:
        make(a.make, [int(s) for s in a.sides.split(",")], a.count, a.seed, a.maps)
    if a.run:
        run(a.run, [int(s) for s in a.neighbours.split(",")], a.windows.split(","), a.workers,
            a.options.split(), a.tag)
    if a.dump:
        dump([Path(f) for f in a.dump.split(",")], a.json)
    if a.table_from:
        shown = {int(s) for s in a.neighbours.split(",")}
        table({"runs": [run for f in a.table_from.split(",")
                        for run in json.loads(Path(f).read_text())["runs"]
                        if run["neighbours"] in shown]})


if __name__ == "__main__":
    main()
