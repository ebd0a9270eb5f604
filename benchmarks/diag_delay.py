"""8-neighbour path length against the controller's diagonal delay (Timing.diag_delay).

    python3 benchmarks/diag_delay.py [--maps 30] [--size 40] [--density 0.12] [--seed 2]
                                     [--delays 0,1n,2n,3n,4n,5n,6n] [--window 6n] [--workers 2]

path_excess.py's random maps (SIZE x SIZE, DENSITY obstacles, start and target at least SIZE
BFS steps apart), one nominal 8-neighbour wave per map (one-wave mode, ideal reset, run until
the start's winner is seen with the largest delay), then the path read from that wave with
each delay (``solve.read_path``, the scan hardware mode does, near ties ranked within the
tie window ``--window``, default the controller's). Printed per delay: the excess
length / optimum_8 - 1 (mean, worst, how many paths within 2 % and 8 %) and the mean number of
diagonal steps.
"""

import concurrent.futures as cf
import multiprocessing

import numpy as np
from path_excess import map_options

from cnnpath.flows.controller import TIE_WINDOW_8
from cnnpath.netlist.units import parse_value


def one(k, size, density, seed, delays, window):
    from path_excess import random_map

    from cnnpath.flows.controller import Timing
    from cnnpath.flows.solve import path_length, read_path, solve_one_wave
    from cnnpath.netlist.maps import from_free

    free, start, target = random_map(k, size, density, seed)
    timing = Timing(diag_delay=max(delays), tie_window=window)
    (res,) = solve_one_wave(from_free(free, f"random-{k}"), [start], target, timing=timing,
                            neighbours=8)
    out = []
    for d in delays:
        path, _, reached = read_path(res.crossings, start, target, timing.scan_period,
                                     neighbours=8, free=free, diag_delay=d,
                                     tie_window=window)
        p = np.asarray(path)
        n_diag = int((np.abs(np.diff(p, axis=0)).sum(axis=1) == 2).sum())
        out.append((path_length(path) / res.optimum_8 - 1 if reached else None, n_diag))
    return out


def main():
    ap = map_options(__doc__, 30, 0.12, seed=2)
    ap.add_argument("--delays", default="0,1n,2n,3n,4n,5n,6n", help="diagonal delays (s)")
    ap.add_argument("--window", default=None, help="tie window (s; default the controller's)")
    args = ap.parse_args()
    delays = [parse_value(d) for d in args.delays.split(",")]
    window = TIE_WINDOW_8 if args.window is None else parse_value(args.window)
    ctx = multiprocessing.get_context("spawn")
    with cf.ProcessPoolExecutor(args.workers, mp_context=ctx) as pool:
        rows = list(pool.map(one, *zip(*[(k, args.size, args.density, args.seed, delays,
                                           window) for k in range(args.maps)])))
    print(f"{args.maps} random {args.size} x {args.size} maps, {args.density:.0%} obstacles "
          f"(seed {args.seed}); 8 neighbours, one wave per map, scan period 1 ns, tie window "
          f"{window * 1e9:g} ns.")
    print()
    print("| diagonal delay | reached | mean excess | worst excess | within 2 % | within 8 % | "
          "mean diagonal steps |")
    print("|---|---|---|---|---|---|---|")
    for j, d in enumerate(delays):
        # an optimal path's length equals optimum_8 up to rounding: no negative excess shown
        exc = np.maximum(np.array([r[j][0] for r in rows if r[j][0] is not None]), 0.0)
        print(f"| {d * 1e9:g} ns | {exc.size} / {len(rows)} | {100 * exc.mean():.2f} % "
              f"| {100 * exc.max():.2f} % | {int((exc <= 0.02 + 1e-12).sum())} | "
              f"{int((exc <= 0.08 + 1e-12).sum())} | {np.mean([r[j][1] for r in rows]):.1f} |")


if __name__ == "__main__":
    main()
