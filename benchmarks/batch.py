"""Many chips at once against one at a time: CPU per case and agreement, per batch size.

    python3 benchmarks/batch.py [--sizes 1,2,4,8,16] [--map examples/room.png]
                                [--pair 41,4,5,5] [--ib 21e-6] [--sigma-j 0.03]
                                [--sigma-g 0.05] [--sigma-v 0]

Chips 0, 1, ... of the mismatch study's draws on the map (``sweep_spec.chip_seed`` with the
study's seed 17) solve the pair in one-wave mode, each alone (``solve.solve_one_wave``) and in
batches of the first K chips (``batch.solve_batch``), K from ``--sizes``; a chip is solved
alone just before the first batch that holds it, so that the two are measured close in time
(chip 0 once more before all, untimed: the compiled kernels loaded).
Printed per K: the batch's accepted points (the engine's, arming and wave, summed over the
systems a chip was advanced in: a wave's system drops the chips that have stopped), the most
and the mean over its chips, against the chips' mean alone, CPU seconds per case (``time.process_time``: the machine's other load
counts less than in wall time) batched and alone, their ratio, whether every chip's path and
outcome are those alone, and the worst crossing-time difference over the cells crossed in
both runs, in ns and as a share of the crossing tolerance max(0.5 ns, 0.3 % of the crossing
time); "cells only in one" counts the cells crossed in one run only (near a chip's end,
where the batch's points cut its wave at a slightly different time).
"""

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from cnnpath.flows.batch import solve_batch
from cnnpath.flows.controller import Timing
from cnnpath.flows.solve import solve_one_wave
from cnnpath.flows.sweep_spec import chip_seed
from cnnpath.netlist.maps import load_map
from cnnpath.netlist.mismatch import Mismatch

ROOT = Path(__file__).resolve().parents[1]
STUDY_SEED = 17  # examples/mismatch-study.toml's seed: its chips' draws


def crossing_error(a, b):
    """(worst |a - b| s, worst |a - b| / tolerance, cells crossed in one only) of two
    crossing grids."""
    both = np.isfinite(a) & np.isfinite(b)
    d = np.abs(a[both] - b[both])
    tol = np.maximum(0.5e-9, 0.003 * np.abs(a[both]))
    one = int(np.count_nonzero(np.isfinite(a) != np.isfinite(b)))
    return (float(d.max()) if d.size else 0.0, float((d / tol).max()) if d.size else 0.0, one)


def problems(mapdata, name, pair, ib, sigmas, count):
    """The one-wave problems of chips 0 .. count - 1."""
    return [dict(mapdata=mapdata, starts=[pair[:2]], target=pair[2:], ib=ib, timing=Timing(),
                 mismatch=Mismatch(**sigmas, seed=chip_seed(STUDY_SEED, name, k)))
            for k in range(count)]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", default="1,2,4,8,16")
    ap.add_argument("--map", type=Path, default=ROOT / "examples" / "room.png")
    ap.add_argument("--pair", default="41,4,5,5")
    ap.add_argument("--ib", type=float, default=21e-6)
    ap.add_argument("--sigma-j", type=float, default=0.03)
    ap.add_argument("--sigma-g", type=float, default=0.05)
    ap.add_argument("--sigma-v", type=float, default=0.0)
    a = ap.parse_args(argv)
    sizes = [int(s) for s in a.sizes.split(",")]
    pair = tuple(int(x) for x in a.pair.split(","))
    mapdata = load_map(a.map)
    sigmas = dict(sigma_j=a.sigma_j, sigma_g=a.sigma_g, sigma_v=a.sigma_v)
    probs = problems(mapdata, a.map.name, pair, a.ib, sigmas, max(sizes))
    alone, cpu_alone = [], []
    solve_one_wave(**probs[0])  # untimed: the compiled kernels loaded, the caches warm
    print(f"{a.map.name}, pair {a.pair}, I_B {a.ib * 1e6:g} uA, sigma_j {a.sigma_j:g}, "
          f"sigma_g {a.sigma_g:g}, sigma_v {a.sigma_v:g}; chips of seed {STUDY_SEED}\n")
    print("| K | points batch, most (mean) | points alone (mean) | CPU s per case batch | alone | speed-up "
          "| wall s batch | same paths, outcomes | worst crossing diff ns | of tolerance "
          "| cells only in one |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for k in sizes:
        while len(alone) < k:
            c0 = time.process_time()
            alone.append(solve_one_wave(**probs[len(alone)])[0])
            cpu_alone.append(time.process_time() - c0)
        c0, w0 = time.process_time(), time.perf_counter()
        got = solve_batch(probs[:k])
        cpu, wall = time.process_time() - c0, time.perf_counter() - w0
        same = all((r[0].path, r[0].outcome) == (s.path, s.outcome) for r, s in zip(got, alone))
        errs = [crossing_error(s.crossings, r[0].crossings) for r, s in zip(got, alone)]
        base = statistics.fmean(cpu_alone[:k])
        pts = statistics.fmean(s.engine.get("points", 0) for s in alone[:k])
        batched = [r[0].engine.get("points", 0) for r in got]
        print(f"| {k} | {max(batched)} ({statistics.fmean(batched):.0f}) | {pts:.0f} | {cpu / k:.3f} | "
              f"{base:.3f} | {base / (cpu / k):.2f}x | {wall:.1f} | "
              f"{'yes' if same else 'NO'} | {max(e[0] for e in errs) * 1e9:.3f} | "
              f"{max(e[1] for e in errs):.1%} | {sum(e[2] for e in errs)} |", flush=True)


if __name__ == "__main__":
    main()
