"""The winner scan's obstacle mask: the room's chip time and paths with the mask and without.

    python3 benchmarks/scan_mask.py [--sigma-j 0.1] [--ib 22u] [--seed 0]

The controller masks the scan with the map it programmed (``flows.controller.neighbours``):
an obstacle neighbour is never read. This runs the room's five study pairs (one-wave mode,
ideal reset) on the nominal chip and on one mismatched chip (``--sigma-j``, ``--ib``,
``--seed``), each with the mask and with the scan of before (every in-array axis neighbour
read), and prints steps, outcome and simulated chip time side by side.
"""

import argparse
from pathlib import Path

from cnnpath.flows import controller, solve as solve_mod
from cnnpath.flows.solve import solve
from cnnpath.netlist.maps import load_map
from cnnpath.netlist.mismatch import Mismatch
from cnnpath.netlist.units import parse_value

ROOT = Path(__file__).resolve().parents[1]
PAIRS = ((41, 4, 5, 5), (45, 37, 5, 5), (77, 16, 5, 5), (76, 77, 5, 5), (2, 40, 5, 5))
MASKED = controller.neighbours


def unmasked(rc, shape, n=4, free=None):
    """The scan without the mask: every in-array axis neighbour; a diagonal one where its 2x2
    block is free (that rule is older than the mask and kept)."""
    cells, pos = MASKED(rc, shape, n, None)
    keep = [k for k, c in enumerate(cells) if free is None or pos[k] < 4
            or c in MASKED(rc, shape, n, free)[0]]
    return [cells[k] for k in keep], [pos[k] for k in keep]


def use(scan):
    controller.neighbours = solve_mod.scan_cells = scan


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sigma-j", type=float, default=0.1)
    ap.add_argument("--ib", type=parse_value, default=22e-6)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    room = load_map(ROOT / "examples" / "room.png")
    chips = [("nominal", None, None),
             (f"sigma_j {a.sigma_j:g}, I_B {a.ib * 1e6:g} uA, seed {a.seed}",
              Mismatch(sigma_j=a.sigma_j, seed=a.seed), a.ib)]
    print("| chip | start | steps masked / unmasked | outcome masked / unmasked | "
          "chip time masked / unmasked (us) |")
    print("|---|---|---|---|---|")
    for name, mm, ib in chips:
        for sr, sc, tr, tc in PAIRS:
            out = []
            for scan in (MASKED, unmasked):
                use(scan)
                try:
                    out.append(solve(room, (sr, sc), [(tr, tc)], mode="one-wave", ib=ib,
                                     mismatch=mm))
                finally:
                    use(MASKED)
            m, u = out
            print(f"| {name} | {sr},{sc} | {m.steps} / {u.steps} | {m.outcome} / {u.outcome} | "
                  f"{m.hardware_time['total'] * 1e6:.3f} / {u.hardware_time['total'] * 1e6:.3f} |")


if __name__ == "__main__":
    main()
