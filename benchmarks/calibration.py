"""Cells calibrated by their neighbourhood, tried on the tuning maps (docs/path-quality.md,
"Corners: a calibration by the local walls").

    python3 benchmarks/calibration.py --cache DIR --seeds 1,2 [--neighbours 8] --json FILE
    python3 benchmarks/calibration.py --table-from FILE[,FILE...]
    python3 benchmarks/calibration.py --held docs/data/path-bench-7401-d25.json --variants none,squeeze=0.5
    python3 benchmarks/calibration.py --cache DIR --variants none,diagron=125k --delays 1n,2.5n

A notch of a free cell is a right angle of two free axis neighbours whose diagonal between
them is an obstacle: a front reaching the cell from one of them must turn round that
obstacle's corner, and a front at the cell drives no diagonal gate there. ``--speeds`` gives
the wave's time per cell of the octile optimum by a cell's notch count. Variants (``--variants``):

* ``none``: the chip as it is;
* ``gates=G``: the two axis gates of every notch ``G`` times as conductive;
* ``bias=B``: each cell's bias times 1 + ``B`` per notch;
* ``reach=G``: the gates of each cell beyond a door to its other neighbours ``G`` times as
  conductive;

all through the per-gate and per-cell factors a mismatch draw would set (every other
deviation 1; the doors' own gate factor multiplies); and, through the compiler
("Squeezed diagonals, the door test and the diagonal R_on"):

* ``squeeze=S``: the diagonal gates squeezed past one obstacle's corner (``squeezed``) on at
  ``S`` / R_on,d instead of open;
* ``doorrun=R``: the door test with ``R`` obstacle cells each way along the wall (2 now);
* ``diagron=OHM``: the diagonal gates' on-resistance (100k now);
* ``cap=F``: each cell's capacitance divided by 1 + ``F`` per notch (the cells' capacitance
  factors, a cost map's mechanism; the bias and so the cell's margin untouched).

``--held FILE`` walks the 8-neighbour instances over the bound of a path_bench.py dump
(``held``). ``--neighbours`` 8 (or 4) at the default
bias, benchmarks/path_rules.py's maps and targets of ``--seeds`` (sides 24 and 32, two targets
per map), one full wave per map, target and variant, kept in ``DIR/<variant>-<seeds>.pkl``
(``DIR/n4-...`` with 4 neighbours); the paths of the same 25 starts per wave read with the
controller's default rule (8 neighbours: diagonal delay ``DIAG_DELAY``, tie window
``TIE_WINDOW_8``; 4: ``TIE_WINDOW``; benchmarks/path_variants.py's walk). Per variant:
mean and worst excess over the octile optimum, the optimal share, the count over the 8.24 %
bound and the mean / worst per map kind. ``--delays`` reads every variant's waves once per
diagonal delay instead (8 neighbours, tie window ``TIE_WINDOW_8``); its rows name the delay
and the median wave time (the starts' first crossing instant: the wave's share of a
one-wave solve's chip time).
"""

import argparse
import contextlib
import json
import math
import pickle
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from path_rules import (BOUND, KINDS, bench_instance, full_wave, instances, optima,  # noqa: E402
                        over_runs)
from path_variants import evaluate, parse_rule, tp_of  # noqa: E402

from cnnpath.netlist.corners import notches  # noqa: E402
from cnnpath.netlist.mismatch import Draws  # noqa: E402
from cnnpath.netlist.units import parse_value  # noqa: E402

SIDES = (24, 32)


def notch_gates(free, gain):
    """(gh, gv): factor ``gain`` on the two axis gates of every notch, 1 elsewhere."""
    fr = np.asarray(free, dtype=bool)
    h, w = fr.shape
    gh, gv = np.ones((h, w - 1)), np.ones((h - 1, w))
    inside = lambda r, c: 0 <= r < h and 0 <= c < w and fr[r, c]  # noqa: E731
    for r, c in np.argwhere(fr):
        for dr in (-1, 1):
            for dc in (-1, 1):
                if inside(r + dr, c) and inside(r, c + dc) and not inside(r + dr, c + dc):
                    gv[min(r, r + dr), c] = gain
                    gh[r, min(c, c + dc)] = gain
    return gh, gv


def beyond_doors(free, gain):
    """(gh, gv, sd, sa): factor ``gain`` on the gates of each cell beyond a door (either side,
    netlist/doors.py) to its neighbours other than the door cell, 1 elsewhere."""
    from cnnpath.netlist.doors import doors

    fr = np.asarray(free, dtype=bool)
    h, w = fr.shape
    gh, gv = np.ones((h, w - 1)), np.ones((h - 1, w))
    sd, sa = np.ones((h - 1, w - 1)), np.ones((h - 1, w - 1))
    ns, ew = doors(fr)
    cells = [((r + d, c), (r, c)) for r, c in np.argwhere(ns) for d in (-1, 1)]
    cells += [((r, c + d), (r, c)) for r, c in np.argwhere(ew) for d in (-1, 1)]
    for (r, c), door in cells:
        for arr, i, j, other in ((gh, r, c - 1, (r, c - 1)), (gh, r, c, (r, c + 1)),
                                 (gv, r - 1, c, (r - 1, c)), (gv, r, c, (r + 1, c)),
                                 (sd, r - 1, c - 1, None), (sd, r, c, None),
                                 (sa, r - 1, c, None), (sa, r, c - 1, None)):
            if other != door and 0 <= i < arr.shape[0] and 0 <= j < arr.shape[1]:
                arr[i, j] = gain
    return gh, gv, sd, sa


class Calibrated:
    """Duck-typed ``Mismatch``: the variant's gate and bias factors, every other deviation 1."""

    nominal = False
    sigma_j = sigma_v = sigma_ib = sigma_g = 0.0
    seed = 0

    def __init__(self, free, kind, value):
        self.free, self.kind, self.value = free, kind, value

    def draw(self, shape):
        h, w = shape
        one = np.ones(shape)
        gh, gv = np.ones((h, w - 1)), np.ones((h - 1, w))
        ib = one
        if self.kind == "gates":
            gh, gv = notch_gates(self.free, self.value)
        elif self.kind == "bias":
            ib = 1.0 + self.value * notches(self.free)
        elif self.kind == "reach":
            gh, gv = beyond_doors(self.free, self.value)[:2]
        return Draws(one, np.zeros(shape), ib, gh, gv)

    def draw_diagonal(self, shape):
        if self.kind == "reach":
            return beyond_doors(self.free, self.value)[2:]
        return np.ones((shape[0] - 1, shape[1] - 1)), np.ones((shape[0] - 1, shape[1] - 1))


def squeezed(free):
    """(sd, sa) (H-1, W-1) bool: the diagonal gates (``rd``, ``ra``) between two free cells
    whose 2x2 block has exactly one obstacle, beside the gate (a diagonal squeezed past an
    obstacle's corner; two obstacles there are a diagonal wall)."""
    fr = np.asarray(free, dtype=bool)
    a, b, c, d = fr[:-1, :-1], fr[:-1, 1:], fr[1:, :-1], fr[1:, 1:]
    return a & d & (b ^ c), b & c & (a ^ d)


@contextlib.contextmanager
def squeeze_gates(free, gain):
    """The compiler's diagonal gates, the squeezed ones (``squeezed``) on at ``gain`` times
    the diagonal on-conductance."""
    from cnnpath.flows import controller
    from cnnpath.netlist import compile_map

    plain = compile_map.diagonal_gates
    sd, sa = squeezed(free)

    def patched(mapdata, spec, cells):
        rd, ra = plain(mapdata, spec, cells)
        on = spec.diag_ron / gain
        return np.where(sd, on, rd), np.where(sa, on, ra)

    compile_map.diagonal_gates = controller.diagonal_gates = patched
    try:
        yield
    finally:
        compile_map.diagonal_gates = controller.diagonal_gates = plain


@contextlib.contextmanager
def notch_capacitance(free, factor):
    """Every free cell's capacitance divided by 1 + ``factor`` per notch (the compiler's
    cells' capacitance factors; a cost map's would multiply)."""
    from cnnpath.netlist import compile_map

    plain = compile_map.CellArrays.capacitance_factor
    scale = 1.0 / (1.0 + float(factor) * notches(free))

    def patched(self):
        return plain.fget(self) * scale
    compile_map.CellArrays.capacitance_factor = property(patched)
    try:
        yield
    finally:
        compile_map.CellArrays.capacitance_factor = plain


@contextlib.contextmanager
def door_run(run):
    """The compiler's door test (netlist/doors.py) with ``run`` obstacle cells each way."""
    from cnnpath.netlist import doors

    plain = doors.DOOR_RUN
    doors.DOOR_RUN = int(run)
    try:
        yield
    finally:
        doors.DOOR_RUN = plain


VARIANTS = ("gates", "bias", "squeeze", "doorrun", "diagron", "reach", "cap")


def parse_variant(text):
    """``none`` or ``KIND=VALUE`` (``VARIANTS``) -> (kind, value)."""
    if text == "none":
        return ("none", 0.0)
    kind, _, value = text.partition("=")
    if kind not in VARIANTS or not value:
        sys.exit(f"unknown variant {text!r} (none, gates=G, bias=B, squeeze=S, doorrun=R, "
                 "diagron=OHM, reach=G, cap=F)")
    return (kind, float(parse_value(value)))


def wave(free, target, variant, n=8):
    """Every cell's first V_W crossing (s; nan = never) of one wave from ``target``."""
    kind, value = variant
    # the variants on the chip without the compiler's corner bias: "none" is the plain chip
    if kind == "squeeze":
        with squeeze_gates(free, value):
            return full_wave(free, target, n, corner_bias=0)
    if kind == "doorrun":
        with door_run(value):
            return full_wave(free, target, n, corner_bias=0)
    if kind == "cap":
        with notch_capacitance(free, value):
            return full_wave(free, target, n, corner_bias=0)
    if kind == "diagron":
        return full_wave(free, target, n, diag_ron=value, corner_bias=0)
    return full_wave(free, target, n, mismatch=None if kind == "none" else
                     Calibrated(free, kind, value), corner_bias=0)


def waves(cache, variant, text, seeds, n=8):
    """The waves of one variant: read from the cache folder, or made and kept there."""
    stem = f"{'n4-' if n == 4 else ''}{text.replace('=', '')}-{'_'.join(map(str, seeds))}"
    path = cache / f"{stem}.pkl"
    if path.exists():
        return pickle.loads(path.read_bytes())
    recs, t0 = [], time.perf_counter()
    for kind, side, seed, free, target, _ in instances(KINDS, SIDES, seeds, 2, 0):
        recs.append(dict(kind=kind, side=side, seed=seed, target=target, n=n, free=free,
                         cross=wave(free, target, variant, n)))
    print(f"{text}, seeds {seeds}: {len(recs)} waves, {time.perf_counter() - t0:.0f} s",
          file=sys.stderr, flush=True)
    doc = dict(ib=None, seeds=list(seeds), sides=list(SIDES), waves=recs)
    cache.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_bytes(pickle.dumps(doc))
    tmp.replace(path)
    return doc


def summary(recs):
    """Mean, worst, optimal share, count over the bound, worst instance, per kind."""
    e = np.array([r[0] for r in recs])
    fin = e[np.isfinite(e)]
    k = int(np.argmax(np.where(np.isfinite(e), e, -1)))
    kinds = {}
    for kind in KINDS:
        ek = np.array([r[0] for r in recs if r[1] == kind])
        if ek.size:
            fk = ek[np.isfinite(ek)]
            kinds[kind] = [float(fk.mean()), float(fk.max()), int(ek.size - fk.size)]
    return dict(starts=len(e), unreached=int(len(e) - len(fin)), mean=float(fin.mean()),
                worst=float(fin.max()), optimal=float(np.mean(e == 0)),
                over=int(np.sum(e > BOUND)), worst_at=recs[k][2], kinds=kinds,
                wave_ns=float(np.nanmedian([r[3] for r in recs]) * 1e9))


def speeds(doc):
    """Median ns per cell of the optimum (octile; BFS with 4 neighbours) by the cell's notch
    count: each free cell 3 or more from the target against its neighbour one optimal move
    nearer that crossed first."""
    acc = {}
    for rec in doc["waves"]:
        free, t = rec["free"], rec["cross"] * 1e9
        n = rec["n"]
        d, nn = optima(free, rec["target"], n), notches(free)
        h, w = free.shape
        for r, c in np.argwhere(free & np.isfinite(d) & (np.nan_to_num(d) >= 3) & np.isfinite(t)):
            best = None
            for dr in (-1, 0, 1):
                for dc in (-1, 0, 1):
                    a, b = r + dr, c + dc
                    if not (dr or dc) or (n == 4 and dr and dc):
                        continue
                    if 0 <= a < h and 0 <= b < w and free[a, b] and \
                            (not (dr and dc) or (free[r, b] and free[a, c])):
                        step = math.sqrt(2) if dr and dc else 1.0
                        if abs(d[a, b] + step - d[r, c]) < 1e-6 and (best is None or
                                                                     t[a, b] < best[0]):
                            best = (t[a, b], step)
            if best is not None:
                acc.setdefault(int(nn[r, c]), []).append((t[r, c] - best[0]) / best[1])
    return {k: [len(v), float(np.median(v))] for k, v in sorted(acc.items())}


def table(docs):
    out = ["Default bias and door gain; benchmarks/path_rules.py's maps (sides 24 "
           "and 32, 2 targets each), 25 starts per wave, the controller's default rule.", "",
           "| variant | neighbours | seeds | starts | not reached | mean | worst | optimal "
           "| over 8.24 % | " + " | ".join(KINDS) + " |",
           "|---|---|---|---|---|---|---|---|---|" + "---|" * len(KINDS)]
    for doc in docs:
        for row in doc["rows"]:
            kinds = " | ".join(f"{m * 100:.2f} / {w * 100:.1f}" + (f" ({u} not reached)" if u
                                                                  else "")
                               for m, w, u in (row["kinds"][k] for k in KINDS))
            out.append(f"| {row['variant']} | {doc.get('neighbours', 8)} | {row['seeds']} "
                       f"| {row['starts']} | {row['unreached']} | {row['mean'] * 100:.2f} % "
                       f"| {row['worst'] * 100:.1f} % | {row['optimal']:.3f} | {row['over']} "
                       f"| {kinds} |")
    out += ["", "Worst path per variant and seeds:", ""]
    for doc in docs:
        for row in doc["rows"]:
            out.append(f"* {row['variant']}, {doc.get('neighbours', 8)} neighbours, seeds "
                       f"{row['seeds']}: {row['worst_at']} ({row['worst'] * 100:.1f} %)")
    speed = [(doc["seeds"], doc.get("neighbours", 8), doc["speeds"]) for doc in docs
             if doc.get("speeds")]
    for seeds, n, sp in speed:
        out += ["", f"Time per cell of the optimum by the cell's notch count ({n} neighbours, "
                f"seeds {seeds}; median ns over the free cells 3 or more from the target, per "
                "variant):", "", "| variant | " + " | ".join(f"{k} notches" for k in range(5))
                + " |", "|---|" + "---|" * 5]
        for name, by in sp.items():
            out.append(f"| {name} | " + " | ".join(
                f"{by[str(k)][1]:.1f} ({by[str(k)][0]})" if str(k) in by else "-"
                for k in range(5)) + " |")
    return "\n".join(out)


def delay_grid(docs):
    """The rows of ``--delays`` files as one grid per file: a row per variant, a column per
    diagonal delay (mean, worst, count over the bound), the median wave time; then the worst
    instances and the rows each is the worst of."""
    out = []
    for doc in docs:
        delays = sorted({row["delay"] for row in doc["rows"]})
        variants = list(dict.fromkeys(row["variant"] for row in doc["rows"]))
        cell = {(row["variant"], row["delay"]): row for row in doc["rows"]}
        seeds = doc["rows"][0]["seeds"]
        out += [f"Seeds {seeds} ({doc['rows'][0]['starts']} starts per cell; mean / worst "
                "excess, count over 8.24 %):", "",
                "| variant | median wave time (ns) | " + " | ".join(
                    f"delay {d * 1e9:g} ns" for d in delays) + " |",
                "|---|---|" + "---|" * len(delays)]
        for v in variants:
            rows = [cell[v, d] for d in delays]
            out.append(f"| {v} | {rows[0]['wave_ns']:.1f} | " + " | ".join(
                f"{r['mean'] * 100:.2f} / {r['worst'] * 100:.1f} / {r['over']}"
                + (f" ({r['unreached']} not reached)" if r["unreached"] else "")
                for r in rows) + " |")
        worst = {}
        for row in doc["rows"]:
            by = worst.setdefault((row["worst_at"], row["worst"]), {})
            by.setdefault(row["variant"], []).append(f"{row['delay'] * 1e9:g}")
        out += ["", "Worst paths:", ""]
        for (at, e), by in worst.items():
            which = ("every cell" if sum(map(len, by.values())) == len(doc["rows"]) else
                     "; ".join(f"{v} at {', '.join(ds)} ns" for v, ds in by.items()))
            out.append(f"* {at} ({e * 100:.1f} %): {which}")
        out.append("")
    return "\n".join(out).rstrip()


def held(files, seed, variants, rule):
    """The 8-neighbour instances of `path_bench.py --dump` files (maps of ``--make --seed
    SEED``) over the 8.24 % bound, each walked with ``rule`` on one full wave per variant:
    lines of the instance, its excess in the file, and per variant ``walk_line``."""
    for f, _, rows in over_runs(files):
        for r in rows:
            free, start, target = bench_instance(r, seed)
            opt = optima(free, target, 8)
            print(f"* {r['map']} #{r['index']}: {start[0]},{start[1]} to "
                  f"{target[0]},{target[1]}, optimum {opt[start]:.2f}, "
                  f"{r['excess'] * 100:.2f} % in {Path(f).name}")
            for text in variants:
                cross = wave(free, target, parse_variant(text))
                print(f"    {text}: {walk_line(cross, free, start, target, opt, rule)}")


def walk_line(cross, free, start, target, opt, rule):
    """One walk's excess, its moves off an optimum and, at the first of them, the crossing
    time (ns) of each neighbour whose move begins a shortest path and of the one taken, each
    with its optimum to the target and the front's ns per cell of it."""
    from path_variants import walk

    from cnnpath.flows.controller import neighbours
    from cnnpath.flows.solve import path_length

    path, ok = walk(cross, start, target, 8, free, rule, None)
    e = max(path_length(path) / opt[start] - 1, 0.0) if ok else math.inf
    wrong = [k for k in range(len(path) - 1) if not on_optimum(opt, path[k], path[k + 1])]
    line = f"{e * 100:.2f} %, {len(wrong)} moves off an optimum"
    if not wrong:
        return line

    def at(c):
        t = cross[c] * 1e9
        return f"{c[0]},{c[1]} at {t:.1f} ns, {opt[c]:.2f} cells: {t / opt[c]:.2f} ns/cell"

    rc, took = path[wrong[0]], path[wrong[0] + 1]
    best = [c for c in neighbours(rc, free.shape, 8, free)[0] if on_optimum(opt, rc, c)]
    return (line + f"; the first at {rc[0]},{rc[1]} (move {wrong[0] + 1}): optimal "
            + "; ".join(at(c) for c in best) + f"; taken {at(took)}")


def on_optimum(opt, a, b):
    """Whether the move a -> b begins a shortest path from a (``opt``: lengths to the target)."""
    d = math.sqrt(2) if a[0] != b[0] and a[1] != b[1] else 1.0
    return abs(opt[b] + d - opt[a]) < 1e-6


def main():
    from cnnpath.flows.controller import DIAG_DELAY, TIE_WINDOW, TIE_WINDOW_8

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", type=Path, help="waves folder (made when missing)")
    ap.add_argument("--seeds", default="1,2")
    ap.add_argument("--neighbours", type=int, choices=(4, 8), default=8)
    ap.add_argument("--variants", default="none,bias=0.03,bias=0.05,bias=0.08,gates=1.5,gates=3")
    ap.add_argument("--speeds", default=None, help="variants whose speeds by notch count are "
                    "tabulated too (comma-separated; default: every variant)")
    ap.add_argument("--json")
    ap.add_argument("--table-from")
    ap.add_argument("--held", help="path_bench.py --dump files (FILE,FILE...): their "
                    "8-neighbour instances over the bound, walked per variant")
    ap.add_argument("--held-seed", type=int, default=7401, help="their --make --seed")
    ap.add_argument("--delays", help="diagonal delays (s, comma-separated): each variant read "
                    "with each, at the 8-neighbour tie window; default: the controller's rule "
                    "only")
    a = ap.parse_args()
    if a.table_from:
        docs = [json.loads(Path(f).read_text()) for f in a.table_from.split(",")]
        timed = [d for d in docs if "delay" in d["rows"][0]]
        print(delay_grid(timed) if timed else table(docs))
        return
    if a.held:
        held(a.held.split(","), a.held_seed, a.variants.split(","),
             parse_rule(f"{DIAG_DELAY!r},{TIE_WINDOW_8!r}"))
        return
    if a.cache is None:
        sys.exit("give --cache DIR (or --table-from FILE)")
    seeds = [int(s) for s in a.seeds.split(",")]
    n = a.neighbours
    if a.delays and n == 4:
        sys.exit("--delays acts with 8 neighbours only")
    delays = [parse_value(d) for d in a.delays.split(",")] if a.delays else None
    rules = ([parse_rule(f"{d!r},{TIE_WINDOW_8!r}") for d in delays] if delays else
             [parse_rule(f"{DIAG_DELAY!r},{TIE_WINDOW_8!r}" if n == 8 else
                         f"0,{TIE_WINDOW!r}")])
    rows, sp = [], {}
    for text in a.variants.split(","):
        doc = waves(a.cache, parse_variant(text), text, seeds, n)
        res = evaluate(doc, rules, [n], tp=tp_of(doc))
        for rule in rules:
            rows.append(dict(variant=text, seeds=",".join(map(str, seeds)),
                             **({"delay": rule[0]} if delays else {}),
                             **summary(res[(n, rule)])))
        if a.speeds is None or text in a.speeds.split(","):
            sp[text] = speeds(doc)
    out = dict(seeds=seeds, neighbours=n, rows=rows, speeds=sp)
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=1) + "\n")
    doc = json.loads(json.dumps(out))
    print(delay_grid([doc]) if delays else table([doc]))


if __name__ == "__main__":
    main()
