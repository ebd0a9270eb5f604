"""Candidate tie rankings read from cached full waves (docs/path-quality.md, "Wall-aware ranks").

    python3 benchmarks/path_variants.py --cache FILE [--ib 22e-6] [--seeds 1,2] [--sides 24,32]
    python3 benchmarks/path_variants.py --cache FILE --chip 8 --rules "3n,6n,0,0 3n,6n,0.6,0"

``--cache`` keeps the waves of benchmarks/path_rules.py's maps and targets (its ``full_wave``,
both chips) in FILE (a pickle this script writes; made when missing, then read). Each rule
``DELAY,WINDOW,PENALTY,PREFER`` walks 25 start cells per wave (at least a quarter of the side
from the target): the controller's rule (diagonal delay, tie window, ``move_ranks``), with
``PENALTY`` added to the rank of a move after which the diagonal towards the target is walled
(its 2x2 block not free, while the target is off both axes) and ``PREFER`` taken off the rank
of a diagonal move (a diagonal wins an exact tie). Every rule sees the same start cells. The
lines give, per rule and chip, the unreached count, mean and worst excess, the optimal share,
the 99th percentile and the worst instance, then the mean / worst per map kind (%).
"""

import argparse
import math
import pickle
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # run from a checkout without installing
sys.path.insert(0, str(ROOT / "benchmarks"))

from path_rules import KINDS, full_wave, instances, optima  # noqa: E402

from cnnpath.netlist.units import parse_value  # noqa: E402


def make_cache(path, ib, seeds, sides):
    recs = []
    t0 = time.perf_counter()
    for kind, side, seed, free, target, _ in instances(KINDS, sides, seeds, 2, 0):
        for n in (4, 8):
            recs.append(dict(kind=kind, side=side, seed=seed, target=target, n=n, free=free,
                             cross=full_wave(free, target, n, ib)))
        print(f"{kind}-{side} seed {seed}: {len(recs)} waves, "
              f"{time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
    tmp = Path(str(path) + ".tmp")
    tmp.write_bytes(pickle.dumps(dict(ib=ib, seeds=seeds, sides=sides, waves=recs)))
    tmp.replace(path)


def ranks(rc, cells, target, n, free, penalty, prefer):
    from cnnpath.flows.controller import move_ranks

    out = move_ranks(rc, cells, target, n)
    if n != 8:
        return out
    h, w = free.shape
    for j, (r, c) in enumerate(cells):
        dy, dx = target[0] - r, target[1] - c
        if prefer and r != rc[0] and c != rc[1]:
            out[j] -= prefer
        if penalty and dy and dx:
            a, b = r + int(np.sign(dy)), c + int(np.sign(dx))
            if not (0 <= a < h and 0 <= b < w and free[a, b] and free[r, b] and free[a, c]):
                out[j] += penalty
    return out


def walk(cross, start, target, n, free, delay, window, penalty, prefer, period=1e-9):
    from cnnpath.flows.controller import neighbours, pick_winner, scan_delays

    rc, path = tuple(start), [tuple(start)]
    while rc != tuple(target) and len(path) <= cross.size:
        cells, pos = neighbours(rc, cross.shape, n, free)
        tc = np.array([cross[c] for c in cells])
        rk = ranks(rc, cells, target, n, free, penalty, prefer) if window > 0 else None
        w = pick_winner(tc, period, scan_delays(pos, delay), window, rk)
        if w is None:
            return path, False
        rc = cells[w[0]]
        path.append(rc)
    return path, rc == tuple(target)


def evaluate(doc, rules, chips, n_starts=25):
    from cnnpath.flows.solve import path_length

    res = {}
    for rec in doc["waves"]:
        n = rec["n"]
        if n not in chips:
            continue
        free, cross, target, side = rec["free"], rec["cross"], rec["target"], rec["side"]
        opt = optima(free, target, n)
        ok = np.argwhere(np.isfinite(opt) & (opt >= side / 4))
        rng = np.random.default_rng([rec["seed"], side, KINDS.index(rec["kind"]), *target])
        for st in ok[rng.permutation(len(ok))[:n_starts]]:
            st = tuple(int(v) for v in st)
            for rule in rules:
                if n == 4 and (rule[2] or rule[3]):
                    continue
                p, reached = walk(cross, st, target, n, free, *rule)
                e = path_length(p) / float(opt[st]) - 1 if reached else math.inf
                res.setdefault((n, rule), []).append(
                    (0.0 if e < 1e-9 else e, rec["kind"],
                     f"{rec['kind']}-{side} seed {rec['seed']}: {st[0]},{st[1]} to "
                     f"{target[0]},{target[1]}"))
    return res


def report(res):
    for (n, (d, w, pen, pref)), recs in sorted(res.items()):
        e = np.array([r[0] for r in recs])
        fin = e[np.isfinite(e)]
        k = int(np.argmax(np.where(np.isfinite(e), e, -1)))
        print(f"{n} neighbours, delay {d * 1e9:g} ns, window {w * 1e9:g} ns, penalty {pen:g}, "
              f"prefer {pref:g}: {len(e)} starts, {len(e) - len(fin)} not reached, mean "
              f"{fin.mean() * 100:.2f} %, worst {fin.max() * 100:.1f} %, optimal "
              f"{np.mean(e == 0):.3f}, 99th percentile {np.percentile(fin, 99) * 100:.1f} %; "
              f"worst: {recs[k][2]}")
        parts = []
        for kind in KINDS:
            ek = np.array([r[0] for r in recs if r[1] == kind])
            fk = ek[np.isfinite(ek)]
            if ek.size:
                miss = f" ({ek.size - fk.size} not reached)" if fk.size < ek.size else ""
                parts.append(f"{kind} {fk.mean() * 100:.2f} / {fk.max() * 100:.0f}{miss}")
        print("    " + ", ".join(parts))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", required=True, help="waves file (made when missing)")
    ap.add_argument("--ib", type=float, default=None, help="bias for a new cache (A)")
    ap.add_argument("--seeds", default="1,2")
    ap.add_argument("--sides", default="24,32")
    ap.add_argument("--chip", default="4,8", help="neighbour counts to evaluate")
    ap.add_argument("--rules", default="3n,6n,0,0 3n,6n,0.3,0 3n,6n,0.6,0 3n,6n,0,0.001 "
                    "0,6n,0,0", help="DELAY,WINDOW,PENALTY,PREFER per rule")
    a = ap.parse_args()
    if not Path(a.cache).exists():
        make_cache(a.cache, a.ib, [int(s) for s in a.seeds.split(",")],
                   [int(s) for s in a.sides.split(",")])
    doc = pickle.loads(Path(a.cache).read_bytes())
    rules = [tuple(parse_value(v) for v in r.split(",")) for r in a.rules.split()]
    bias = "nominal bias" if doc["ib"] is None else f"I_B = {doc['ib'] * 1e6:g} uA"
    print(f"{len(doc['waves'])} waves (seeds {doc['seeds']}, sides {doc['sides']}, {bias})")
    report(evaluate(doc, rules, [int(s) for s in a.chip.split(",")]))


if __name__ == "__main__":
    main()
