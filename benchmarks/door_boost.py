"""A trial door correction: stronger axis gates at one-cell openings (docs/path-quality.md).

    python3 benchmarks/door_boost.py [--seeds 1,7301] [--factors 1,4,8] [--kinds rooms,...]
                                     [--diag-delay 3n] [--window 6n]

An opening is a free cell whose two axis neighbours on one axis are free and on the other
are obstacles (a door in a one-cell wall, but also every cell of a one-cell corridor). The
axis gates on both sides of each opening get their on-conductance times ``--factors`` (1:
the chip as it is), through the per-gate factors a mismatch draw would set (every other
deviation 1), on the chip without the compiler's door gain (``door_gain`` 1: the trial that
preceded it). benchmarks/design_space.py's maps (sides 24 and 32, one per kind and seed, 16
start cells each), 8 neighbours at 22 uA, one wave per map and factor, one-wave mode. Per
kind and factor: mean and worst excess over the octile optimum and the starts not reached
(or stopped in error).
"""

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import design_space as ds  # noqa: E402

from cnnpath.flows.controller import DIAG_DELAY, Timing  # noqa: E402
from cnnpath.flows.solve import solve_one_wave  # noqa: E402
from cnnpath.netlist.errors import CnnpathError  # noqa: E402
from cnnpath.netlist.maps import from_free  # noqa: E402
from cnnpath.netlist.mismatch import Draws  # noqa: E402
from cnnpath.netlist.units import parse_value  # noqa: E402


def openings(free):
    """(ns, ew): one-cell openings passed north-south and east-west, (H, W) bool each."""
    p = np.pad(free, 1, constant_values=False)
    n, s, e, w = p[:-2, 1:-1], p[2:, 1:-1], p[1:-1, 2:], p[1:-1, :-2]
    return free & n & s & ~e & ~w, free & e & w & ~n & ~s


class DoorGates:
    """Duck-typed ``Mismatch``: gate factors ``f`` on both sides of every opening."""

    nominal = False
    sigma_j = sigma_v = sigma_ib = sigma_g = 0.0
    seed = 0

    def __init__(self, free, f):
        self.free, self.f = free, f

    def draw(self, shape):
        h, w = shape
        gh, gv = np.ones((h, w - 1)), np.ones((h - 1, w))
        ns, ew = openings(self.free)
        for r, c in np.argwhere(ns):
            gv[max(r - 1, 0):min(r + 1, h - 1), c] = self.f
        for r, c in np.argwhere(ew):
            gh[r, max(c - 1, 0):min(c + 1, w - 1)] = self.f
        one = np.ones(shape)
        return Draws(one, np.zeros(shape), one, gh, gv)

    def draw_diagonal(self, shape):
        return np.ones((shape[0] - 1, shape[1] - 1)), np.ones((shape[0] - 1, shape[1] - 1))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="1,7301")
    ap.add_argument("--factors", default="1,4,8")
    ap.add_argument("--kinds", default="rooms,random20,maze,warehouse")
    ap.add_argument("--diag-delay", type=parse_value, default=DIAG_DELAY,
                    help="the controller's diagonal delay (s)")
    ap.add_argument("--window", type=parse_value, default=None,
                    help="the controller's tie window (s; default: its own for 8 neighbours)")
    a = ap.parse_args()
    timing = Timing(diag_delay=a.diag_delay, tie_window=a.window)
    factors = [float(v) for v in a.factors.split(",")]
    kinds = a.kinds.split(",")
    acc = {}
    for seed in (int(v) for v in a.seeds.split(",")):
        for side in (24, 32):
            for name, free, target, starts in ds.maps(side, seed, 16):
                kind = name.split("-")[0]
                if kind not in kinds:
                    continue
                for f in factors:
                    try:
                        res = solve_one_wave(from_free(free, name), starts, target, ib=22e-6,
                                             neighbours=8, mismatch=DoorGates(free, f),
                                             door_gain=1.0, timing=timing)
                        ex = [r.length / r.optimum_8 - 1 if r.reached else np.inf for r in res]
                    except CnnpathError:
                        ex = [np.inf] * len(starts)
                    acc.setdefault((seed >= 1000, kind, f), []).extend(ex)
    print(f"Seeds {a.seeds} (sides 24, 32; seeds from 1000 held out), 8 neighbours, "
          "22 uA, 16 starts per map.\n")
    print("| maps | kind | gate factor at openings | starts | not reached | mean excess "
          "(reached) | worst excess (reached) |")
    print("|---|---|---|---|---|---|---|")
    for (held, kind, f), ex in sorted(acc.items()):
        e = np.array(ex)
        ok = e[np.isfinite(e)]
        print(f"| {'held out' if held else 'tuning'} | {kind} | {f:g} | {e.size} "
              f"| {e.size - ok.size} | {ok.mean() * 100:.2f} % | {ok.max() * 100:.1f} % |")


if __name__ == "__main__":
    main()
