"""The design-space map of path optimality: coupling, bias and scan period (docs/path-quality.md).

    python3 benchmarks/design_space.py --run DIR [--workers 2] [--seed 301] [--sets 2]
    python3 benchmarks/design_space.py --run DIR --check --seed 7301 --sets 1
    python3 benchmarks/design_space.py --dump DIR --json docs/data/design-space.json
    python3 benchmarks/design_space.py --table-from docs/data/design-space.json \\
        --png docs/figures/design-space.png

``--sets`` maps per kind of benchmarks/path_bench.py (side ``--side``, seeds from ``--seed``), one
target in its largest region and ``--starts`` start cells at least a quarter of the side from
it. Every grid point of ``POINTS`` (chip, axis R_on, diagonal R_on, I_B, scan period) is one
task per map on the sweep machinery (``sweep_run.run_tasks``: Dask workers, each finished
task written at once to ``DIR/design.sqlite``, a second run resumes): one simulated wave in
one-wave mode (``solve_one_wave``, ideal reset) gives every start's path and chip time.
``--check`` runs only the few points of ``CHECK`` (on maps of other seeds: the held-out
check of the point chosen from the grid). ``--table-from`` prints, per point, the share of paths reached and optimal, the mean and worst
excess over the optimum (BFS's with 4 neighbours, octile with 8) and the median chip time;
``--png`` draws mean excess against median chip time.
"""

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # run from a checkout without installing
sys.path.insert(0, str(ROOT / "benchmarks"))

from path_bench import KINDS, kind_map  # noqa: E402

from cnnpath.flows.sweep_db import RUN_UNITS, ResultsDB, read_query  # noqa: E402


def grid():
    """(neighbours, R_on, diagonal R_on, I_B, scan period) per point: R_on from the default
    40 kOhm towards propagation failure (148 kOhm in a chain at 21 uA, docs/cell-model.md;
    in the array at 120 kOhm and 21 uA no wave leaves the target),
    the diagonal gate 2.5 or 5 times the axis one, two biases, and a slower scan."""
    pts = []
    for n in (4, 8):
        for ron in (40e3, 60e3, 90e3):
            for ib in (21e-6, 22e-6):
                for ratio in ((2.5,) if n == 4 else (2.5, 5.0)):
                    pts.append((n, ron, ratio * ron, ib, 1e-9))
        pts.append((n, 40e3, 100e3, 21e-6, 3e-9))
    return tuple(pts)


POINTS = grid()
# the held-out check: the defaults, the bias alone, and the weak-coupling point at 22 uA
CHECK = ((4, 40e3, 100e3, 21e-6, 1e-9), (4, 40e3, 100e3, 22e-6, 1e-9),
         (8, 40e3, 100e3, 21e-6, 1e-9), (8, 40e3, 100e3, 22e-6, 1e-9),
         (8, 90e3, 450e3, 22e-6, 1e-9))
COLUMNS = (("map", "TEXT"), ("neighbours", "INTEGER"), ("ron", "REAL"), ("diag_ron", "REAL"),
           ("ib", "REAL"), ("scan_period", "REAL"), ("target_row", "INTEGER"),
           ("target_col", "INTEGER"), ("starts", "INTEGER"), ("reached", "INTEGER"),
           ("excess", "TEXT"), ("chip_time", "TEXT"), ("tp", "REAL"), ("wall_time", "REAL"),
           ("error", "TEXT"))
NAMES = tuple(n for n, _ in COLUMNS)
KEYS = ("map", "neighbours", "ron", "diag_ron", "ib", "scan_period")


class DesignDB(ResultsDB):
    """One row per map and grid point: its starts' excesses and chip times as JSON lists."""

    TABLE = "points"
    SCHEMA = COLUMNS
    KEYS = KEYS
    FOREIGN = "this results file holds another design-space grid (give a new DIR)"
    UNITS = tuple(("points",) + u for u in (
        ("ron", "Ohm", "axis pass-gate on-resistance"),
        ("diag_ron", "Ohm", "diagonal pass-gate on-resistance (8 neighbours)"),
        ("ib", "A", "cell bias"), ("scan_period", "s", "winner scan period"),
        ("excess", "1", "JSON list: length / optimum - 1 per start (null: not reached)"),
        ("chip_time", "s", "JSON list: simulated chip time per start"),
        ("tp", "s", "the cell's t_p estimate at this bias"))) + RUN_UNITS


def maps(side, seed, n_starts, sets=1):
    """(name, free, target, starts) per map kind and set (set j: seeds ``seed`` + 10 j + k)."""
    from cnnpath.netlist.couplings import free_regions

    out = []
    for j, k in ((j, k) for j in range(sets) for k in range(len(KINDS))):
        kind, seed_k = KINDS[k], seed + 10 * j + k
        free = kind_map(kind, side, seed_k)
        _, lab = free_regions(free)
        cells = np.argwhere(lab == np.bincount(lab[lab >= 0]).argmax())
        rng = np.random.default_rng([seed_k, side, k])
        target = tuple(int(v) for v in cells[rng.integers(len(cells))])
        far = [tuple(int(v) for v in c) for c in cells
               if max(abs(c[0] - target[0]), abs(c[1] - target[1])) >= side / 4]
        starts = [far[i] for i in rng.permutation(len(far))[:n_starts]]
        out.append((f"{kind}-{side}-{j}", free, target, starts))
    return out


def run_point(name, free, target, starts, point):
    """One task: one wave at ``point``, every start's excess and chip time (a row dict)."""
    from cnnpath.flows.controller import Timing
    from cnnpath.flows.solve import solve_one_wave
    from cnnpath.netlist.maps import from_free

    n, ron, diag_ron, ib, period = point
    t0 = time.perf_counter()
    row = dict(map=name, neighbours=n, ron=ron, diag_ron=diag_ron, ib=ib, scan_period=period,
               target_row=target[0], target_col=target[1], starts=len(starts), reached=0,
               excess=None, chip_time=None, tp=None, error=None)
    try:
        res = solve_one_wave(from_free(free, name), starts, target, ib=ib, ron=ron,
                             timing=Timing(scan_period=period), neighbours=n,
                             diag_ron=diag_ron)
        exc = []
        for r in res:
            opt = r.optimum_8 if n == 8 else r.bfs_optimum
            e = r.length / opt - 1 if r.reached else None
            exc.append(None if e is None else (0.0 if e < 1e-9 else e))
        row.update(reached=sum(r.reached for r in res), excess=json.dumps(exc),
                   chip_time=json.dumps([r.hardware_time["total"] for r in res]),
                   tp=res[0].tp)
    except Exception as e:  # noqa: BLE001 - one failing point must not stop the map
        row["error"] = f"{type(e).__name__}: {e}"
    row["wall_time"] = time.perf_counter() - t0
    return row


def run(folder, side, seed, n_starts, workers, sets, points=POINTS):
    from cnnpath.flows.sweep_run import run_tasks

    folder.mkdir(parents=True, exist_ok=True)
    plan = json.dumps(dict(side=side, seed=seed, starts=n_starts, sets=sets, points=points))
    import hashlib

    db = DesignDB(folder / "design.sqlite", hashlib.sha256(plan.encode()).hexdigest()[:16],
                  spec_text=plan)
    done = db.done()
    jobs = [(name, free, target, starts, p) for name, free, target, starts in
            maps(side, seed, n_starts, sets) for p in points if (name, *p) not in done]
    print(f"{len(jobs)} tasks to run", file=sys.stderr, flush=True)
    try:
        run_tasks(run_point, jobs, db, workers=workers,
                  say=lambda m: print(m, file=sys.stderr),
                  progress=lambda k, total: print(f"{k}/{total}", file=sys.stderr, flush=True))
    finally:
        db.close()


def dump(folder, out):
    rows = read_query(folder / "design.sqlite", f"SELECT {', '.join(NAMES)} FROM points",
                      NAMES, "design-space")
    meta = read_query(folder / "design.sqlite", "SELECT value FROM meta WHERE key = "
                      "'spec_text'", ("value",), "design-space")
    doc = {"plan": json.loads(meta[0]["value"]), "rows": rows}
    tmp = Path(str(out) + ".tmp")
    tmp.write_text(json.dumps(doc, indent=1) + "\n")
    tmp.replace(out)


def summary(doc):
    """Per grid point: (point, starts, reached, optimal, mean, worst, median chip time, t_p)."""
    out = []
    for p in doc["plan"]["points"]:
        rs = [r for r in doc["rows"] if (r["neighbours"], r["ron"], r["diag_ron"], r["ib"],
                                         r["scan_period"]) == tuple(p)]
        exc = [e for r in rs if r["excess"] for e in json.loads(r["excess"])]
        times = [t for r in rs if r["chip_time"]
                 for t, e in zip(json.loads(r["chip_time"]), json.loads(r["excess"]))
                 if e is not None]
        fin = [e for e in exc if e is not None]
        tp = [r["tp"] for r in rs if r["tp"]]
        out.append((tuple(p), len(exc), len(fin), sum(e == 0 for e in fin),
                    float(np.mean(fin)) if fin else math.nan,
                    max(fin) if fin else math.nan,
                    float(np.median(times)) if times else math.nan,
                    tp[0] if tp else math.nan))
    return out


def table(doc):
    plan = doc["plan"]
    names = sorted({r["map"] for r in doc["rows"]})
    kinds = [k for k in KINDS if any(m.split("-")[0] == k for m in names)]
    print(f"{len(names)} maps ({', '.join(kinds)}), side {plan['side']}, seeds from "
          f"{plan['seed']}, {plan['starts']} start cells each; one wave per map and point, "
          "one-wave mode, the default winner rule.\n")
    print("| chip | R_on | diagonal R_on | I_B | scan period | t_p (ns) | reached | optimal | "
          "mean excess | worst excess | median chip time (us) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for (n, ron, dr, ib, sp), k, ok, opt, mean, worst, t, tp in summary(doc):
        print(f"| {n} | {ron / 1e3:g} k | {dr / 1e3:g} k | {ib * 1e6:g} uA | {sp * 1e9:g} ns | "
              f"{tp * 1e9:.2f} | {ok}/{k} | {opt}/{k} | {mean * 100:.2f} % | "
              f"{worst * 100:.1f} % | {t * 1e6:.2f} |")


def figure(doc, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
    marks = {40e3: "o", 60e3: "s", 90e3: "^"}
    for ax, n in zip(axes, (4, 8)):
        for (nn, ron, dr, ib, sp), k, ok, opt, mean, worst, t, tp in summary(doc):
            if nn != n or not ok:
                continue
            colour = "tab:blue" if ib < 21.5e-6 else "tab:red"
            face = colour if dr <= 2.5 * ron + 1 else "none"
            ax.scatter(t * 1e6, mean * 100, marker=marks.get(ron, "x"), edgecolors=colour,
                       facecolors=face if sp < 2e-9 else "none", s=60 if sp < 2e-9 else 110,
                       linewidths=1.5)
            if ok < k:
                ax.annotate(f"{k - ok} not reached", (t * 1e6, mean * 100), fontsize=7,
                            xytext=(4, 4), textcoords="offset points")
        ax.axhline(1.0 if n == 8 else 0.5, color="0.4", ls="--", lw=1)  # the mean targets
        ax.set_title(f"{n} neighbours (dashed: the target mean)")
        ax.set_xlabel("median chip time per solve (us)")
        ax.set_ylabel("mean excess over the optimum (%)")
        ax.grid(alpha=0.3)
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], marker=m, ls="", color="k", label=f"R_on {r / 1e3:g} k")
               for r, m in marks.items()]
    handles += [Line2D([], [], marker="o", ls="", color=c, label=f"I_B {b} uA")
                for c, b in (("tab:blue", 21), ("tab:red", 22))]
    handles += [Line2D([], [], marker="o", ls="", mfc="none", color="k",
                       label="diagonal R_on 5 R_on (8) / scan 3 ns (large)")]
    axes[1].legend(handles=handles, fontsize=7, loc="best")
    fig.tight_layout()
    tmp = Path(str(path) + ".tmp.png")
    fig.savefig(tmp, dpi=110)
    tmp.replace(path)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", metavar="DIR", type=Path, help="run the grid into DIR")
    ap.add_argument("--side", type=int, default=24)
    ap.add_argument("--seed", type=int, default=301)
    ap.add_argument("--starts", type=int, default=16, help="start cells per map")
    ap.add_argument("--sets", type=int, default=2, help="maps per kind")
    ap.add_argument("--check", action="store_true", help="run the CHECK points, not the grid")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--dump", metavar="DIR", type=Path, help="keep DIR's results ...")
    ap.add_argument("--json", metavar="FILE", help="... as JSON here")
    ap.add_argument("--table-from", metavar="FILE", help="print the table of a --dump file")
    ap.add_argument("--png", metavar="FILE", help="with --table-from: the figure")
    a = ap.parse_args()
    if a.run:
        run(a.run, a.side, a.seed, a.starts, a.workers, a.sets, CHECK if a.check else POINTS)
    if a.dump:
        dump(a.dump, a.json)
    if a.table_from:
        doc = json.loads(Path(a.table_from).read_text())
        table(doc)
        if a.png:
            figure(doc, a.png)


if __name__ == "__main__":
    main()
