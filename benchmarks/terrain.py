"""Weighted terrain: the chip's path cost against networkx Dijkstra on random hilly cost maps.

    python3 benchmarks/terrain.py [--maps 30] [--size 40] [--density 0.1] [--hills 5]
                                  [--seed 1] [--workers 2] [--png FILE] [--no-bands]
    python3 benchmarks/terrain.py --relation

Map k: the obstacles of benchmarks/path_excess.py's map k (random rectangles to DENSITY of
the area, start and target in the largest region at least SIZE BFS steps apart), and a cost
map of HILLS Gaussian bumps (random centres, widths SIZE/10 .. SIZE/4, heights 0.3 .. 1)
scaled to [0, 1] (seeded per map). One wave per map (one-wave mode) with ``cost``; the path
cost is the sum of the steps' travel-time factors 1 + (c_p + c_q)/2 (netlist/terrain.py),
compared with the least cost networkx's Dijkstra finds on the same weights. Beside the chip:
the chip without the cost map (a second wave), and the walk that descends a Euclidean
weighted geodesic distance (path_excess.py's 16-neighbour stencil, each segment weighted by
its end cells' mean factor 1 + c) to the free 4-neighbour of least distance, as the winner
rule descends arrival times. ``--png`` draws the map with the largest excess. First, two
hand-made band cases (``bands``) show where the edge-cost model holds and where it does not,
and a point source under uniform costs (``anisotropy``) how much axial and diagonal fronts
slow down.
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


def graph(free, cost):
    """The free 4-neighbour graph with weight 1 + mean cost on every edge."""
    g = nx.grid_2d_graph(*free.shape)
    g.remove_nodes_from([tuple(int(v) for v in p) for p in np.argwhere(~free)])
    for a, b in g.edges:
        g.edges[a, b]["w"] = 1.0 + 0.5 * (cost[a] + cost[b])
    return g


def one_map(k, size, density, n_hills, seed):
    """Solve map k with its cost map, and without it; its row and (free, cost, chip path,
    Dijkstra path, Euclidean descent)."""
    from cnnpath.flows.solve import solve_one_wave

    free, start, target = random_map(k, size, density, seed)
    cost = hills(k, size, n_hills, seed)
    m = from_free(free, f"terrain-{k}")
    t0 = time.perf_counter()
    (res,) = solve_one_wave(m, [start], target, cost=cost)
    wall = time.perf_counter() - t0
    (nominal,) = solve_one_wave(m, [start], target)
    g = graph(free, cost)
    best = nx.dijkstra_path(g, start, target, weight="w")
    opt = path_cost(cost, best)
    field = np.where(free, euclidean_distances(free, target, 1.0 + cost), np.inf)
    walk = descent(field, start, target, 4 * size * size)
    row = dict(map=k, start=start, target=target, reached=res.reached, steps=res.steps,
               cost=res.extra["cost"], optimum=opt, optimum_steps=len(best) - 1,
               project_optimum=res.extra["cost_optimum"], wall=wall,
               nominal=path_cost(cost, nominal.path) if nominal.reached else None,
               euclid=path_cost(cost, walk) if walk else None, same_as_euclid=res.path == walk)
    row["excess"] = 100.0 * (row["cost"] / opt - 1) if res.reached else None
    return row, (free, cost, res.path, best, walk)


def relation_table():
    """The shipped t_p(G) relation at each bias: the coupling each travel-time factor needs,
    over G_min, and the largest factor the pinning margin allows."""
    import json

    from cnnpath.netlist.couplings import R_ON
    from cnnpath.netlist.terrain import PIN_MARGIN, TABLE, Relation

    doc = json.loads(TABLE.read_text())
    factors = (1.25, 1.5, 2.0, 2.5)
    print(f"From {TABLE.relative_to(TABLE.parents[1])}; G0 = 1/R_on = {1e6 / R_ON:g} uS. Each "
          f"cell: G / G0 (G / G_min) for that travel-time factor.")
    print()
    print("| I_B (uA) | t_p(G0) (ns) | G_min / G0 | " +
          " | ".join(f"factor {f:g}" for f in factors) +
          f" | largest factor above {1 + PIN_MARGIN:g} G_min | largest alpha |")
    print("|---" * (len(factors) + 5) + "|")
    for t in doc["tables"]:
        r = Relation(t["ib"], np.array(t["g"]), np.array(t["tp"]), t["g_min"])
        g0 = 1.0 / R_ON
        tp0 = r.tp_at(g0)
        cells = [f"{r.g_for(tp0 * f) / g0:.3f} ({r.g_for(tp0 * f) / r.g_min:.2f})"
                 for f in factors]
        top = r.tp_at((1 + PIN_MARGIN) * r.g_min) / tp0
        print(f"| {t['ib'] * 1e6:g} | {tp0 * 1e9:.2f} | {r.g_min / g0:.3f} | " +
              " | ".join(cells) + f" | {top:.2f} | {top - 1:.2f} |")


def bands():
    """The two band cases of docs/terrain.md: a 9 x 21 map, start 5,0, target 5,20, cost 1
    in rows 3.. of columns 2..18, a free lane in rows 0-1; row 2 of those columns an obstacle
    wall (``wall``) or free at cost 0 (``beside``). One line each."""
    from cnnpath.flows.solve import solve_one_wave

    print("| band case | chip path | cost chip | Dijkstra | straight path | t_p per cell in "
          "the band (row 5) |")
    print("|---|---|---|---|---|---|")
    for name in ("wall", "beside"):
        free = np.ones((9, 21), dtype=bool)
        free[2, 2:19] = name == "beside"
        cost = np.zeros(free.shape)
        cost[3:, 2:19] = 1.0
        (res,) = solve_one_wave(from_free(free, name), [(5, 0)], (5, 20), cost=cost)
        straight = [(5, c) for c in range(21)]
        rows = sorted({r for r, _ in res.path})
        per_cell = -np.mean(np.diff(res.crossings[5, 8:17])) / res.tp
        print(f"| {name} | {res.steps} steps, rows {rows[0]}..{rows[-1]}, "
              f"{sum(int(cost[p] > 0) for p in res.path)} costly cells | "
              f"{res.extra['cost']:.1f} | {res.extra['cost_optimum']:.1f} | "
              f"{path_cost(cost, straight):.1f} | {per_cell:.2f} t_p |")
    print()


def anisotropy(n=41):
    """Time per unit of distance along an axis and along the diagonal from a point source at
    the centre of an open n x n map under a uniform cost, against cost 0. One line each."""
    from cnnpath.flows.solve import solve_one_wave

    m, c0 = from_free(np.ones((n, n), dtype=bool), "open"), n // 2
    print("| uniform cost | axis (ns per cell) | diagonal (ns per cell of length) | axis factor "
          "| diagonal factor | asked factor |")
    print("|---|---|---|---|---|---|")
    base = None
    for c in (0.0, 0.5, 1.0):
        (res,) = solve_one_wave(m, [(0, 0)], (c0, c0), cost=np.full((n, n), c))
        x = res.crossings
        axis = (x[c0, c0 + 18] - x[c0, c0 + 8]) / 10
        diag = (x[c0 + 13, c0 + 13] - x[c0 + 6, c0 + 6]) / (7 * np.sqrt(2))
        base = base or (axis, diag)
        print(f"| {c:g} | {axis * 1e9:.2f} | {diag * 1e9:.2f} | {axis / base[0]:.3f} | "
              f"{diag / base[1]:.3f} | {1 + c:g} |")
    print()


def excess(rows, key):
    """Per cent above the optimum of ``key``'s cost, over the rows where it exists."""
    return np.array([100.0 * (r[key] / r["optimum"] - 1) for r in rows if r[key] is not None])


def report(rows, args, wall):
    ok = [r for r in rows if r["reached"]]
    cols = {"chip": excess(ok, "cost"), "chip without the cost map": excess(ok, "nominal"),
            "Euclidean weighted descent": excess(ok, "euclid")}
    agree = max(abs(r["project_optimum"] / r["optimum"] - 1) for r in rows)
    print(f"{len(rows)} random {args.size} x {args.size} cost maps ({args.hills} hills, "
          f"{args.density:.0%} obstacles, seed {args.seed}), start and target at least "
          f"{args.size} BFS steps apart: {len(ok)} reached; {wall:.0f} s wall on "
          f"{args.workers} workers (median solve {np.median([r['wall'] for r in rows]):.1f} s). "
          f"The project's optimum (scipy) and networkx's differ by at most {agree:.1e}.")
    print()
    print("| path cost above the 4-neighbour Dijkstra optimum | " + " | ".join(cols) + " |")
    print("|---" * (len(cols) + 1) + "|")
    for name, f in (("mean", np.mean), ("median", np.median), ("max", np.max)):
        print(f"| {name} | " + " | ".join(f"{f(v):.2f} %" for v in cols.values()) + " |")
    for lim in (1, 5, 10):
        print(f"| share within {lim} % | " +
              " | ".join(f"{np.mean(v <= lim):.0%}" for v in cols.values()) + " |")
    same = sum(r["same_as_euclid"] for r in ok)
    print()
    print(f"The chip's path is the Euclidean weighted descent's, cell for cell, on {same} of "
          f"{len(ok)} maps.")
    print()
    print("| map | steps (chip / Dijkstra) | cost chip | cost optimum | excess | without the "
          "cost map | Euclidean descent |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        e = "not reached" if r["excess"] is None else f"{r['excess']:+.2f} %"
        fmt = lambda v: "-" if v is None else f"{v:.2f}"  # noqa: E731
        print(f"| {r['map']} | {r['steps']} / {r['optimum_steps']} | {fmt(r['cost'])} | "
              f"{r['optimum']:.2f} | {e} | {fmt(r['nominal'])} | {fmt(r['euclid'])} |")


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
    ap.add_argument("--png", help="draw the map with the largest excess here")
    ap.add_argument("--no-bands", action="store_true",
                    help="skip the band cases and the anisotropy measurement")
    ap.add_argument("--relation", action="store_true",
                    help="only print the shipped t_p(G) relation per bias")
    args = ap.parse_args()
    if args.relation:
        relation_table()
        return
    if not args.no_bands:
        bands()
        anisotropy()
    t0 = time.perf_counter()
    rows, worst = run_maps(one_map, args.maps, args.workers, args.size, args.density,
                           args.hills, args.seed)
    report(rows, args, time.perf_counter() - t0)
    if args.png and worst is not None:
        figure(worst, args.png)


if __name__ == "__main__":
    main()
