"""Memory of a one-wave solve's chip by phase, and the arrays that hold it.

    python3 benchmarks/memory.py [--size 1000] [--points 5] [--top 30] [--seed 1]
    python3 benchmarks/memory.py --size 1000 --timeline POINTS

On the random map of ``benchmarks/scale.py`` (N x N, 10 % obstacles), prints the resident set
and its high-water mark (VmRSS, VmHWM) after the imports, the compile, the system build, the
ideal arming and ``--points`` accepted points of the wave (the solver built, the front and
the latent rows as in a solve); then the NumPy arrays of at least 64 kB the process holds at
that moment, summed by owner (``module.Class.attribute``, a closure or a frame's variable;
each array counted once, at its base), largest first, with bytes per cell.

``--timeline``: instead, the one-wave solve that ``scale.py --what solve`` runs, for its first
POINTS accepted points (the arming's among them; 0: the whole solve), the resident set read
from /proc/self/statm every 20 ms: a line at every 250th point and whenever the resident set
passes the last line's by 20 MB, then the peak and the point it came in (MB = 10^6 bytes).
"""

import argparse
import gc
import sys
import types
from pathlib import Path

import numpy as np
from scipy import sparse

sys.path.insert(0, str(Path(__file__).resolve().parent))
from scale import random_map  # noqa: E402

MIN_BYTES = 1 << 16


def status():
    """'rss R MB, peak P MB' of this process."""
    got = {}
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(("VmRSS:", "VmHWM:")):
                got[line[:5]] = int(line.split()[1]) / 1024
    return f"rss {got['VmRSS']:.0f} MB, peak {got['VmHWM']:.0f} MB"


def _arrays(value, depth=0):
    """(suffix, array) of the arrays ``value`` holds: itself, a sparse matrix's, or those
    of a list, tuple or dict (two levels)."""
    if isinstance(value, np.ndarray):
        yield "", value
    elif sparse.issparse(value):
        for field in ("data", "indices", "indptr", "offsets"):
            if isinstance(getattr(value, field, None), np.ndarray):
                yield "." + field, getattr(value, field)
    elif depth < 2 and isinstance(value, (list, tuple, dict)) and len(value) < 100_000:
        for item in (value.values() if isinstance(value, dict) else value):
            for suffix, a in _arrays(item, depth + 1):
                yield "[]" + suffix, a


def _base(a):
    while isinstance(a.base, np.ndarray):
        a = a.base
    return a


def inventory():
    """{owner: [bytes, arrays, dtypes]} of the arrays held now, each counted once."""
    seen, out = set(), {}

    def note(owner, value):
        for suffix, a in _arrays(value):
            b = _base(a)
            if b.nbytes < MIN_BYTES or id(b) in seen:
                continue
            seen.add(id(b))
            row = out.setdefault(owner + suffix, [0, 0, set()])
            row[0] += b.nbytes
            row[1] += 1
            row[2].add(str(b.dtype))

    frame = sys._getframe(1)
    while frame is not None:
        for k, v in frame.f_locals.items():
            note(f"frame {frame.f_code.co_name}:{k}", v)
        frame = frame.f_back
    objects = gc.get_objects()
    for o in objects:
        if isinstance(o, types.FunctionType):
            for name, cell in zip(o.__code__.co_freevars, o.__closure__ or ()):
                try:
                    note(f"closure {o.__qualname__}:{name}", cell.cell_contents)
                except ValueError:  # an empty cell
                    pass
        elif not isinstance(o, (type, types.ModuleType)):
            try:
                items = list(vars(o).items())
            except Exception:  # no __dict__, or one that is not a dict
                items = [(k, getattr(o, k)) for k in getattr(type(o), "__slots__", ())
                         if isinstance(k, str) and hasattr(o, k)]
            owner = f"{type(o).__module__.rsplit('.', 1)[-1]}.{type(o).__name__}"
            for k, v in items:
                note(f"{owner}.{k}", v)
    for o in objects:
        if isinstance(o, (list, tuple, dict)):
            note("(other " + type(o).__name__ + ")", o)
    return out


def timeline(free, start, target, points):
    """``--timeline``: the resident set through the one-wave solve's first ``points`` points."""
    import os
    import threading
    import time

    import cnnpath.mna.heap as heap
    from cnnpath.flows.solve import solve_one_wave
    from cnnpath.netlist.maps import from_free

    page = os.sysconf("SC_PAGE_SIZE")

    def resident():
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * page / 1e6

    state = {"point": 0, "peak": 0.0, "at": 0, "shown": 0.0}

    def sample():
        while True:
            r = resident()
            if r > state["peak"]:
                state["peak"], state["at"] = r, state["point"] + 1
            time.sleep(0.02)

    class Stop(Exception):
        pass

    tick = heap.Trimmer.tick

    def counted(self):  # each accepted point of every phase passes the trimmer once
        tick(self)
        state["point"] += 1
        r, k = resident(), state["point"]
        if k % 250 == 0 or r > state["shown"] + 20:
            print(f"point {k}: resident {r:.0f} MB, peak {state['peak']:.0f} MB "
                  f"(point {state['at']})", flush=True)
            state["shown"] = max(state["shown"], r)
        if points and k >= points:
            raise Stop()

    heap.Trimmer.tick = counted
    threading.Thread(target=sample, daemon=True).start()
    t0 = time.perf_counter()
    try:
        res = solve_one_wave(from_free(free, "memory"), [start], target)[0]
        done = f"solved: {len(res.path) - 1} steps in {res.engine['accepted']} wave points"
    except Stop:
        done = f"stopped after {points} points"
    finally:
        heap.Trimmer.tick = tick
    print(f"{done}, {time.perf_counter() - t0:.0f} s; peak {state['peak']:.0f} MB at point "
          f"{state['at']} ({state['peak'] * 1e3 / free.size:.2f} KB per cell)")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=1000)
    ap.add_argument("--points", type=int, default=5)
    ap.add_argument("--top", type=int, default=30)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--timeline", type=int, metavar="POINTS",
                    help="the solve's resident set over its first POINTS points (0: all)")
    args = ap.parse_args()
    n = args.size
    free, start, target, _ = random_map(n, args.seed)
    if args.timeline is not None:
        return timeline(free, start, target, args.timeline)
    import cnnpath.mna.simulator as simulator
    from cnnpath.flows.controller import Chip
    from cnnpath.netlist.errors import SimulationError
    from cnnpath.netlist.maps import from_free

    print(f"{n} x {n} random map, {n * n} cells")
    print(f"imports: {status()}")
    build = simulator.Simulator.__init__

    def init(self, circuit):
        print(f"compiled: {status()}")
        build(self, circuit)
        print(f"system built: {status()}")

    simulator.Simulator.__init__ = init
    chip = Chip(from_free(free, "memory"), [target], reset="ideal")
    simulator.Simulator.__init__ = build
    chip.arm()
    print(f"armed: {status()}")
    chip._stim_on(target)
    try:
        chip.sim.tran(chip.spec.tstep, chip.timeout, tmax=chip.spec.tstep, uic=True,
                      record=False, x0=chip.x, max_points=args.points,
                      crossing_level=chip.vw)
    except SimulationError:  # stopped at --points, as asked
        pass
    print(f"after {args.points} points: {status()}")
    held = inventory()
    total = sum(r[0] for r in held.values())
    print(f"\narrays of at least {MIN_BYTES // 1024} kB: {total / 1e6:.1f} MB, "
          f"{total / (n * n):.0f} B per cell\n")
    print("| MB | B per cell | arrays | dtype | held by |\n|---|---|---|---|---|")
    for owner, (size, count, dtypes) in sorted(held.items(), key=lambda kv: -kv[1][0])[:args.top]:
        print(f"| {size / 1e6:.1f} | {size / (n * n):.0f} | {count} | {','.join(sorted(dtypes))} "
              f"| `{owner}` |")


if __name__ == "__main__":
    main()
