"""Measure how much margin the default stimulus has: the smallest pulse that still starts a wave.

The worst case for the stimulus is a target with four coupled neighbours at V_L (the middle
of an open area): they pull the target back while it charges them. On an open square array
with the target in the middle, this script bisects the smallest amplitude (at the default
width) and the smallest width (at the default amplitude) for which the wave switches every
cell, for a few bias currents, and checks the clamp option. Run from the repository root:

    python3 examples/stimulus_margin.py [--params FILE] [--size N]
"""

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from cnnpath.devices.cell import load_params  # noqa: E402
from cnnpath.mna import Simulator  # noqa: E402
from cnnpath.netlist.compile_map import STIM_AMP, STIM_WIDTH, compile_map  # noqa: E402
from cnnpath.netlist.maps import from_free  # noqa: E402


def wave_starts(mapdata, target, params, ib, **kw):
    """True when every cell of an open array crosses V_W within the default TSTOP."""
    c = compile_map(mapdata, target, params, ib=ib, **kw)
    res = Simulator(c).tran(c.tran.tstep, c.tran.tstop, crossing_level=params.vw,
                            record=False)
    return bool(np.all(np.isfinite(res.crossings)))


def smallest(works, hi, rel=0.02):
    """Smallest x in (0, hi] with works(x), by bisection on a log scale (None if hi fails)."""
    if not works(hi):
        return None
    lo = hi / 1024
    if works(lo):
        return lo
    while hi / lo > 1 + rel:
        mid = (lo * hi) ** 0.5
        lo, hi = (lo, mid) if works(mid) else (mid, hi)
    return hi


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--params", help="cell parameter JSON (default: the shipped one)")
    ap.add_argument("--size", type=int, default=11, help="open array side (odd)")
    ap.add_argument("--ib", default="18e-6,21e-6,23e-6", help="bias currents (A), comma list")
    args = ap.parse_args(argv)
    p = load_params(args.params)
    n = args.size
    m = from_free(np.ones((n, n), dtype=bool), source=f"open {n}x{n}")
    t = (n // 2, n // 2)
    print(f"open {n}x{n} array, target {t[0]},{t[1]} (4 neighbours); default pulse "
          f"{STIM_AMP * 1e6:g} uA x {STIM_WIDTH * 1e9:g} ns")
    print("I_B (uA) | min amplitude (uA) | amp margin | min width (ns) | width margin | clamp")
    for ib in (float(x) for x in args.ib.split(",")):
        amp = smallest(lambda a: wave_starts(m, t, p, ib, stim_amp=a), STIM_AMP)
        width = smallest(lambda w: wave_starts(m, t, p, ib, stim_width=w), STIM_WIDTH)
        clamp = wave_starts(m, t, p, ib, clamp=True)

        def fmt(x, scale, default):
            return ("fails", "-") if x is None else (f"{x * scale:.1f}", f"{default / x:.1f}x")

        a, am = fmt(amp, 1e6, STIM_AMP)
        w, wm = fmt(width, 1e9, STIM_WIDTH)
        print(f"{ib * 1e6:8g} | {a:>18} | {am:>10} | {w:>14} | {wm:>12} | "
              f"{'starts' if clamp else 'fails'}")


if __name__ == "__main__":
    main()
