"""Solve speed on the room example: one-wave mode and hardware mode, wall time and chip time.

    python3 benchmarks/solve_room.py [--start 2,40] [--hardware-iterations 3] [--full 41,4]
    python3 benchmarks/solve_room.py --hardware-iterations all --full none   # about 2.5 minutes

1. One-wave mode from ``--start`` (default: the longest documented room path, 176 BFS steps)
   to the target 5,5: wall time, steps, simulated chip time and its ratio to eq. (5).
2. Hardware mode on the same path, the first ``--hardware-iterations`` iterations only (the
   longest waves come first), physical reset: wall time per iteration, and the wall time of
   the whole solve extrapolated from wall seconds per simulated wave second (marked as such);
   with ``--hardware-iterations all`` the whole hardware solve, measured, as a table row.
3. Hardware mode in full from ``--full`` (a shorter documented start), compared with one-wave
   mode on the same start (the paths must be identical). ``--full none`` skips it.

``--window NS`` instead prints the share of the iterations' wave time (one-wave mode's,
which hardware mode's equal) lying within NS nanoseconds of each wave's start.

``--phases R,C`` instead runs one hardware iteration from R,C by hand (power-up arming, wave,
reset, re-arming) and the next iteration's wave, and prints each phase's wall time (and the
part of it spent in the relaxation sweeps' solves) and engine counters; then the armed
state's residue (the cells' distance to V_L, and how many differ from the power-up arming's
state), how it relaxes during the next wave at the cell farthest from the target, and how
many cells of the next wave equal the first wave's bit for bit at the same time points.
"""

import argparse
import time
from pathlib import Path

import numpy as np

from cnnpath.flows.solve import solve, solve_hardware
from cnnpath.netlist.maps import load_map

ROOT = Path(__file__).resolve().parents[1]
TARGET = (5, 5)


def coord(text):
    r, c = (int(v) for v in text.split(","))
    return (r, c)


def line(name, res, wall):
    hw = res.hardware_time
    ratio = hw["total"] / res.estimate_eq5 if res.estimate_eq5 else float("nan")
    return (f"| {name} | {res.path[0][0]},{res.path[0][1]} | {res.steps} | {res.bfs_optimum} | "
            f"{res.iterations} | {wall:.1f} | {hw['wave'] * 1e6:.2f} | "
            f"{hw['total'] * 1e6:.2f} | {res.estimate_eq5 * 1e6:.2f} | {ratio:.3f} |")


def phases(hw, ref):
    """Whether hardware mode's path is one-wave mode's, and its chip time per phase."""
    return (f"paths identical: {hw.path == ref.path}; hardware time per phase (us): " +
            ", ".join(f"{k} {v * 1e6:.2f}" for k, v in hw.hardware_time.items()
                      if k != "per_iteration"))


def _time_sweeps():
    """Time spent in ``DominantJacobian.solve`` (the relaxation sweeps and their setup of the
    right side), summed into the returned one-element list."""
    from cnnpath.mna.dominant import DominantJacobian

    spent = [0.0]
    solve = DominantJacobian.solve

    def timed(self, *args):
        t0 = time.perf_counter()
        try:
            return solve(self, *args)
        finally:
            spent[0] += time.perf_counter() - t0
    DominantJacobian.solve = timed
    return spent


def phase_table(rc):
    """One hardware iteration from ``rc``, phase by phase: wall time and engine counters."""
    from cnnpath.flows.controller import Chip

    room = load_map(ROOT / "examples" / "room.png")
    chip = Chip(room, [TARGET])
    chip.program(room)
    keys = ("accepted", "rejected", "newton_iterations", "solves", "jacobi_sweeps",
            "factorizations")
    print("| phase | wall (s) | in sweeps (s) | chip time (ns) | "
          + " | ".join(k.replace("_", " ") for k in keys) + " |")
    print("|---" * (len(keys) + 4) + "|")
    first = {}
    sweeping = _time_sweeps()
    armed = []
    far = chip.nodes[-1, -1]  # the cell farthest from the target 5,5
    cells = chip.nodes.ravel()
    trace, states = [], ({}, {})  # the far cell in the next wave; every cell in both waves
    tran = chip.sim.tran

    def tracing(store, far_too):
        def traced(*a, **k):  # every cell at each accepted point of a wave
            stop = k["stop"]

            def seen(t, v):
                store[t] = v[cells].copy()
                if far_too:
                    trace.append((t, v[far]))
                return stop(t, v)
            k["stop"] = seen
            return tran(*a, **k)
        return traced

    def wave():
        chip.sim.tran = tracing(states[0], False)
        try:
            first["w"] = chip.wave(TARGET, rc)
        finally:
            chip.sim.tran = tran
        return first["w"].t_end

    def arm():
        t = chip.arm()
        armed.append(chip.x[chip.nodes.ravel()].copy())
        return t

    def next_wave():
        chip.sim.tran = tracing(states[1], True)
        try:
            return chip.wave(TARGET, first["w"].winner).t_end
        finally:
            chip.sim.tran = tran

    def reset():
        t = chip.reset()
        first["reset"] = chip.x[chip.nodes.ravel()].copy()
        return t

    for name, act in (("arming from power-up", arm), ("wave", wave),
                      ("reset", reset), ("re-arming", arm),
                      ("next wave (sweeps warm-started)", next_wave)):
        before = dict(chip.sim.totals)
        sweeping[0] = 0.0
        t0 = time.perf_counter()
        chip_time = act()
        wall = time.perf_counter() - t0
        st = {k: chip.sim.totals.get(k, 0) - before.get(k, 0) for k in keys}
        print(f"| {name} | {wall:.3f} | {sweeping[0]:.3f} | {chip_time * 1e9:.1f} | "
              + " | ".join(str(st[k]) for k in keys) + " |")
    residue = np.abs(armed[1] - chip.vl)
    moved = np.abs(armed[1] - armed[0])
    print(f"\nafter the reset: median {np.median(first['reset']):.4g} V, largest "
          f"{first['reset'].max():.4g} V")
    print(f"re-armed state: |V - V_L| median {np.median(residue):.3g} V, largest "
          f"{residue.max():.3g} V; {int((moved > 0).sum())} of {moved.size} cells differ from "
          f"the power-up arming's state (median {np.median(moved):.3g} V)")
    t, v = np.array(trace).T
    e = np.abs(v - np.ravel(chip.vl)[-1])
    quiet = np.flatnonzero(np.abs(np.diff(v)) > np.spacing(v[1:]))
    print("next wave, cell farthest from the target: |V - V_L| " + ", ".join(
        f"{e[k]:.2g} V at {t[k] * 1e9:.1f} ns" for k in np.linspace(0, len(t) - 1, 6).astype(int))
        + (f"; moves by more than an ulp a point until {t[quiet[-1] + 1] * 1e9:.1f} ns"
           if quiet.size else ""))
    common = sorted(set(states[0]) & set(states[1]))
    print(f"next wave against the first at their {len(common)} common time points, cells "
          "equal bit for bit: " + ", ".join(
              f"{int((states[0][u] == states[1][u]).sum())} of {cells.size} at {u * 1e9:.1f} ns"
              for u in (common[k] for k in np.linspace(0, len(common) - 1, 6).astype(int))))


def window_share(room, start, window):
    """How much of the iterations' wave time (wave + detection, one-wave mode's figures, which
    hardware mode's equal) lies within ``window`` s of each wave's start: the part of a
    hardware solve's waves during which the arming's residue still moves every cell."""
    one = solve([room], start, [TARGET], mode="one-wave")
    w = np.array([it.wave + it.detection for it in one.per_iteration])
    print(f"{len(w)} iterations from {start}: {w.sum() * 1e6:.2f} us of waves (median "
          f"{np.median(w) * 1e9:.1f} ns, longest {w.max() * 1e9:.1f} ns); within "
          f"{window * 1e9:.1f} ns of their start: {np.minimum(w, window).sum() / w.sum():.1%}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--start", type=coord, default=(2, 40))
    ap.add_argument("--hardware-iterations", default="3",
                    help="iterations of hardware mode on the long path, or 'all' (measured whole)")
    ap.add_argument("--full", default="41,4")
    ap.add_argument("--phases", type=coord, help="one hardware iteration from R,C, by phase")
    ap.add_argument("--reset", choices=("physical", "ideal"), default="physical",
                    help="hardware mode's reset (default physical)")
    ap.add_argument("--window", type=float, metavar="NS",
                    help="share of one-wave mode's iteration waves within NS of their start")
    args = ap.parse_args()
    if args.phases:
        return phase_table(args.phases)
    room = load_map(ROOT / "examples" / "room.png")
    if args.window is not None:
        return window_share(room, args.start, args.window * 1e-9)
    print("| run | start | steps | BFS | iterations | wall (s) | wave (us) | chip total (us) "
          "| eq. 5 (us) | chip / eq. 5 |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    t0 = time.perf_counter()
    one = solve([room], args.start, [TARGET], mode="one-wave")
    print(line("one-wave", one, time.perf_counter() - t0), flush=True)

    if args.hardware_iterations == "all":
        t0 = time.perf_counter()
        hw = solve([room], args.start, [TARGET], mode="hardware", reset=args.reset)
        print(line(f"hardware ({args.reset} reset)", hw, time.perf_counter() - t0))
        print(phases(hw, one), flush=True)
        k = 0
    else:
        k = int(args.hardware_iterations)
    if k > 0:
        t0 = time.perf_counter()
        part = solve_hardware([room], args.start, [TARGET], max_iterations=k, reset=args.reset)
        wall = time.perf_counter() - t0
        waves = sum(it.wave for it in part.per_iteration)
        same = part.path == one.path[:len(part.path)]
        rest = sum(it.wave + it.detection for it in one.per_iteration)
        per = wall / waves
        print(f"\nhardware mode, first {k} iterations from {args.start}: {wall:.1f} s wall "
              f"({wall / k:.1f} s per iteration) for {waves * 1e6:.2f} us of waves plus "
              f"{sum(it.settling + it.reset for it in part.per_iteration) * 1e6:.2f} us of "
              f"reset and settling; winners {'match' if same else 'DIFFER FROM'} one-wave mode")
        print(f"EXTRAPOLATED full hardware solve: {rest * 1e6:.1f} us of waves x {per:.3g} "
              f"wall s per simulated s = {rest * per:.0f} s (not measured)", flush=True)

    if args.full != "none":
        s = coord(args.full)
        t0 = time.perf_counter()
        ref = solve([room], s, [TARGET], mode="one-wave")
        w_one = time.perf_counter() - t0
        t0 = time.perf_counter()
        hw = solve([room], s, [TARGET], mode="hardware", reset=args.reset)
        w_hw = time.perf_counter() - t0
        print()
        print(line("one-wave", ref, w_one))
        print(line(f"hardware ({args.reset} reset)", hw, w_hw))
        print(phases(hw, ref))


if __name__ == "__main__":
    main()
