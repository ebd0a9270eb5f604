"""The chip against a software planner on generated benchmark maps (docs/bench.md).

    python3 benchmarks/bench_vs_software.py --make DIR --sides 16,24,32 --count 5
    cnnpath bench run DIR/*.scen -o DIR/r.sqlite
    python3 benchmarks/bench_vs_software.py --dump DIR/r.sqlite --json docs/data/bench.json
    python3 benchmarks/bench_vs_software.py --table-from docs/data/bench.json --png docs/figures/bench.png

``--make`` writes one map of each kind (random, rooms, maze, warehouse) per side N, N x N,
with a scenario file of ``--count`` instances each (flows/bench_maps.py). ``--dump`` keeps
the instance rows of a results file (without their paths) as JSON; ``--table-from`` prints
the markdown of docs/bench.md from such a file: per map side, the chip's simulated time, eq.
(5) at the chip's steps (hardware mode, one wave per step), and A*'s wall time; per map kind,
success and excess; and writes the figure.
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # run from a checkout without installing

from cnnpath.flows import bench_report as rep  # noqa: E402
from cnnpath.flows.bench_maps import KINDS, make_map, write_benchmark  # noqa: E402

# generator settings per kind for small maps (rooms and corridors scaled to the side)
SETTINGS = {"random": lambda n: dict(density=0.2), "rooms": lambda n: dict(room=max(n // 4, 3)),
            "maze": lambda n: dict(corridor=max(n // 16, 1)),
            "warehouse": lambda n: dict(shelf=max(n // 4, 3))}


def make(folder, sides, count, seed):
    folder.mkdir(parents=True, exist_ok=True)
    for n in sides:
        for k, kind in enumerate(KINDS):
            name = f"{kind}-{n}.map"
            free = make_map(kind, n, n, seed=seed + k, **SETTINGS[kind](n))
            _, insts = write_benchmark(folder, name, free, count, seed + k, n / 2)
            print(f"{folder / name}: {len(insts)} instances")


def dump(results, out):
    from cnnpath.flows.bench_db import read_instances, read_meta

    rows = [{k: v for k, v in r.items() if k != "path"} for r in read_instances(results)]
    meta = read_meta(results)
    doc = {"planner": meta.get("planner"), "options": meta.get("options"), "rows": rows}
    Path(out).write_text(json.dumps(doc, indent=1) + "\n")


def table(doc, png):
    from cnnpath.flows.estimate import default_tp, eq5

    rows = doc["rows"]
    ib = (doc.get("options") or {}).get("ib")
    tp = default_tp(ib)
    sizes = rep.by_size(rows)
    for s in sizes:
        ok = [r for r in rep.ran(rows) if r["reached"] and max(r["height"], r["width"])
              == s["side"]]
        s["eq5_median"] = float(np.median([eq5(r["steps"], tp) for r in ok])) if ok else None
    print(f"{len(rep.ran(rows))} instances on {len({r['map'] for r in rows})} generated maps; "
          f"planner: {doc['planner']}; t_p = {tp * 1e9:.2f} ns for eq. (5).\n")
    print("| map side N | instances | reached | chip time median (us) | eq. (5) median (us) | "
          "A* median (us) | A* / chip |")
    print("|---|---|---|---|---|---|---|")
    for s in sizes:
        print(f"| {s['side']} | {s['instances']} | {s['reached']} | "
              f"{s['chip_time_median'] * 1e6:.2f} | {s['eq5_median'] * 1e6:.2f} | "
              f"{s['planner_time_median'] * 1e6:.1f} | "
              f"{s['planner_time_median'] / s['chip_time_median']:.3g} |")
    print("\n" + rep.crossing_line(sizes, "A*"))
    print("\n" + rep.crossing_line([dict(s, chip_time_median=s["eq5_median"]) for s in sizes],
                                   "A*").replace("chip time", "eq. (5)", 1))
    print("\n| map kind | instances | success | optimal | mean / worst excess |")
    print("|---|---|---|---|---|")
    for kind in KINDS:
        rs = [r for r in rep.ran(rows) if r["map"].startswith(kind + "-")]
        if not rs:
            continue
        ok = [r["excess"] for r in rs if r["reached"] and r["excess"] is not None]
        print(f"| {kind} | {len(rs)} | {sum(r['reached'] for r in rs) / len(rs):.3f} | "
              f"{sum(r['outcome'] == 'optimal' for r in rs) / len(rs):.3f} | "
              f"{np.mean(ok) * 100:.2f} % / {max(ok) * 100:.2f} % |")
    if png:
        rep.timing_figure(rows).savefig(png)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--make", metavar="DIR", type=Path, help="write maps and scenarios here")
    ap.add_argument("--sides", default="16,24,32", help="map sides N for --make")
    ap.add_argument("--count", type=int, default=5, help="instances per map for --make")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--dump", metavar="RESULTS.sqlite", help="keep a results file's rows ...")
    ap.add_argument("--json", metavar="FILE", help="... as JSON here")
    ap.add_argument("--table-from", metavar="FILE", help="print the tables of a --dump file")
    ap.add_argument("--png", metavar="FILE", help="with --table-from: write the figure")
    a = ap.parse_args()
    if a.make:
        make(a.make, [int(s) for s in a.sides.split(",")], a.count, a.seed)
    if a.dump:
        dump(a.dump, a.json)
    if a.table_from:
        table(json.loads(Path(a.table_from).read_text()), a.png)


if __name__ == "__main__":
    main()
