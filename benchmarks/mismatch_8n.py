"""Mismatched 8-neighbour chips at the candidate operating points (docs/path-quality.md).

    python3 benchmarks/mismatch_8n.py --json docs/data/mismatch-8n.json
    python3 benchmarks/mismatch_8n.py --table-from docs/data/mismatch-8n.json
    python3 benchmarks/mismatch_8n.py --neighbours 4 --json docs/data/mismatch-4n-corners.json

One map per kind (``KINDS``, side 24, seed 9001; benchmarks/path_bench.py), one target and
six start cells drawn from its free cells; the nominal chip and four chips drawn with
sigma_j 3 % (seeds ``CHIPS``: the first seeds whose draw leaves a free cell with no low
state at 22 uA), each solved in one-wave mode with 8 neighbours at every point of
``POINTS``. Per point: the solves' outcomes, the mean and worst excess over the octile
optimum and the median chip time; ``fires`` counts the free cells whose J scale puts J_P
below the bias (no low state). With ``--neighbours 4`` the same chips with 4 neighbours at
21 uA with and without the corner bias (``POINTS_4``; excess over the BFS optimum).
"""

import argparse
import json
import statistics
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from path_bench import kind_map  # noqa: E402

from cnnpath.devices.cell import load_params  # noqa: E402
from cnnpath.flows.solve import solve_one_wave  # noqa: E402
from cnnpath.netlist.maps import from_free  # noqa: E402
from cnnpath.netlist.mismatch import Mismatch  # noqa: E402

KINDS = ("rooms", "random20", "maze", "warehouse", "open")
CHIPS = {"rooms": (0, 9, 10, 14, 15), "random20": (0, 9, 10, 14, 15), "maze": (0, 9, 10, 15, 24),
         "warehouse": (0, 9, 10, 15, 20), "open": (0, 9, 10, 14, 15)}
POINTS = {"21 uA": dict(ib=21e-6), "22 uA": dict(ib=22e-6),
          "22 uA, R_on 90 k, diagonal 450 k": dict(ib=22e-6, ron=90e3, diag_ron=450e3)}
POINTS_4 = {"21 uA, no corner bias": dict(ib=21e-6, corner_bias=0.0),
            "21 uA, corner bias 3 % a notch": dict(ib=21e-6, corner_bias=0.03)}
SIGMA_J = 0.03


def run(n=8):
    jp = load_params().peak[1]
    points = POINTS if n == 8 else POINTS_4
    rows = []
    for kind in KINDS:
        free = kind_map(kind, 24, 9001)
        md = from_free(free, kind)
        cells = [tuple(int(v) for v in c) for c in np.argwhere(free)]
        pick = np.random.default_rng(5).choice(len(cells), 7, replace=False)
        target, starts = cells[pick[0]], [cells[i] for i in pick[1:]]
        for seed in CHIPS[kind]:
            mm = Mismatch(sigma_j=SIGMA_J, seed=seed) if seed else None
            for name, kw in points.items():
                res = solve_one_wave(md, starts, target, ib=kw["ib"], mismatch=mm,
                                     neighbours=n, diag_ron=kw.get("diag_ron"),
                                     ron=kw.get("ron"), corner_bias=kw.get("corner_bias"))
                fires = 0 if mm is None else int((self_firing(md, target, kw, mm, n) & free).sum())
                rows.append(dict(kind=kind, chip=seed, point=name, fires=fires,
                                 outcomes=[r.outcome for r in res],
                                 excess=[r.length / (r.optimum_8 if n == 8 else r.bfs_optimum)
                                         - 1 if r.reached else None for r in res],
                                 chip_time=[float(r.hardware_time["total"]) for r in res]))
                print(kind, seed, name, rows[-1]["outcomes"], file=sys.stderr, flush=True)
    return {"sigma_j": SIGMA_J, "neighbours": n, "rows": rows}


def self_firing(md, target, kw, mm, n):
    """(H, W) bool: the ``n``-neighbour chip's cells with no low state at the point ``kw``."""
    from cnnpath.netlist.compile_map import make_spec

    fires = make_spec(md, target, ib=kw["ib"], mismatch=mm, neighbours=n,
                      corner_bias=kw.get("corner_bias")).cells(md.free).self_firing
    return np.zeros(md.shape, bool) if fires is None else fires


def table(doc):
    n = doc.get("neighbours", 8)
    out = [f"sigma_j {doc['sigma_j'] * 100:g} %, {n} neighbours, maps {', '.join(KINDS)} "
           "(side 24), 6 solves per chip and point; chips: the nominal one and 4 drawn per map.",
           "",
           "| point | chips | chips with a self-firing free cell | solves | optimal | longer "
           "| not reached | spurious | mean / worst excess | median chip time (us) |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    for name in (POINTS if n == 8 else POINTS_4):
        rs = [r for r in doc["rows"] if r["point"] == name]
        outs = [o for r in rs for o in r["outcomes"]]
        ex = [e for r in rs for e in r["excess"] if e is not None]
        ct = [t for r in rs for t in r["chip_time"]]
        mean = statistics.mean(ex) * 100 if ex else float("nan")
        worst = max(ex) * 100 if ex else float("nan")
        out.append(f"| {name} | {len(rs)} | {sum(r['fires'] > 0 for r in rs)} | {len(outs)} "
                   f"| {outs.count('optimal')} | {outs.count('longer')} "
                   f"| {sum(o in ('no-path', 'timeout') for o in outs)} "
                   f"| {outs.count('spurious-wave')} | {mean:.2f} % / {worst:.1f} % "
                   f"| {statistics.median(ct) * 1e6:.2f} |")
    out += ["", "Solves longer than 20 %:", ""]
    for r in doc["rows"]:
        for k, e in enumerate(r["excess"]):
            if e is not None and e > 0.2:
                out.append(f"* {r['kind']}, chip {r['chip']} ({r['fires']} self-firing), "
                           f"{r['point']}, start {k}: {e * 100:.1f} %")
    return "\n".join(out)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json")
    ap.add_argument("--table-from")
    ap.add_argument("--neighbours", type=int, default=8, choices=(4, 8))
    a = ap.parse_args()
    if a.table_from:
        print(table(json.loads(Path(a.table_from).read_text())))
        return
    doc = run(a.neighbours)
    if a.json:
        Path(a.json).write_text(json.dumps(doc, indent=1) + "\n")
    print(table(doc))


if __name__ == "__main__":
    main()
