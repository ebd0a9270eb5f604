"""Weighted terrain: the chip's path cost against networkx Dijkstra on random hilly cost maps.

    python3 benchmarks/terrain.py [--maps 30] [--size 40] [--density 0.1] [--hills 5]
                                  [--seed 1] [--workers 2] [--neighbours 4|8] [--png FILE]
                                  [--no-bands]
    python3 benchmarks/terrain.py --fronts
    python3 benchmarks/terrain.py --relation

Map k: the obstacles of benchmarks/path_excess.py's map k (random rectangles to DENSITY of
the area, start and target in the largest region at least SIZE BFS steps apart), and a cost
map of HILLS Gaussian bumps (random centres, widths SIZE/10 .. SIZE/4, heights 0.3 .. 1)
scaled to [0, 1] (seeded per map). One wave per map (one-wave mode) with ``cost``; the path
cost is the sum of the steps' travel-time factors 1 + (c_p + c_q)/2 times their lengths
(netlist/terrain.py), compared with the least cost networkx's Dijkstra finds on the same
weights and neighbours (8: diagonals without corner cutting). Beside the chip: the chip
without the cost map (a second wave), and with 4 neighbours the walk that descends a
Euclidean weighted geodesic distance (path_excess.py's 16-neighbour stencil, each segment
weighted by its end cells' mean factor 1 + c) to the free 4-neighbour of least distance, as
the winner rule descends arrival times. ``--png`` draws the map with the largest excess.
First, two hand-made band cases (``bands``) show where the edge-cost model holds and where it
does not. ``--fronts`` measures the travel-time factor of 2-D fronts (``fronts``: a point
source on a free map under uniform costs, with 4 and 8 neighbours and at three biases);
``--relation`` shows, from the 1-D chain's t_p(G) relation, why a coupling law cannot give
axial and diagonal fronts the same factor.
"""

import time

import networkx as nx
import numpy as np
from path_excess import (descent, euclidean_distances, finish_map, map_options, random_map,
                         run_maps)

from cnnpath.netlist.maps import from_free
from cnnpath.netlist.terrain import path_cost


def hills(k, size, n, seed):
    """A cost map of ``n`` Gaussian bumps scaled to [0, 1]."""
    rng = np.random.default_rng([seed, k, 1])
    r, c = np.mgrid[0:size, 0:size]
    z = np.zeros((size, size))
    for _ in range(n):
        r0, c0 = rng.uniform(0, size, 2)
        s = rng.uniform(size / 10, size / 4)
        z += rng.uniform(0.3, 1.0) * np.exp(-((r - r0) ** 2 + (c - c0) ** 2) / (2 * s * s))
    return (z - z.min()) / (z.max() - z.min())


def graph(free, cost, neighbours=4):
    """The free 4-neighbour graph (8: with the diagonals whose 2x2 block is free) with weight
    (1 + mean cost) x length on every edge."""
    g = nx.grid_2d_graph(*free.shape)
    if neighbours == 8:
        h, w = free.shape
        g.add_edges_from(((r, c), (r + 1, c + dc)) for r in range(h - 1) for c in range(w)
                         for dc in (-1, 1) if 0 <= c + dc < w
                         and free[r, c] and free[r + 1, c + dc] and free[r + 1, c] and
                         free[r, c + dc])
    g.remove_nodes_from([tuple(int(v) for v in p) for p in np.argwhere(~free)])
    for a, b in g.edges:
        g.edges[a, b]["w"] = np.hypot(a[0] - b[0], a[1] - b[1]) * (1.0 + 0.5 * (cost[a] +
                                                                              cost[b]))
    return g


def one_map(k, size, density, n_hills, seed, neighbours=4):
    """Solve map k with its cost map, and without it; its row and (free, cost, chip path,
    Dijkstra path, Euclidean descent or None)."""
    from cnnpath.flows.solve import solve_one_wave

    free, start, target = random_map(k, size, density, seed)
    cost = hills(k, size, n_hills, seed)
    m = from_free(free, f"terrain-{k}")
    t0 = time.perf_counter()
    (res,) = solve_one_wave(m, [start], target, cost=cost, neighbours=neighbours)
    wall = time.perf_counter() - t0
    (nominal,) = solve_one_wave(m, [start], target, neighbours=neighbours)
    g = graph(free, cost, neighbours)
    best = nx.dijkstra_path(g, start, target, weight="w")
    opt = path_cost(cost, best)
    walk = None
    if neighbours == 4:
        field = np.where(free, euclidean_distances(free, target, 1.0 + cost), np.inf)
        walk = descent(field, start, target, 4 * size * size)
    row = dict(map=k, start=start, target=target, reached=res.reached, steps=res.steps,
               cost=res.extra["cost"], optimum=opt, optimum_steps=len(best) - 1,
               project_optimum=res.extra["cost_optimum"], wall=wall,
               nominal=path_cost(cost, nominal.path) if nominal.reached else None,
               euclid=path_cost(cost, walk) if walk else None,
               same_as_euclid=walk is not None and res.path == walk)
    row["excess"] = 100.0 * (row["cost"] / opt - 1) if res.reached else None
    return row, (free, cost, res.path, best, walk)


def relation_table():
    """From the shipped t_p(G) relation of the 1-D chain: the coupling G a chain law sets for
    each travel-time factor (the axial plane front's factor by construction) and the factor
    the same G gives a diagonal plane front, the chain of coupling 2 G."""
    import json

    from cnnpath.netlist.couplings import R_ON
    from cnnpath.netlist.terrain import TABLE, Relation

    doc = json.loads(TABLE.read_text())
    factors = (1.5, 2.0)
    g0 = 1.0 / R_ON
    print(f"From {TABLE.relative_to(TABLE.parents[1])}; G0 = 1/R_on = {g0 * 1e6:g} uS. For each "
          "asked factor f: the G with t_p(G) = f t_p(G0) (the axial front's factor is f), as "
          "G / G0 (G / G_min), and the diagonal front's factor t_p(2 G) / t_p(2 G0).")
    print()
    print("| I_B (uA) | t_p(G0) (ns) | G_min / G0 | " +
          " | ".join(f"G for factor {f:g} | diagonal factor" for f in factors) +
          f" | best single G for {factors[-1]:g}: axial, diagonal factor |")
    print("|---" * (2 * len(factors) + 4) + "|")
    for t in doc["tables"]:
        r = Relation(t["ib"], np.array(t["g"]), np.array(t["tp"]), t["g_min"])
        tp0 = r.tp_at(g0)
        cells = []
        for f in factors:
            g = r.g_for(tp0 * f)
            ok = tp0 * f <= r.tp[0]  # inside the table, above 1.01 G_min
            cells += ([f"{g / g0:.3f} ({g / r.g_min:.2f})",
                       f"{r.tp_at(2 * g) / r.tp_at(2 * g0):.3f}"] if ok else ["pinned", "-"])
        # the G (inside the table) whose worse relative miss of the two fronts is least
        f = factors[-1]
        gs = np.geomspace(r.g[0], g0, 2000)
        both = np.array([r.tp_at(gs) / tp0, r.tp_at(2 * gs) / r.tp_at(2 * g0)])
        k = int(np.argmin(np.abs(both / f - 1).max(axis=0)))
        cells.append(f"{both[0, k]:.3f}, {both[1, k]:.3f}")
        print(f"| {t['ib'] * 1e6:g} | {tp0 * 1e9:.2f} | {r.g_min / g0:.3f} | " +
              " | ".join(cells) + " |")


def bands(neighbours=4):
    """The two band cases of docs/terrain.md: a 9 x 21 map, start 5,0, target 5,20, cost 1
    in rows 3.. of columns 2..18, a free lane in rows 0-1; row 2 of those columns an obstacle
    wall (``wall``) or free at cost 0 (``beside``). One line each."""
    from cnnpath.flows.solve import solve_one_wave

    print(f"{neighbours} neighbours. Last column: the front's time per cell along row 5 "
          "inside the band, over the same map's without the cost map (asked: 2).")
    print()
    print("| band case | chip path | cost chip | Dijkstra | straight path | band front's time "
          "per cell / without the cost map |")
    print("|---|---|---|---|---|---|")
    for name in ("wall", "beside"):
        free = np.ones((9, 21), dtype=bool)
        free[2, 2:19] = name == "beside"
        cost = np.zeros(free.shape)
        cost[3:, 2:19] = 1.0
        m = from_free(free, name)
        res, plain = (solve_one_wave(m, [(5, 0)], (5, 20), cost=c, neighbours=neighbours)[0]
                      for c in (cost, None))
        straight = [(5, c) for c in range(21)]
        rows = sorted({r for r, _ in res.path})
        per_cell = np.mean(np.diff(res.crossings[5, 8:17])) / np.mean(
            np.diff(plain.crossings[5, 8:17]))
        print(f"| {name} | {res.steps} steps, rows {rows[0]}..{rows[-1]}, "
              f"{sum(int(cost[p] > 0) for p in res.path)} costly cells | "
              f"{res.extra['cost']:.1f} | {res.extra['cost_optimum']:.1f} | "
              f"{path_cost(cost, straight):.1f} | {per_cell:.2f} |")
    print()


FRONT_COSTS = (0.0, 0.25, 0.5, 1.0)


def fronts(n=41, d=15):
    """Travel-time factor of 2-D fronts: a wave from the centre of a free n x n map under a
    uniform cost; its arrival d cells out along the four axes and (d/sqrt 2 rounded) cells
    out along both axes on the four diagonals, after the centre's crossing, against cost 0.
    With 4 and 8 neighbours at 21 uA, and with 4 at 19 and 23 uA. One line each."""
    from cnnpath.flows.solve import solve_one_wave

    m, c0, e = from_free(np.ones((n, n), dtype=bool), "open"), n // 2, round(d / np.sqrt(2))
    print(f"Free {n} x {n} map, wave from the centre; arrival {d} cells out along an axis and "
          f"at ({e}, {e}) from it ({e * np.sqrt(2):.1f} cells) along a diagonal, after the "
          "centre's own crossing, mean of the four directions.")
    print()
    print("| neighbours | I_B (uA) | uniform cost | axis arrival (ns) | diagonal arrival (ns) "
          "| axis factor | diagonal factor | asked factor |")
    print("|---|---|---|---|---|---|---|---|")
    for nb, ib, costs in ((4, 21e-6, FRONT_COSTS), (8, 21e-6, FRONT_COSTS),
                          (4, 19e-6, (0.0, 1.0)), (4, 23e-6, (0.0, 1.0))):
        base = None
        for c in costs:
            (res,) = solve_one_wave(m, [(0, 0)], (c0, c0), cost=np.full((n, n), c),
                                    neighbours=nb, ib=ib)
            x = res.crossings
            axis = np.mean([x[c0 + a, c0 + b] for a, b in ((0, d), (0, -d), (d, 0), (-d, 0))])
            diag = np.mean([x[c0 + a * e, c0 + b * e] for a in (1, -1) for b in (1, -1)])
            t = np.array([axis, diag]) - x[c0, c0]
            base = t if base is None else base
            f = t / base
            print(f"| {nb} | {ib * 1e6:g} | {c:g} | {t[0] * 1e9:.1f} | {t[1] * 1e9:.1f} | "
                  f"{f[0]:.3f} | {f[1]:.3f} | {1 + c:g} |")
    print()
    strip_steps()


def strip_steps(n=40, first=15, last=35):
    """The factor of cost 1 on a straight 1 x n strip (the front's time from cell ``first``
    to ``last``) at the default TSTEP and at a quarter of it, against the 1-D chain's t_p by
    the reference integrator: the engine's step, not the circuit, makes it differ from 2."""
    from cnnpath.devices.cell import load_params
    from cnnpath.devices.chain import reference_tp
    from cnnpath.mna import Simulator
    from cnnpath.netlist.compile_map import TSTEP, compile_map

    params = load_params()
    m = from_free(np.ones((1, n), dtype=bool), "strip")
    print(f"Straight 1 x {n} strip, wave from cell 0, time per cell from cell {first} to "
          f"{last}:")
    print()
    print("| I_B (uA) | TSTEP (ns) | ns per cell at cost 0 | reference chain t_p (ns) | "
          "factor of cost 1 |")
    print("|---|---|---|---|---|")
    for ib in (21e-6, 23e-6):
        ref = float(reference_tp([params], [ib])[0, 0])
        for tstep in (TSTEP, TSTEP / 4):
            per = []
            for c in (0.0, 1.0):
                ck = compile_map(m, (0, 0), cost=np.full((1, n), c), ib=ib, tstep=tstep)
                sim = Simulator(ck)
                x = sim.tran(ck.tran.tstep, ck.tran.tstop, crossing_level=params.vw,
                             record=False).crossings
                per.append((x[sim.node_index(f"n0_{last}")] -
                            x[sim.node_index(f"n0_{first}")]) / (last - first))
            print(f"| {ib * 1e6:g} | {tstep * 1e9:g} | {per[0] * 1e9:.2f} | {ref * 1e9:.2f} | "
                  f"{per[1] / per[0]:.3f} |")
    print()


def excess(rows, key):
    """Per cent above the optimum of ``key``'s cost, over the rows where it exists."""
    return np.array([100.0 * (r[key] / r["optimum"] - 1) for r in rows if r[key] is not None])


def report(rows, args, wall):
    ok = [r for r in rows if r["reached"]]
    cols = {"chip": excess(ok, "cost"), "chip without the cost map": excess(ok, "nominal")}
    if args.neighbours == 4:
        cols["Euclidean weighted descent"] = excess(ok, "euclid")
    agree = max(abs(r["project_optimum"] / r["optimum"] - 1) for r in rows)
    print(f"{len(rows)} random {args.size} x {args.size} cost maps ({args.hills} hills, "
          f"{args.density:.0%} obstacles, seed {args.seed}), start and target at least "
          f"{args.size} BFS steps apart, {args.neighbours} neighbours: {len(ok)} reached; "
          f"{wall:.0f} s wall on {args.workers} workers (median solve "
          f"{np.median([r['wall'] for r in rows]):.1f} s). The project's optimum (scipy) and "
          f"networkx's differ by at most {agree:.1e}.")
    print()
    print(f"| path cost above the {args.neighbours}-neighbour Dijkstra optimum | " +
          " | ".join(cols) + " |")
    print("|---" * (len(cols) + 1) + "|")
    for name, f in (("mean", np.mean), ("median", np.median), ("max", np.max)):
        print(f"| {name} | " + " | ".join(f"{f(v):.2f} %" for v in cols.values()) + " |")
    for lim in (1, 5, 10):
        print(f"| share within {lim} % | " +
              " | ".join(f"{np.mean(v <= lim):.0%}" for v in cols.values()) + " |")
    if args.neighbours == 4:
        same = sum(r["same_as_euclid"] for r in ok)
        print()
        print(f"The chip's path is the Euclidean weighted descent's, cell for cell, on {same} "
              f"of {len(ok)} maps.")
    print()
    euclid = " | Euclidean descent" if args.neighbours == 4 else ""
    print("| map | steps (chip / Dijkstra) | cost chip | cost optimum | excess | without the "
          f"cost map{euclid} |")
    print("|---" * (6 + bool(euclid)) + "|")
    for r in rows:
        e = "not reached" if r["excess"] is None else f"{r['excess']:+.2f} %"
        fmt = lambda v: "-" if v is None else f"{v:.2f}"  # noqa: E731
        print(f"| {r['map']} | {r['steps']} / {r['optimum_steps']} | {fmt(r['cost'])} | "
              f"{r['optimum']:.2f} | {e} | {fmt(r['nominal'])}" +
              (f" | {fmt(r['euclid'])}" if euclid else "") + " |")


def figure(worst, png):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    row, (free, cost, path, best, walk) = worst
    fig, ax = plt.subplots(figsize=(5.6, 4.8))
    im = ax.imshow(np.ma.masked_where(~free, cost), cmap="YlOrBr", vmin=0, vmax=1,
                   interpolation="nearest")
    ax.imshow(np.ma.masked_where(free, np.ones(free.shape)), cmap="Greys", vmin=0, vmax=1.3,
              interpolation="nearest")
    fig.colorbar(im, ax=ax, label="cost (0 free .. 1 costliest)", shrink=0.85)
    b, p = np.asarray(best), np.asarray(path)
    ax.plot(b[:, 1], b[:, 0], "-", color="tab:blue", lw=3.2, alpha=0.6,
            label=f"Dijkstra, cost {row['optimum']:.2f}")
    if walk:
        e = np.asarray(walk)
        ax.plot(e[:, 1], e[:, 0], ":", color="k", lw=1.4,
                label=f"Euclidean descent, cost {row['euclid']:.2f}")
    ax.plot(p[:, 1], p[:, 0], "-", color="tab:red", lw=1.5,
            label=f"chip, cost {row['cost']:.2f} ({row['excess']:+.1f} %)")
    finish_map(fig, ax, row, f"terrain map {row['map']} (the largest excess of the run)", png)


def main():
    ap = map_options(__doc__, 30, 0.1)
    ap.add_argument("--hills", type=int, default=5, help="Gaussian bumps per cost map")
    ap.add_argument("--neighbours", type=int, choices=(4, 8), default=4)
    ap.add_argument("--png", help="draw the map with the largest excess here")
    ap.add_argument("--no-bands", action="store_true", help="skip the band cases")
    ap.add_argument("--fronts", action="store_true",
                    help="only measure the travel-time factor of 2-D fronts")
    ap.add_argument("--relation", action="store_true",
                    help="only print what a coupling law set on the 1-D chain would do")
    args = ap.parse_args()
    if args.relation:
        relation_table()
        return
    if args.fronts:
        fronts()
        return
    if not args.no_bands:
        bands(args.neighbours)
    t0 = time.perf_counter()
    rows, worst = run_maps(one_map, args.maps, args.workers, args.size, args.density,
                           args.hills, args.seed, args.neighbours)
    report(rows, args, time.perf_counter() - t0)
    if args.png and worst is not None:
        figure(worst, args.png)


if __name__ == "__main__":
    main()
