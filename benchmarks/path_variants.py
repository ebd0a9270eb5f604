"""Candidate tie rules read from cached full waves (docs/path-quality.md, "Wall-aware ranks",
"A shorter window for 8 neighbours").

    python3 benchmarks/path_variants.py --cache FILE [--ib 22e-6] [--seeds 1,2] [--sides 24,32]
    python3 benchmarks/path_variants.py --cache FILE --chip 8 --rules "2n,6n 2n,3n 2n,3n,loc=2"

``--cache`` keeps the waves of benchmarks/path_rules.py's maps and targets (its ``full_wave``,
the chips of ``--chip``) in FILE (a pickle this script writes; made when missing, then read).
Each rule ``DELAY,WINDOW[,PENALTY,PREFER][,KEY=VALUE...]`` walks 25 start cells per wave (at
least a quarter of the side from the target): the controller's rule (diagonal delay, tie
window, ``move_ranks``) with the rank changed by the options:

* ``pen`` (PENALTY): added to the rank of a move after which the diagonal towards the target
  is walled (its 2x2 block not free, while the target is off both axes);
* ``pref`` (PREFER): taken off the rank of a diagonal move (a diagonal wins an exact tie);
* ``loc=R``: the rank over the programmed map in the box of R cells round the robot
  (``local_distance``) instead of in free space;
* ``blend=A``: the rank moved by A towards the wave's estimate, move length + crossing
  instant / t_p (both relative to their least value among the candidates);
* ``look=A``: the same with the best two-move estimate, move lengths + the crossing instant
  / t_p of the candidate's own neighbour (those crossed by the decision instant);
  with ``lookd=1`` each diagonal move of the two also charged the diagonal delay / t_p;
* ``late=L``: L cells added per t_p by which a candidate is seen after the first;
* ``tp``: t_p for ``blend``, ``look`` and ``late`` (default ``--tp``, else the chip's ``Chip.tp``).

Every rule sees the same start cells. The lines give, per rule and chip, the unreached
count, mean and worst excess, the optimal share, the 99th percentile, the count over the
8.24 % bound and the worst instance, then the mean / worst per map kind (%).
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

from path_rules import BOUND, KINDS, full_wave, instances, optima  # noqa: E402

from cnnpath.netlist.units import parse_value  # noqa: E402


def tp_of(doc):
    """The controller's step time t_p (``Chip.tp``) at the cache's bias (8 neighbours)."""
    from cnnpath.devices.cell import load_params
    from cnnpath.netlist.compile_map import default_ib, estimate_tp

    return estimate_tp(load_params(None), doc["ib"] or default_ib(None, 8))


def make_cache(path, ib, seeds, sides, chips=(4, 8)):
    recs = []
    t0 = time.perf_counter()
    for kind, side, seed, free, target, _ in instances(KINDS, sides, seeds, 2, 0):
        for n in chips:
            recs.append(dict(kind=kind, side=side, seed=seed, target=target, n=n, free=free,
                             cross=full_wave(free, target, n, ib)))
        print(f"{kind}-{side} seed {seed}: {len(recs)} waves, "
              f"{time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
    tmp = Path(str(path) + ".tmp")
    tmp.write_bytes(pickle.dumps(dict(ib=ib, seeds=seeds, sides=sides, waves=recs)))
    tmp.replace(path)


KEYS = ("pen", "pref", "blend", "look", "lookd", "tp", "loc", "late")  # rule options, KEY=VALUE


def parse_rule(text):
    """``DELAY,WINDOW[,PENALTY,PREFER][,KEY=VALUE...]`` -> (delay, window, options)."""
    parts = text.split(",")
    pos = [p for p in parts if "=" not in p]
    opts = dict(zip(("pen", "pref"), (parse_value(v) for v in pos[2:])))
    for p in parts:
        if "=" in p:
            k, v = p.split("=", 1)
            if k not in KEYS:
                sys.exit(f"unknown rule option {k!r} (one of {', '.join(KEYS)})")
            opts[k] = parse_value(v)
    return (parse_value(pos[0]), parse_value(pos[1]),
            tuple(sorted((k, v) for k, v in opts.items() if v)))


def rule_name(rule):
    d, w, opts = rule
    extra = "".join(f", {k} {v:g}" for k, v in opts)
    return f"delay {d * 1e9:g} ns, window {w * 1e9:g} ns{extra}"


def local_distance(free, rc, target, radius, n):
    """Per cell of the box of ``radius`` round ``rc``: the shortest way over the box's free
    cells (8 neighbours, no corner cutting) to a cell on the box's rim or to the target,
    plus that cell's octile distance to the target (0 at the target): the distance left
    with the programmed map seen only near the robot. A dict cell -> length."""
    import heapq

    h, w = free.shape
    r0, r1 = max(rc[0] - radius, 0), min(rc[0] + radius, h - 1)
    c0, c1 = max(rc[1] - radius, 0), min(rc[1] + radius, w - 1)
    inside = lambda r, c: r0 <= r <= r1 and c0 <= c <= c1 and free[r, c]  # noqa: E731

    def octile(r, c):
        dy, dx = abs(r - target[0]), abs(c - target[1])
        return max(dy, dx) + (math.sqrt(2) - 1) * min(dy, dx)

    dist, heap = {}, []
    for r in range(r0, r1 + 1):
        for c in range(c0, c1 + 1):
            rim = r in (r0, r1) or c in (c0, c1)
            if free[r, c] and (rim or (r, c) == tuple(target)):
                heapq.heappush(heap, (octile(r, c), (r, c)))
    from cnnpath.flows.controller import neighbours
    while heap:
        d, cell = heapq.heappop(heap)
        if cell in dist:
            continue
        dist[cell] = d
        for nb in neighbours(cell, free.shape, n, free)[0]:
            if inside(*nb) and nb not in dist:
                step = math.sqrt(2) if nb[0] != cell[0] and nb[1] != cell[1] else 1.0
                heapq.heappush(heap, (d + step, nb))
    return dist


def ranks(rc, cells, target, n, free, cross, opts, tp, period, decide, delays=0.0,
          diag=0.0):
    """The rank of each candidate move under a rule's options (``parse_rule``)."""
    from cnnpath.flows.controller import SQRT2, move_ranks, neighbours

    o = dict(opts)
    out = move_ranks(rc, cells, target, n)
    step = np.array([SQRT2 if r != rc[0] and c != rc[1] else 1.0 for r, c in cells])
    tp = o.get("tp", tp)
    seen = lambda t: math.ceil(t / period) * period if np.isfinite(t) else math.inf  # noqa
    if o.get("loc"):
        dist = local_distance(free, rc, target, int(o["loc"]), n)
        out = step + np.array([dist.get(c, math.inf) for c in cells])
    if o.get("blend"):  # the wave's estimate of the distance left, against the rank's
        q = np.array([seen(cross[c]) for c in cells])
        wave = step + q / tp
        out = out + o["blend"] * ((wave - wave[np.isfinite(wave)].min()) -
                                  (out - out.min()))
    if o.get("late"):  # a candidate seen later pays LATE cells per t_p of its lateness
        q = np.array([seen(cross[c]) for c in cells]) + delays
        q = np.where(np.isfinite(q), q - q[np.isfinite(q)].min(), math.inf)
        out = out + o["late"] * q / tp
    if o.get("look"):  # two moves down the wave: the best next move from each candidate
        look = []
        charge = diag / tp if o.get("lookd") else 0.0  # per diagonal move, as the scan sees
        for j, cj in enumerate(cells):
            best = math.inf
            nbs, _ = neighbours(cj, free.shape, n, free)
            for k in nbs:
                t = seen(cross[k])
                if k == tuple(rc) or t > decide:
                    continue
                s2 = SQRT2 + charge if k[0] != cj[0] and k[1] != cj[1] else 1.0
                best = min(best, step[j] + (charge if step[j] > 1 else 0.0) + s2 + t / tp)
            look.append(best)
        look = np.array(look)
        ok = np.isfinite(look)
        if ok.any():
            look = np.where(ok, look - look[ok].min(), math.inf)
            out = out + o["look"] * (np.where(ok, look, 1e3) - (out - out.min()))
    if n == 8:
        for j, (r, c) in enumerate(cells):
            dy, dx = target[0] - r, target[1] - c
            if o.get("pref") and r != rc[0] and c != rc[1]:
                out[j] -= o["pref"]
            if o.get("pen") and dy and dx:
                a, b = r + int(np.sign(dy)), c + int(np.sign(dx))
                h, w = free.shape
                if not (0 <= a < h and 0 <= b < w and free[a, b] and free[r, b] and free[a, c]):
                    out[j] += o["pen"]
    return out


def walk(cross, start, target, n, free, rule, tp, period=1e-9):
    from cnnpath.flows.controller import (decision_instant, detection_instants, neighbours,
                                          pick_winner, scan_delays)

    delay, window, opts = rule
    rc, path = tuple(start), [tuple(start)]
    while rc != tuple(target) and len(path) <= cross.size:
        cells, pos = neighbours(rc, cross.shape, n, free)
        tc = np.array([cross[c] for c in cells])
        dl = scan_delays(pos, delay)
        rk = None
        if window > 0 and len(cells):
            det = detection_instants(tc, period, dl)
            if np.isfinite(det).any():
                decide = decision_instant(det.min(), period, window)
                rk = ranks(rc, cells, target, n, free, cross, opts, tp, period, decide,
                           0.0 if dl is None else dl, delay)
        w = pick_winner(tc, period, dl, window, rk)
        if w is None:
            return path, False
        rc = cells[w[0]]
        path.append(rc)
        if path.count(rc) > 3:
            return path, False
    return path, rc == tuple(target)


def evaluate(doc, rules, chips, n_starts=25, tp=None):
    """{(neighbours, rule): [(excess, kind, instance, the start's crossing instant)]} over
    ``n_starts`` seeded starts per wave (excess inf: not reached)."""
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
                if n == 4 and rule[2]:
                    continue
                p, reached = walk(cross, st, target, n, free, rule, tp)
                e = path_length(p) / float(opt[st]) - 1 if reached else math.inf
                res.setdefault((n, rule), []).append(
                    (0.0 if e < 1e-9 else e, rec["kind"],
                     f"{rec['kind']}-{side} seed {rec['seed']}: {st[0]},{st[1]} to "
                     f"{target[0]},{target[1]}", float(cross[st])))
    return res


def report(res):
    for (n, rule), recs in sorted(res.items(), key=lambda kv: (kv[0][0], rule_name(kv[0][1]))):
        e = np.array([r[0] for r in recs])
        fin = e[np.isfinite(e)]
        k = int(np.argmax(np.where(np.isfinite(e), e, -1)))
        print(f"{n} neighbours, {rule_name(rule)}: {len(e)} starts, {len(e) - len(fin)} not reached, mean "
              f"{fin.mean() * 100:.2f} %, worst {fin.max() * 100:.1f} %, optimal "
              f"{np.mean(e == 0):.3f}, 99th percentile {np.percentile(fin, 99) * 100:.1f} %, "
              f"{int(np.sum(e > BOUND))} over {BOUND * 100:.2f} %; "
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
    ap.add_argument("--tp", type=parse_value, default=None,
                    help="step time t_p for the wave's ranks (s; default: the chip's)")
    ap.add_argument("--chip", default="4,8", help="neighbour counts to evaluate")
    ap.add_argument("--rules", default="3n,6n,0,0 3n,6n,0.3,0 3n,6n,0.6,0 3n,6n,0,0.001 "
                    "0,6n,0,0", help="DELAY,WINDOW,PENALTY,PREFER per rule")
    a = ap.parse_args()
    if not Path(a.cache).exists():
        make_cache(a.cache, a.ib, [int(s) for s in a.seeds.split(",")],
                   [int(s) for s in a.sides.split(",")], [int(s) for s in a.chip.split(",")])
    doc = pickle.loads(Path(a.cache).read_bytes())
    rules = [parse_rule(r) for r in a.rules.split()]
    from cnnpath.netlist.compile_map import IB_8
    from cnnpath.netlist.doors import DOOR_GAIN_8

    bias = (f"the default bias (8 neighbours: I_B = {IB_8 * 1e6:g} uA, doors x{DOOR_GAIN_8:g})"
            if doc["ib"] is None else f"I_B = {doc['ib'] * 1e6:g} uA")
    print(f"{len(doc['waves'])} waves (seeds {doc['seeds']}, sides {doc['sides']}, {bias})")
    report(evaluate(doc, rules, [int(s) for s in a.chip.split(",")], tp=a.tp or tp_of(doc)))


if __name__ == "__main__":
    main()
