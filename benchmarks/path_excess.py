"""Path excess on random maps: how often the chip's path is longer than the 4-neighbour optimum, and why.

    python3 benchmarks/path_excess.py [--maps 200] [--size 40] [--density 0.12] [--seed 1]
                                      [--workers 2] [--png FILE]

Each map is SIZE x SIZE free space with random rectangular obstacles (sides 1 to SIZE/6)
added until DENSITY of the area is blocked; target and start are random cells of its largest
4-connected region at least SIZE BFS steps apart (seeded per map: map k is the same whatever
the other options). One nominal-chip wave per map (one-wave mode, the path hardware mode
takes). Printed: the distribution of excess = steps - BFS optimum, and the test of an
explanation: the wave front is nearly isotropic, so its arrival time follows the Euclidean
geodesic distance around obstacles rather than the 4-neighbour distance, and the winner rule
descends it. The Euclidean geodesic distance is computed independently (Dijkstra over a
16-neighbour stencil, no corner cutting) and descended the same way (to the free 4-neighbour
of least distance); the table says how often that descent has the chip's length.
``--png`` draws the excess histogram and the map with the largest excess.
"""

import argparse
import concurrent.futures as cf
import math
import multiprocessing
import time
from collections import Counter
from pathlib import Path

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from cnnpath.netlist.couplings import bfs_distances, free_regions
from cnnpath.netlist.maps import from_free

# (dr, dc, cells the segment crosses besides its ends): the 16-neighbour stencil's half
STENCIL = ((0, 1, ()), (1, 0, ()), (1, 1, ((0, 1), (1, 0))), (1, -1, ((0, -1), (1, 0))),
           (1, 2, ((0, 1), (1, 1))), (1, -2, ((0, -1), (1, -1))),
           (2, 1, ((1, 0), (1, 1))), (2, -1, ((1, 0), (1, -1))))


def random_map(k, size, density, seed):
    """(free, start, target) of map k."""
    rng = np.random.default_rng([seed, k])
    while True:
        free = np.ones((size, size), dtype=bool)
        while 1 - free.mean() < density:
            h, w = rng.integers(1, max(2, size // 6) + 1, size=2)
            r, c = rng.integers(0, size - h + 1), rng.integers(0, size - w + 1)
            free[r:r + h, c:c + w] = False
        _, lab = free_regions(free)
        cells = np.argwhere(lab == np.bincount(lab[lab >= 0]).argmax())
        target = tuple(int(v) for v in cells[rng.integers(len(cells))])
        far = np.argwhere(bfs_distances(free, target) >= size)
        if len(far):
            return free, tuple(int(v) for v in far[rng.integers(len(far))]), target


def euclidean_distances(free, source, factor=None):
    """Geodesic distance from ``source`` over free cells on a 16-neighbour stencil (a step's
    straight segment may cross free cells only); inf where unreachable. ``factor`` (per cell,
    optional) weights a segment by the mean of its two end cells' factors."""
    h, w = free.shape
    idx = np.arange(h * w).reshape(h, w)
    rows, cols, vals = [], [], []
    for dr, dc, via in STENCIL:
        r0, r1 = 0, h - dr
        c0, c1 = max(0, -dc), min(w, w - dc)
        a = free[r0:r1, c0:c1] & free[r0 + dr:r1 + dr, c0 + dc:c1 + dc]
        for vr, vc in via:
            a = a & free[r0 + vr:r1 + vr, c0 + vc:c1 + vc]
        rows.append(idx[r0:r1, c0:c1][a])
        cols.append(idx[r0 + dr:r1 + dr, c0 + dc:c1 + dc][a])
        length = np.full(int(a.sum()), math.hypot(dr, dc))
        if factor is not None:
            near, far = factor[r0:r1, c0:c1], factor[r0 + dr:r1 + dr, c0 + dc:c1 + dc]
            length *= 0.5 * (near[a] + far[a])
        vals.append(length)
    g = coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                   shape=(h * w, h * w)).tocsr()
    return dijkstra(g, directed=False, indices=source[0] * w + source[1]).reshape(h, w)


def descend(field, start, target, limit):
    """Steps of the walk from ``start`` to the free 4-neighbour of least ``field`` (None if it
    does not reach ``target`` within ``limit`` steps)."""
    path = descent(field, start, target, limit)
    return None if path is None else len(path) - 1


def descent(field, start, target, limit):
    """The cells of that walk, start to target (None as for ``descend``)."""
    h, w = field.shape
    rc, path = tuple(start), [tuple(start)]
    while rc != tuple(target):
        if len(path) > limit:
            return None
        r, c = rc
        nbrs = [(r + dr, c + dc) for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1))
                if 0 <= r + dr < h and 0 <= c + dc < w]
        rc = min(nbrs, key=lambda p: field[p])
        path.append(rc)
    return path


def r2(x, y):
    """Coefficient of determination of the least-squares line y ~ a + b x."""
    a = np.vstack([np.ones_like(x), x]).T
    res = y - a @ np.linalg.lstsq(a, y, rcond=None)[0]
    return 1 - float(res @ res) / float(((y - y.mean()) ** 2).sum())


def one_map(k, size, density, seed):
    """Solve map k; its row (and its map, path and arrival times for the picture)."""
    from cnnpath.flows.solve import solve_one_wave

    free, start, target = random_map(k, size, density, seed)
    t0 = time.perf_counter()
    (res,) = solve_one_wave(from_free(free, f"random-{k}"), [start], target)
    wall = time.perf_counter() - t0
    d4 = bfs_distances(free, target).astype(float)
    de = euclidean_distances(free, target)
    de_walk = descend(np.where(free, de, np.inf), start, target, 4 * size * size)
    crossed = np.isfinite(res.crossings) & free
    row = dict(map=k, start=start, target=target, reached=res.reached, steps=res.steps,
               optimum=res.bfs_optimum, euclid_steps=de_walk, wall=wall,
               r2_euclid=r2(de[crossed], res.crossings[crossed]),
               r2_bfs=r2(d4[crossed], res.crossings[crossed]))
    row["excess"] = res.steps - res.bfs_optimum if res.reached else None
    return row, (free, res.path, res.crossings)


def report(rows, args, wall):
    ok = [r for r in rows if r["reached"]]
    exc = Counter(r["excess"] for r in ok)
    longer = [r for r in ok if r["excess"]]
    print(f"{len(rows)} random {args.size} x {args.size} maps, {args.density:.0%} obstacles "
          f"(seed {args.seed}), start and target at least {args.size} BFS steps apart: "
          f"{len(ok)} reached; {wall:.0f} s wall on {args.workers} workers "
          f"(median solve {np.median([r['wall'] for r in rows]):.2f} s).")
    print()
    print("| excess (steps) | paths | share |")
    print("|---|---|---|")
    for e in sorted(exc):
        print(f"| {e} | {exc[e]} | {exc[e] / len(ok):.1%} |")
    rel = [100.0 * r["excess"] / r["optimum"] for r in ok]
    print()
    print(f"Excess relative to the optimum: mean {np.mean(rel):.2f} %, worst {max(rel):.1f} % "
          f"(optimum {np.median([r['optimum'] for r in ok]):.0f} steps median).")
    print()
    same = lambda g: sum(1 for r in g if r["euclid_steps"] == r["steps"])  # noqa: E731
    opt = [r for r in ok if not r["excess"]]
    print("| paths | chip's steps = steps of the Euclidean descent | Euclidean descent longer "
          "than the optimum |")
    print("|---|---|---|")
    for name, g in (("longer than the optimum", longer), ("optimal", opt)):
        print(f"| {name}: {len(g)} | {same(g)} | "
              f"{sum(1 for r in g if r['euclid_steps'] is None or r['euclid_steps'] > r['optimum'])} |")
    print()
    print("Arrival time against distance from the target over the cells the wave crossed "
          "(R^2 of a straight line, median over maps): Euclidean geodesic "
          f"{np.median([r['r2_euclid'] for r in rows]):.4f}, 4-neighbour BFS "
          f"{np.median([r['r2_bfs'] for r in rows]):.4f}.")
    if longer:
        print()
        print("Longer paths (map: steps / optimum / Euclidean descent): " + ", ".join(
            f"{r['map']}: {r['steps']}/{r['optimum']}/{r['euclid_steps']}" for r in longer) + ".")


def figure(rows, worst, png):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    ok = [r for r in rows if r["reached"]]
    fig, (a, b) = plt.subplots(1, 2, figsize=(9.5, 4.2))
    exc = Counter(r["excess"] for r in ok)
    xs = sorted(exc)
    a.bar(xs, [exc[x] for x in xs], color="tab:blue")
    a.set_xticks(xs)
    a.set_xlabel("excess over the 4-neighbour optimum (steps)")
    a.set_ylabel("paths")
    a.set_yscale("log")
    a.set_title(f"{len(ok)} random maps")
    row, (free, path, cross) = worst
    b.imshow(~free, cmap=ListedColormap(["white", "0.25"]), interpolation="nearest")
    masked = np.ma.masked_invalid(np.where(free, cross, np.nan)) * 1e9
    cs = b.contour(masked, levels=12, cmap="viridis", linewidths=0.8)
    fig.colorbar(cs, ax=b, label="arrival time (ns)", shrink=0.85)
    p = np.asarray(path)
    b.plot(p[:, 1], p[:, 0], "-", color="tab:red", lw=1.8, label=f"chip, {row['steps']} steps")
    finish_map(fig, b, row, f"map {row['map']}: optimum {row['optimum']} steps", png)


def finish_map(fig, ax, row, title, png):
    """Mark the row's start and target on the map panel ``ax``, title it, save the figure."""
    ax.plot(*row["start"][::-1], "o", color="tab:red")
    ax.plot(*row["target"][::-1], "*", color="k", ms=10)
    ax.set_title(title)
    ax.legend(fontsize=8, loc="lower left")
    ax.set_xticks([])
    ax.set_yticks([])
    fig.tight_layout()
    fig.savefig(png, dpi=110)


def run_maps(one, maps, workers, *args):
    """Rows of ``one(k, *args)`` for maps k < ``maps`` on ``workers`` processes, and the
    (row, extra) of the reached map with the largest ``excess`` (None when none reached)."""
    rows, worst = [], None
    ctx = multiprocessing.get_context("spawn")
    with cf.ProcessPoolExecutor(workers, mp_context=ctx) as pool:
        jobs = [pool.submit(one, k, *args) for k in range(maps)]
        for job in jobs:
            row, extra = job.result()
            rows.append(row)
            if row["reached"] and (worst is None or row["excess"] > worst[0]["excess"]):
                worst = (row, extra)
    return rows, worst


def map_options(doc, maps, density, seed=1):
    """An argument parser with the random-map options (--maps --size --density --seed
    --workers) and these defaults."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--maps", type=int, default=maps, help="random maps")
    ap.add_argument("--size", type=int, default=40, help="map side (cells)")
    ap.add_argument("--density", type=float, default=density, help="obstacle share of the area")
    ap.add_argument("--seed", type=int, default=seed)
    ap.add_argument("--workers", type=int, default=2, help="processes")
    return ap


def main():
    ap = map_options(__doc__, 200, 0.12)
    ap.add_argument("--png", help="write the histogram and the worst map here")
    args = ap.parse_args()
    t0 = time.perf_counter()
    rows, worst = run_maps(one_map, args.maps, args.workers, args.size, args.density, args.seed)
    report(rows, args, time.perf_counter() - t0)
    if args.png and worst is not None:
        figure(rows, worst, args.png)


if __name__ == "__main__":
    main()
