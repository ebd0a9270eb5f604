"""8-neighbour paths against the door gain (netlist/doors.py) and the diagonal delay.

    python3 benchmarks/door_gain.py [--seed 9001] [--sets 2] [--gains 1,4,8] [--runs 2]
                                    [--delays 0,1n,2n,3n,4n] [--diag-ron 100k] [--workers 2]
                                    [--json FILE]
    python3 benchmarks/door_gain.py --table-from FILE[,FILE...]
    python3 benchmarks/door_gain.py --doors [--seed 9001] [--sets 2]

benchmarks/design_space.py's maps (one per kind and set, sides 24 and 32, map k of set j seed
``--seed`` + 10 j + k, 16 start cells each), 8 neighbours at the default bias (22 uA), one
wave per map, door gain and door run (one-wave mode, tie window ``--window``, default the
controller's), run until every
start's winner is seen with the largest delay; each start's path read from that wave with
every diagonal delay (``solve.read_path``); the diagonal gates at ``--diag-ron`` (default
``DIAG_RON``). Per gain, run and delay: mean and worst excess over
the octile optimum per map kind and over all, and the starts not reached. ``--doors``: how many
doors (netlist/doors.py) the maps have per kind, for door runs 1 to 3.
"""

import argparse
import concurrent.futures as cf
import json
import multiprocessing
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

OLD_WINDOW = 6e-9  # s, the tie window of rows that do not name theirs
KINDS = ("random10", "random20", "random30", "random35", "rooms", "maze", "warehouse", "open")


def one(job):
    """One wave: (name, gain, run) -> rows of (delay, excess or None) per start."""
    name, free, target, starts, gain, run, delays, window, diag_ron = job
    import cnnpath.netlist.doors as doors
    from cnnpath.flows.controller import Timing
    from cnnpath.flows.solve import path_length, read_path, solve_one_wave
    from cnnpath.netlist.maps import from_free

    doors.DOOR_RUN = run  # the compile reads the module's run (default arguments bind late)
    timing = Timing(diag_delay=max(delays), tie_window=window)
    res = solve_one_wave(from_free(free, name), starts, target, timing=timing, neighbours=8,
                         door_gain=gain, diag_ron=diag_ron)
    out = []
    for s, r in zip(starts, res):
        row = []
        for d in delays:
            path, _, reached = read_path(r.crossings, s, target, timing.scan_period,
                                         neighbours=8, free=free, diag_delay=d,
                                         tie_window=timing.tie_window)
            row.append(max(path_length(path) / r.optimum_8 - 1, 0.0) if reached else None)
        out.append(row)
    return name, gain, run, out


def study(seed, sets, gains, runs, delays, workers, window, diag_ron):
    import design_space as ds

    jobs = [(name, free, target, starts, g, run, delays, window, diag_ron)
            for side in (24, 32) for name, free, target, starts in ds.maps(side, seed, 16, sets)
            for g in gains for run in runs]
    ctx = multiprocessing.get_context("spawn")
    with cf.ProcessPoolExecutor(workers, mp_context=ctx) as pool:
        rows = list(pool.map(one, jobs))
    return {"seed": seed, "sets": sets, "gains": gains, "runs": runs, "delays": delays,
            "rows": [{"map": n, "gain": g, "run": r, "window": window, "diag_ron": diag_ron,
                      "excess": e} for n, g, r, e in rows]}


def table(doc):
    from cnnpath.netlist.couplings import DIAG_RON

    for r in doc["rows"]:  # files made before rows named their window: the 6 ns of then
        r.setdefault("window", OLD_WINDOW)
        r.setdefault("diag_ron", DIAG_RON)  # and their diagonal R_on: the default
    windows = sorted({r["window"] for r in doc["rows"]}, reverse=True)
    rons = sorted({r["diag_ron"] for r in doc["rows"]})
    several, by_ron = len(windows) > 1, len(rons) > 1
    print(f"Maps of design_space.py, seeds from {doc['seed']} ({doc['sets']} per kind and "
          "side, sides 24 and 32, 16 starts each); 8 neighbours, 22 uA, one wave per map, "
          "gain and run" + ("" if several else f", tie window {windows[0] * 1e9:g} ns") +
          ".\n")
    print("| door gain | door run | " + ("tie window | " if several else "") +
          ("diagonal R_on | " if by_ron else "") +
          "diagonal delay | " + " | ".join(KINDS) + " | all: mean / worst | not reached |")
    print("|---" * (len(KINDS) + 5 + several + by_ron) + "|")
    for g, run, w, ron, (j, d) in ((g, run, w, ron, jd) for g in doc["gains"]
                                   for run in doc["runs"] for w in windows for ron in rons
                                   for jd in enumerate(doc["delays"])):
        rows = [r for r in doc["rows"]
                if (r["gain"], r["run"], r["window"], r["diag_ron"]) == (g, run, w, ron)]
        if not rows:
            continue
        cells, every, lost = [], [], 0
        for kind in KINDS:
            ex = [e[j] for r in rows if r["map"].split("-")[0] == kind for e in r["excess"]]
            ok = [v for v in ex if v is not None]
            lost += len(ex) - len(ok)
            every += ok
            cells.append(f"{100 * np.mean(ok):.2f} / {100 * max(ok):.1f}" if ok else "-")
        print(f"| {g:g} | {run} | " + (f"{w * 1e9:g} ns | " if several else "") +
              (f"{ron / 1e3:g} kOhm | " if by_ron else "") + f"{d * 1e9:g} ns | " +
              " | ".join(cells) +
              f" | {100 * np.mean(every):.2f} % / {100 * max(every):.1f} % | {lost} |")


def count_doors(seed, sets):
    import design_space as ds

    from cnnpath.netlist.doors import doors

    print(f"Doors per map (netlist/doors.py), maps of design_space.py, seeds from {seed}, "
          f"{sets} per kind and side, sides 24 and 32.\n")
    print("| door run | " + " | ".join(KINDS) + " |")
    print("|---" * (len(KINDS) + 1) + "|")
    found = [(name.split("-")[0], free) for side in (24, 32)
             for name, free, _, _ in ds.maps(side, seed, 1, sets)]
    for run in (1, 2, 3):
        per = [np.mean([sum(int(m.sum()) for m in doors(f, run)) for k, f in found if k == kind])
               for kind in KINDS]
        print(f"| {run} | " + " | ".join(f"{v:.1f}" for v in per) + " |")


def main():
    from cnnpath.flows.controller import default_tie_window
    from cnnpath.netlist.couplings import DIAG_RON
    from cnnpath.netlist.units import parse_value

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=9001)
    ap.add_argument("--sets", type=int, default=2)
    ap.add_argument("--gains", default="1,4,8")
    ap.add_argument("--runs", default="2", help="door runs (obstacle cells each way)")
    ap.add_argument("--delays", default="0,1n,2n,3n,4n")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--window", default=None, help="tie window (s; default the controller's)")
    ap.add_argument("--diag-ron", default=None, help="diagonal on-resistance (Ohm; default "
                    "the compiler's)")
    ap.add_argument("--json", help="keep the rows here")
    ap.add_argument("--doors", action="store_true", help="count the maps' doors, run nothing")
    ap.add_argument("--table-from", help="print the table of --json files (FILE,FILE...: "
                    "their rows together, the same maps and delays)")
    a = ap.parse_args()
    if a.doors:
        return count_doors(a.seed, a.sets)
    if a.table_from:
        docs = [json.loads(Path(f).read_text()) for f in a.table_from.split(",")]
        doc = {**docs[0], "rows": [r for d in docs for r in d["rows"]],
               "gains": sorted({g for d in docs for g in d["gains"]}),
               "runs": sorted({r for d in docs for r in d["runs"]})}
    else:
        doc = study(a.seed, a.sets, [float(v) for v in a.gains.split(",")],
                    [int(v) for v in a.runs.split(",")],
                    [parse_value(v) for v in a.delays.split(",")], a.workers,
                    default_tie_window(8) if a.window is None else parse_value(a.window),
                    DIAG_RON if a.diag_ron is None else float(parse_value(a.diag_ron)))
        if a.json:
            Path(a.json).write_text(json.dumps(doc) + "\n")
    table(doc)


if __name__ == "__main__":
    main()
