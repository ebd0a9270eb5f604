"""Isotropy of the 8-neighbour front against the diagonal gates' on-resistance (--diag-ron).

    python3 benchmarks/diag_ron.py [--size 61] [--values 40k,80k,...] [--workers 2]

One nominal-chip wave from the centre of a SIZE x SIZE free map (ideal reset, the default
stimulus and bias) per value of the diagonal on-resistance, plus the 4-neighbour chip for
reference; every cell's first V_W crossing t is read from the wave (``Chip.flood``). Over
the cells at Euclidean distance d from the centre with 10 < d <= SIZE/2 - 2 (off the
stimulus and clear of the edges) the table gives:

* spread of t/d: its standard deviation over its mean;
* spread of (t - t0)/d: the same after taking off t0, the intercept of the least-squares line
  t ~ t0 + d/v over those cells (the stimulus and the front's slower start from a point
  source delay every direction alike; 0 = travel time exactly proportional to distance);
* residual: RMS of t - (t0 + d/v), in ns;
* v_diag / v_axis: front speed (slope of d against t) along the two diagonals over that
  along the two axes (1 = isotropic).

The most isotropic value is the one with the smallest spread of (t - t0)/d. The raw t/d
spread also falls as the front slows (t0 weighs less against d/v), whatever the direction, so
it does not measure isotropy alone.
"""

import argparse
import concurrent.futures as cf
import multiprocessing

import numpy as np

from cnnpath.netlist.units import format_value, parse_value

VALUES = "40k,60k,80k,90k,100k,110k,120k,140k,160k,200k,240k,320k"


def wave(size, neighbours, diag_ron):
    """(crossings (size, size), engine totals) of the wave from the centre."""
    from cnnpath.flows.controller import Chip
    from cnnpath.netlist.maps import from_free

    c = size // 2
    chip = Chip(from_free(np.ones((size, size), bool)), [(c, c)], reset="ideal",
                neighbours=neighbours, **({"diag_ron": diag_ron} if diag_ron else {}))
    chip.arm()
    w = chip.flood((c, c), [(0, 0)])  # the corner's neighbours cross last
    return w.crossings, dict(chip.sim.totals)


def slope_speed(d, t):
    """Cells per ns of the least-squares line d ~ a + v t."""
    return float(np.polyfit(t * 1e9, d, 1)[0])


def measures(cross, size):
    c = size // 2
    r, col = np.indices(cross.shape)
    dr, dc = r - c, col - c
    d = np.hypot(dr, dc)
    band = (d > 10) & (d <= c - 2)
    if not np.isfinite(cross[band]).all():
        return None
    t, dd = cross[band], d[band]
    ratio = t / dd
    b, a = np.polyfit(dd, t, 1)
    resid = float(np.sqrt(np.mean((t - (a + b * dd)) ** 2)))
    travel = (t - a) / dd
    axis = band & ((dr == 0) | (dc == 0))
    diag = band & (np.abs(dr) == np.abs(dc))
    aniso = slope_speed(d[diag], cross[diag]) / slope_speed(d[axis], cross[axis])
    return {"spread": float(ratio.std() / ratio.mean()),
            "travel": float(travel.std() / travel.mean()), "resid": resid, "aniso": aniso,
            "ns_per_cell": float(1 / slope_speed(d[axis], cross[axis]))}


def one(size, neighbours, diag_ron):
    cross, totals = wave(size, neighbours, diag_ron)
    return measures(cross, size), totals


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=61, help="map side (cells), odd")
    ap.add_argument("--values", default=VALUES, help="diagonal on-resistances, comma separated")
    ap.add_argument("--workers", type=int, default=2, help="processes")
    args = ap.parse_args()
    values = [parse_value(v) for v in args.values.split(",")]
    runs = [(4, None)] + [(8, v) for v in values]
    ctx = multiprocessing.get_context("spawn")
    with cf.ProcessPoolExecutor(args.workers, mp_context=ctx) as pool:
        res = list(pool.map(one, *zip(*[(args.size, n, v) for n, v in runs])))
    print(f"Free {args.size} x {args.size} map, wave from the centre, cells at 10 < d <= "
          f"{args.size // 2 - 2} from it; R_on = 40 kOhm on the axis gates.")
    print()
    print("| couplings | diagonal R_on | spread of t/d | spread of (t - t0)/d | residual (ns) | "
          "v_diag / v_axis | axis ns per cell | engine points |")
    print("|---|---|---|---|---|---|---|---|")
    best = None
    for (n, v), (m, totals) in zip(runs, res):
        name = "4 neighbours" if n == 4 else "8 neighbours"
        ron = "-" if v is None else f"{format_value(v)} Ohm"
        if m is None:
            print(f"| {name} | {ron} | wave did not cover the band | | | | {totals['points']} |")
            continue
        print(f"| {name} | {ron} | {m['spread']:.4f} | {m['travel']:.4f} | "
              f"{m['resid'] * 1e9:.3f} | "
              f"{m['aniso']:.4f} | {m['ns_per_cell']:.2f} | {totals['points']} |")
        if n == 8 and (best is None or m["travel"] < best[1]):
            best = (v, m["travel"])
    if best is not None:
        print()
        print(f"Smallest spread of (t - t0)/d with 8 neighbours: diagonal R_on = "
              f"{format_value(best[0])} Ohm ({best[1]:.4f}).")


if __name__ == "__main__":
    main()
