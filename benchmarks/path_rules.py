"""Winner rules read from full waves: many instances per simulated wave (docs/path-quality.md).

    python3 benchmarks/path_rules.py --seeds 1,2 --json docs/data/path-rules-study.json
    python3 benchmarks/path_rules.py --seeds 101,102 --json docs/data/path-rules-held-out.json
    python3 benchmarks/path_rules.py --seeds 101,102 --ib 22e-6 --json FILE
    python3 benchmarks/path_rules.py --table-from docs/data/path-rules-study.json
    python3 benchmarks/path_rules.py --show rooms,16,2 --target 10,11 --start 5,15 --chip 4

For every map (benchmarks/path_bench.py's kinds, sides ``--sides``, one map per kind, side
and seed) and ``--targets`` targets in its largest region, one wave of the chip (nominal, or
at the bias ``--ib``) runs until it has died out (one-wave mode's wave, not stopped at a
start: every cell's first V_W crossing); ``--starts`` start cells at least a quarter of the
side from the target are read from it with ``solve.read_path``, the scan hardware mode
does, under each rule of ``RULES`` (diagonal delay, tie window). The optimum is BFS's (4
neighbours) or the octile one (networkx, 8 neighbours). The JSON keeps, per rule, chip and
map kind, the instance count, the reached and optimal counts, the mean and worst excess and
the worst instance.
``--show KIND,SIDE,SEED`` prints one wave's crossing times (ns) around one instance, with the
path of the first-seen rule (``a``), of the default rule (``b``) or both (``*``), and the
BFS distances (4 neighbours). ``--over FILE`` lists the 8-neighbour instances of a
`path_bench.py --dump` file over the 8.24 % bound, each read again from one full wave under
the tie windows ``--windows``. ``--operating KIND,SIDE,SEED`` solves one instance (one-wave
mode, ``--chip`` neighbours) at a few biases and diagonal on-resistances (``OPERATING``).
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

from cnnpath.netlist.units import parse_value  # noqa: E402

# (diagonal delay, tie window) per rule; the first is the rule before the window
RULES = ((3e-9, 0.0), (3e-9, 4e-9), (3e-9, 6e-9), (3e-9, 10e-9), (0.0, 6e-9), (0.0, 0.0))


def full_wave(free, target, n, ib=None, mismatch=None, corner_bias=None, diag_ron=None,
              door_gain=None):
    """Every cell's first V_W crossing (s; nan = never) of one wave from ``target`` (bias
    ``ib``, None: the nominal; ``mismatch`` a ``Mismatch`` or None; ``corner_bias`` None:
    the compiler's default; ``diag_ron`` the diagonal gates' on-resistance, None: the
    default; ``door_gain`` None: the compiler's default)."""
    from cnnpath.flows.controller import Chip, Quiet
    from cnnpath.netlist.couplings import DIAG_RON
    from cnnpath.netlist.maps import from_free

    chip = Chip(from_free(free, "<bench>"), [target], ib=ib, reset="ideal", neighbours=n,
                mismatch=mismatch, corner_bias=corner_bias, door_gain=door_gain,
                diag_ron=DIAG_RON if diag_ron is None else diag_ron)
    chip.arm()
    quiet = Quiet(chip.x, chip.stim_end)
    res = chip._run(target, quiet.update, crossing_level=chip.vw)
    return np.asarray(res.crossings)[chip.nodes]


def optima(free, target, n):
    """Shortest lengths from every cell to ``target`` (nan where unreachable)."""
    import networkx as nx

    from cnnpath.flows.solve import grid_graph

    h, w = free.shape
    d = np.full((h, w), np.nan)
    lengths = nx.single_source_dijkstra_path_length(grid_graph(free, n),
                                                    target[0] * w + target[1])
    for node, v in lengths.items():
        d[node // w, node % w] = v
    return d


def instances(kinds, sides, seeds, n_targets, n_starts):
    """(kind, side, seed, free, target, starts) per wave, seeded."""
    from cnnpath.netlist.couplings import free_regions

    for kind in kinds:
        for side in sides:
            for seed in seeds:
                free = kind_map(kind, side, seed)
                _, lab = free_regions(free)
                cells = np.argwhere(lab == np.bincount(lab[lab >= 0]).argmax())
                rng = np.random.default_rng([seed, side, KINDS.index(kind)])
                for _ in range(n_targets):
                    t = tuple(int(v) for v in cells[rng.integers(len(cells))])
                    yield kind, side, seed, free, t, rng


def study(kinds, sides, seeds, n_targets, n_starts, say=print, ib=None):
    from cnnpath.flows.solve import path_length, read_path

    acc = {}
    t0 = time.perf_counter()
    waves = 0
    for kind, side, seed, free, target, rng in instances(kinds, sides, seeds, n_targets,
                                                          n_starts):
        for n in (4, 8):
            cross = full_wave(free, target, n, ib)
            waves += 1
            opt = optima(free, target, n)
            ok = np.argwhere(np.isfinite(opt) & (opt >= side / 4))
            starts = ok[rng.permutation(len(ok))[:n_starts]]
            for delay, window in RULES:
                if n == 4 and delay:
                    key = (n, 0.0, window)
                else:
                    key = (n, delay, window)
                if n == 4 and delay == 0.0:
                    continue  # the diagonal delay does not apply: one entry per window
                for st in starts:
                    st = tuple(int(v) for v in st)
                    path, _, reached = read_path(cross, st, target, 1e-9, None, n, free,
                                                 delay, window)
                    o = float(opt[st])
                    e = path_length(path) / o - 1 if reached else math.inf
                    e = 0.0 if e < 1e-9 else e
                    rec = acc.setdefault(key, {}).setdefault(kind, [])
                    rec.append((e, f"{kind}-{side} seed {seed}: {st[0]},{st[1]} to "
                                   f"{target[0]},{target[1]}"))
        say(f"{kind}-{side} seed {seed} target {target}: {waves} waves, "
            f"{time.perf_counter() - t0:.0f} s")
    out = []
    for (n, delay, window), per_kind in acc.items():
        for kind, recs in per_kind.items():
            e = np.array([r[0] for r in recs])
            fin = e[np.isfinite(e)]
            w = int(np.argmax(np.where(np.isfinite(e), e, np.inf)))
            out.append(dict(neighbours=n, diag_delay=delay, tie_window=window, kind=kind,
                            instances=len(e), reached=int(fin.size),
                            optimal=int((e == 0).sum()), mean_excess=float(fin.mean()),
                            worst_excess=float(e.max()) if fin.size == e.size else None,
                            worst=recs[w][1]))
    return {"sides": sides, "seeds": seeds, "targets": n_targets, "starts": n_starts,
            "waves": waves, "ib": ib, "rows": out, "default_ib": default_biases()}


def default_biases():
    """The bias each chip (4, 8 neighbours) takes when none is given, A."""
    from cnnpath.devices.cell import load_params
    from cnnpath.netlist.compile_map import default_ib

    return {str(n): default_ib(None, n) or load_params().ib for n in (4, 8)}


def table(doc):
    rows = doc["rows"]
    n_inst = sum(r["instances"] for r in rows if r["neighbours"] == 4 and
                 r["tie_window"] == 0.0)
    bias = "nominal bias" if doc.get("ib") is None else f"I_B = {doc['ib'] * 1e6:g} uA"
    if doc.get("ib") is None and "default_ib" in doc:  # files since 8 neighbours' own bias
        bias = "default biases, " + " and ".join(
            f"{v * 1e6:g} uA with {n} neighbours" for n, v in doc["default_ib"].items())
    print(f"{doc['waves']} waves (seeds {', '.join(map(str, doc['seeds']))}, sides "
          f"{', '.join(map(str, doc['sides']))}, {bias}), {n_inst} start cells per rule and "
          "chip.\n")
    kinds = [k for k in KINDS if any(r["kind"] == k for r in rows)]
    print("| chip | diagonal delay | tie window | " + " | ".join(kinds) +
          " | all: mean / worst | optimal |")
    print("|---|---|---|" + "---|" * len(kinds) + "---|---|")
    keys = sorted({(r["neighbours"], r["diag_delay"], r["tie_window"]) for r in rows})
    for n, d, w in keys:
        rs = {r["kind"]: r for r in rows if (r["neighbours"], r["diag_delay"],
                                              r["tie_window"]) == (n, d, w)}
        cells = []
        for k in kinds:
            r = rs[k]
            fail = "" if r["reached"] == r["instances"] else \
                f", {r['instances'] - r['reached']} not reached"
            cells.append(f"{r['mean_excess'] * 100:.2f} %{fail}")
        tot = sum(r["instances"] for r in rs.values())
        mean = sum(r["mean_excess"] * r["reached"] for r in rs.values()) / \
            sum(r["reached"] for r in rs.values())
        worst = [r["worst_excess"] for r in rs.values() if r["worst_excess"] is not None]
        opt = sum(r["optimal"] for r in rs.values()) / tot
        print(f"| {n} | {'-' if n == 4 else f'{d * 1e9:g} ns'} | {w * 1e9:g} ns | " +
              " | ".join(cells) + f" | {mean * 100:.2f} % / {max(worst) * 100:.1f} % | "
              f"{opt:.3f} |")


def show(spec, target, start, n, ib=None, corner_bias=None, door_gain=None, diag_delay=None,
         window=None):
    """One wave round an instance, read by the first-seen rule (a) and the tie window (b);
    None: the chip's and the controller's defaults (pinned to reproduce an older chip)."""
    from cnnpath.flows.controller import DIAG_DELAY, default_tie_window
    from cnnpath.flows.solve import path_length, read_path
    from cnnpath.netlist.couplings import bfs_distances

    kind, side, seed = spec.split(",")
    free = kind_map(kind, int(side), int(seed))
    cross = full_wave(free, target, n, ib, corner_bias=corner_bias, door_gain=door_gain) * 1e9
    opt = optima(free, target, n)
    paths = {}
    window_b = default_tie_window(n) if window is None else window
    delay = DIAG_DELAY if diag_delay is None else diag_delay
    for name, window in (("a", 0.0), ("b", window_b)):
        paths[name], _, _ = read_path(cross * 1e-9, start, target, 1e-9, None, n, free,
                                      delay, window)
    cells = paths["a"] + paths["b"]
    h, w = free.shape
    r0, r1 = max(min(c[0] for c in cells) - 2, 0), min(max(c[0] for c in cells) + 3, h)
    c0, c1 = max(min(c[1] for c in cells) - 2, 0), min(max(c[1] for c in cells) + 3, w)
    bias = "" if ib is None else f" at I_B = {ib * 1e6:g} uA"
    print(f"{kind}-{side} seed {seed}, {n} neighbours{bias}, wave from {target[0]},{target[1]}, "
          f"start {start[0]},{start[1]}; optimum {opt[start]:.2f}; first seen (a) "
          f"{path_length(paths['a']):.2f}, window {window_b * 1e9:g} ns (b) "
          f"{path_length(paths['b']):.2f}. Crossing times (ns), ## obstacle:\n")
    bfs = bfs_distances(free, target)
    print("    " + "".join(f"{c:>7d} " for c in range(c0, c1)) +
          ("    BFS steps" if n == 4 else ""))
    for r in range(r0, r1):
        row = []
        for c in range(c0, c1):
            tag = ("*" if (r, c) in paths["a"] and (r, c) in paths["b"] else
                   "a" if (r, c) in paths["a"] else "b" if (r, c) in paths["b"] else " ")
            row.append("     ## " if not free[r, c] else
                       f"{cross[r, c]:7.1f}{tag}" if np.isfinite(cross[r, c]) else f"      -{tag}")
        extra = "   " + " ".join(f"{bfs[r, c]:2d}" if bfs[r, c] >= 0 else " #"
                                 for c in range(c0, c1)) if n == 4 else ""
        print(f"{r:4d}" + "".join(row) + extra)


BOUND = math.sqrt(4 - 2 * math.sqrt(2)) - 1  # octile / Euclidean at 22.5 degrees, less 1


def over_runs(files):
    """(file, run, rows): each 8-neighbour run of `path_bench.py --dump` files with its
    reached instances longer than the optimum by more than ``BOUND``, longest first."""
    for f in files:
        for run in json.loads(Path(f).read_text())["runs"]:
            if run["neighbours"] == 8:
                yield f, run, sorted((r for r in run["rows"] if r["reached"] and
                                      r["excess"] > BOUND), key=lambda r: -r["excess"])


def bench_instance(row, seed):
    """(free, start, target) of one row of a `path_bench.py --dump` file whose maps were made
    with ``--make --seed SEED``."""
    kind, side, j = row["map"].removesuffix(".map").split("-")
    free = kind_map(kind, int(side), seed + KINDS.index(kind) + len(KINDS) * int(j))
    return free, (row["start_row"], row["start_col"]), (row["target_row"], row["target_col"])


def over_bound(files, seed, windows):
    """The 8-neighbour instances of `path_bench.py --dump` files (maps of ``--make --seed
    SEED``) longer than the optimum by more than ``BOUND``, each read again from one full
    wave of the default chip under each tie window of ``windows`` (s), with the run's
    diagonal delay."""
    from cnnpath.flows.controller import DIAG_DELAY
    from cnnpath.flows.solve import path_length, read_path

    for f, run, rows in over_runs(files):
        opts = run.get("options") or {}
        delay = opts.get("timing", {}).get("diag_delay", DIAG_DELAY)
        print(f"\n{f}, window {run['tie_window']}: {len(rows)} of {len(run['rows'])} "
              f"instances over {BOUND * 100:.2f} % (excess with windows "
              f"{', '.join(f'{w * 1e9:g}' for w in windows)} ns):\n")
        for r in rows:
            free, start, target = bench_instance(r, seed)
            cross = full_wave(free, target, 8)
            got = []
            for w in windows:
                path, _, ok = read_path(cross, start, target, 1e-9, None, 8, free,
                                        delay, w)
                got.append(f"{max(path_length(path) / r['optimal'] - 1, 0) * 100:.2f}"
                           if ok else "not reached")
            print(f"* {r['map']} #{r['index']}: {start[0]},{start[1]} to "
                  f"{target[0]},{target[1]}: {r['excess'] * 100:.2f} %; "
                  f"{' / '.join(got)} %")


OPERATING = ({"ib": 21e-6}, {"ib": 22e-6}, {"ib": 23e-6}, {"ib": 21e-6, "diag_ron": 200e3},
             {"ib": 21e-6, "diag_ron": 400e3})


def operating(spec, target, start, n, door_gain=None, diag_delay=None, window=None):
    """One instance solved at each of ``OPERATING``'s points; None: the defaults."""
    from cnnpath.flows.controller import DIAG_DELAY, Timing
    from cnnpath.flows.solve import solve
    from cnnpath.netlist.maps import from_free

    kind, side, seed = spec.split(",")
    m = from_free(kind_map(kind, int(side), int(seed)), f"{kind}-{side}")
    print(f"{kind}-{side} seed {seed}, {n} neighbours, {start[0]},{start[1]} to "
          f"{target[0]},{target[1]}, one-wave mode:\n")
    timing = Timing(diag_delay=DIAG_DELAY if diag_delay is None else diag_delay,
                    tie_window=window)
    print("| I_B | diagonal R_on | reached | length | optimum | chip time (us) |")
    print("|---|---|---|---|---|---|")
    for kw in OPERATING:
        r = solve(m, start, [target], mode="one-wave", neighbours=n, door_gain=door_gain,
                  timing=timing, **kw)
        opt = r.optimum_8 if n == 8 else r.bfs_optimum
        print(f"| {kw['ib'] * 1e6:g} uA | {kw.get('diag_ron', 100e3) / 1e3:g} kOhm"
              f" | {'yes' if r.reached else 'no'} | "
              f"{f'{r.length:.2f}' if r.reached else '-'} | {opt:.2f} | "
              f"{r.hardware_time['total'] * 1e6:.3f} |")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kinds", default=",".join(KINDS))
    ap.add_argument("--sides", default="16,24,32,48")
    ap.add_argument("--seeds", default="1,2")
    ap.add_argument("--targets", type=int, default=2, help="waves per map and chip")
    ap.add_argument("--starts", type=int, default=20, help="start cells per wave")
    ap.add_argument("--ib", type=float, default=None, help="cell bias (A; default nominal)")
    ap.add_argument("--json", metavar="FILE", help="write the results here")
    ap.add_argument("--table-from", metavar="FILE", help="print the table of a results file")
    ap.add_argument("--show", metavar="KIND,SIDE,SEED", help="print one wave around an instance")
    ap.add_argument("--operating", metavar="KIND,SIDE,SEED", help="one instance at a few "
                    "operating points")
    ap.add_argument("--target", default="0,0")
    ap.add_argument("--start", default="0,0")
    ap.add_argument("--chip", type=int, default=4, help="neighbours for --show")
    ap.add_argument("--corner-bias", type=float, default=None, help="--show's corner bias "
                    "per notch (default: the compiler's; 0: the chip without it)")
    ap.add_argument("--door-gain", type=float, default=None, help="--show's and "
                    "--operating's door gain (default: the compiler's; 1: no door gain)")
    ap.add_argument("--diag-delay", type=parse_value, default=None, help="--show's and "
                    "--operating's diagonal delay (s; default: the controller's)")
    ap.add_argument("--window", type=parse_value, default=None, help="--show's tie window "
                    "of rule b, --operating's (s; default: the controller's)")
    ap.add_argument("--over", metavar="FILE,...", help="8-neighbour instances of these "
                    "path_bench.py --dump files over the 8.24 %% bound, read again")
    ap.add_argument("--seed", type=int, default=7401, help="--make seed of --over's maps")
    ap.add_argument("--windows", default="0,3n,6n", help="tie windows for --over (s)")
    a = ap.parse_args()
    if a.over:
        over_bound(a.over.split(","), a.seed, [parse_value(w) for w in a.windows.split(",")])
        return
    if a.operating:
        operating(a.operating, tuple(int(v) for v in a.target.split(",")),
                  tuple(int(v) for v in a.start.split(",")), a.chip, a.door_gain,
                  a.diag_delay, a.window)
        return
    if a.show:
        show(a.show, tuple(int(v) for v in a.target.split(",")),
             tuple(int(v) for v in a.start.split(",")), a.chip, a.ib, a.corner_bias,
             a.door_gain, a.diag_delay, a.window)
        return
    if a.table_from:
        table(json.loads(Path(a.table_from).read_text()))
        return
    doc = study(a.kinds.split(","), [int(s) for s in a.sides.split(",")],
                [int(s) for s in a.seeds.split(",")], a.targets, a.starts,
                say=lambda m: print(m, file=sys.stderr, flush=True), ib=a.ib)
    doc["command"] = "python3 benchmarks/path_rules.py " + " ".join(sys.argv[1:])
    text = json.dumps(doc, indent=1) + "\n"
    if a.json:
        tmp = Path(a.json + ".tmp")
        tmp.write_text(text)
        tmp.replace(a.json)
    table(doc)


if __name__ == "__main__":
    main()
