"""8- against 4-neighbour chip: path length over the 8-connected optimum, and chip time.

    python3 benchmarks/diagonal_paths.py [--maps 100] [--size 40] [--density 0.12] [--seed 1]
                                         [--workers 2] [--no-examples]

The room and the maze (path_quality.py's five start points each, one wave per map and chip)
and MAPS random maps of path_excess.py's generator (SIZE x SIZE, DENSITY obstacles, start and
target at least SIZE BFS steps apart; map k is the same whatever the other options), each
solved by the nominal 4-neighbour and 8-neighbour chips (default --diag-ron) in one-wave mode
(the path hardware mode takes), ideal reset. A path's length counts axis steps 1 and
diagonal steps sqrt(2); its excess is length / optimum_8 - 1, optimum_8 the shortest such
length on the 8-connected graph without corner cutting (networkx, ``solve.optimum_8``).
Chip time: the simulated hardware time of the path (``SolveResult.hardware_time``: the
iterations' waves and detections and one programming, as hardware mode would spend with an
ideal reset).
"""

import concurrent.futures as cf
import multiprocessing
import time
from pathlib import Path

import numpy as np
from path_excess import map_options

ROOT = Path(__file__).resolve().parents[1]
LIMITS = (0.02, 0.08)  # the targets: mean within 2 %, every path within 8 %


def solve_both(mapdata, starts, target):
    """{4: [SolveResult per start], 8: [...]} from one wave per chip."""
    from cnnpath.flows.solve import optimum_8, solve_one_wave

    out = {n: solve_one_wave(mapdata, starts, target, neighbours=n) for n in (4, 8)}
    for res, s in zip(out[4], starts):  # the 4-neighbour JSON has no optimum_8
        res.optimum_8 = optimum_8(mapdata, s, target)
    return out


def rows_of(name, out, starts):
    rows = []
    for k, s in enumerate(starts):
        row = {"map": name, "start": s}
        for n in (4, 8):
            r = out[n][k]
            row[n] = {"reached": r.reached, "steps": r.steps, "length": r.length,
                      "optimum_8": r.optimum_8, "bfs": r.bfs_optimum,
                      "chip_time": r.hardware_time["total"], "wall": r.wall_time,
                      "points": r.engine.get("points", 0),
                      # an optimal length equals optimum_8 up to rounding: no negative excess
                      "excess": max(r.length / r.optimum_8 - 1, 0.0) if r.reached else None}
        rows.append(row)
    return rows


def one_random(k, size, density, seed):
    from path_excess import random_map

    from cnnpath.netlist.maps import from_free

    free, start, target = random_map(k, size, density, seed)
    return rows_of(f"random-{k}", solve_both(from_free(free, f"random-{k}"), [start], target),
                   [start])


def one_example(name):
    from path_quality import EXAMPLES

    from cnnpath.netlist.maps import load_map

    path, target, starts = EXAMPLES[name]
    m = load_map(ROOT / path)
    return rows_of(name, solve_both(m, starts, target), starts)


def pct(x):
    return f"{100 * x:.2f} %"


def report_examples(rows):
    print("| map | start | optimum_8 | 8-neighbour chip: length (excess) | 4-neighbour chip: "
          "length (excess) | BFS optimum | chip time 8 / 4 (us) |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        a, b = r[8], r[4]
        cell = lambda x: (f"{x['length']:.2f} ({pct(x['excess'])})"  # noqa: E731
                          if x["reached"] else "not reached")
        print(f"| {r['map']} | {r['start'][0]},{r['start'][1]} | {a['optimum_8']:.2f} | "
              f"{cell(a)} | {cell(b)} | {a['bfs']} | {a['chip_time'] * 1e6:.3f} / "
              f"{b['chip_time'] * 1e6:.3f} |")


def report_random(rows, args):
    print(f"{len(rows)} random {args.size} x {args.size} maps, {args.density:.0%} obstacles "
          f"(seed {args.seed}), start and target at least {args.size} BFS steps apart; "
          f"optimum_8 median {np.median([r[8]['optimum_8'] for r in rows]):.1f}.")
    print()
    print("| chip | reached | mean excess | worst excess | within 2 % | within 8 % | "
          "median chip time (us) | median engine points |")
    print("|---|---|---|---|---|---|---|---|")
    for n in (8, 4):
        ok = [r[n] for r in rows if r[n]["reached"]]
        exc = np.array([x["excess"] for x in ok])
        print(f"| {n} neighbours | {len(ok)} / {len(rows)} | {pct(exc.mean())} | "
              f"{pct(exc.max())} | {int((exc <= LIMITS[0] + 1e-12).sum())} | "
              f"{int((exc <= LIMITS[1] + 1e-12).sum())} | "
              f"{np.median([x['chip_time'] for x in ok]) * 1e6:.3f} | "
              f"{np.median([x['points'] for x in ok]):.0f} |")
    both = [r for r in rows if r[4]["reached"] and r[8]["reached"]]
    if both:
        ratio = [r[8]["chip_time"] / r[4]["chip_time"] for r in both]
        shorter = sum(1 for r in both if r[8]["length"] < r[4]["length"] - 1e-9)
        print()
        print(f"Per map, 8 against 4 neighbours: chip time ratio median {np.median(ratio):.3f} "
              f"(range {min(ratio):.3f} to {max(ratio):.3f}); the 8-neighbour path is shorter "
              f"on {shorter} of {len(both)} maps; median wall time per solve "
              f"{np.median([r[8]['wall'] for r in both]):.1f} s (8) and "
              f"{np.median([r[4]['wall'] for r in both]):.1f} s (4), "
              f"on {args.workers} workers.")
    worst = max((r for r in rows if r[8]["reached"]), key=lambda r: r[8]["excess"], default=None)
    if worst is not None:
        print()
        print(f"Largest 8-neighbour excess: {worst['map']} from {worst['start']}, length "
              f"{worst[8]['length']:.2f} against optimum_8 {worst[8]['optimum_8']:.2f}.")


def main():
    ap = map_options(__doc__, 100, 0.12)
    ap.add_argument("--no-examples", action="store_true", help="random maps only")
    args = ap.parse_args()
    t0 = time.perf_counter()
    ctx = multiprocessing.get_context("spawn")
    with cf.ProcessPoolExecutor(args.workers, mp_context=ctx) as pool:
        ex = [] if args.no_examples else [pool.submit(one_example, n) for n in ("room", "maze")]
        jobs = [pool.submit(one_random, k, args.size, args.density, args.seed)
                for k in range(args.maps)]
        examples = [row for job in ex for row in job.result()]
        rows = [row for job in jobs for row in job.result()]
    if examples:
        report_examples(examples)
        print()
    if rows:
        report_random(rows, args)
    print()
    print(f"{time.perf_counter() - t0:.0f} s wall in all.")


if __name__ == "__main__":
    main()
