"""Run Moving AI scenario instances on the simulated chip and on a software planner.

``select`` picks a scenario file's instances (all, every K-th, or K spread evenly);
``find_map`` finds the map a scenario names; ``run_instance`` is the Dask task (one chip
solve and one A* search on the same instance); ``run_bench`` records the instances not yet in
the results file, through the sweep's ``run_tasks``. Instances on maps whose larger side
exceeds ``max_side`` are recorded as ``too-large`` without running.
"""

import hashlib
import json
import math
import time
from pathlib import Path

from cnnpath.version import __version__
from cnnpath.netlist.errors import CnnpathError
from cnnpath.netlist.maps import from_free, load_map
from cnnpath.netlist.scen import ScenError, check_fits, read_scen

from .bench_db import BenchDB
from .outcomes import outcome
from .solve import grid_graph, path_length
from .sweep_run import check_scheduler, run_tasks

PLANNER = {4: "networkx A* (Manhattan heuristic, 4 neighbours)",
           8: "networkx A* (octile heuristic, 8 neighbours, no corner cutting)"}
PLANNER_REPEATS = 3  # searches per instance; the planner's time is the least


def select(instances, every=None, count=None):
    """All ``instances``, every ``every``-th (the first, the K+1-th, ...), or ``count`` of
    them spread evenly over the file (its buckets run from short to long)."""
    if every:
        return instances[::every]
    if count and count < len(instances):
        n = len(instances)
        return [instances[(k * n) // count] for k in range(count)]
    return list(instances)


def find_map(name, scen_path, maps_dir=None):
    """The map file a scenario names: beside the scenario, then in ``maps_dir``, each by the
    name as written and by its last part; ScenError when none exists."""
    places = [Path(scen_path).parent] + ([Path(maps_dir)] if maps_dir else [])
    for base in places:
        for cand in (base / name, base / Path(name.replace("\\", "/")).name):
            if cand.is_file():
                return cand
    where = "beside the scenario" + (f" or in {maps_dir}" if maps_dir else
                                     " (give --maps-dir DIR)")
    raise ScenError(f"map {name} not found {where}", file=str(scen_path))


def load_instances(scen_paths, every=None, count=None, maps_dir=None):
    """(rows, maps): one row dict per selected instance (its scenario fields) and the loaded
    maps by (scenario, map name); every instance checked against its map."""
    rows, maps, files = [], {}, {}
    for scen in scen_paths:
        scen = str(scen)
        for inst in select(read_scen(scen), every, count):
            key = (scen, inst.map)
            if key not in maps:
                path = find_map(inst.map, scen, maps_dir)
                if path not in files:
                    files[path] = load_map(path)
                maps[key] = files[path]
            check_fits(inst, maps[key], scen)
            rows.append(dict(scen=scen, map=inst.map, index=inst.index, bucket=inst.bucket,
                             start_row=inst.start[0], start_col=inst.start[1],
                             target_row=inst.goal[0], target_col=inst.goal[1],
                             height=inst.height, width=inst.width,
                             scen_optimal=inst.optimal))
    return rows, maps


def too_large(row, max_side):
    """True when the instance's map has a side longer than ``max_side`` (None: no limit)."""
    return bool(max_side) and max(row["height"], row["width"]) > max_side


def options_digest(options):
    """The digest naming a set of chip options (a results file holds one set)."""
    text = json.dumps(options, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def empty_result(row, **values):
    """``row`` with every result column None (reached 0), then ``values``."""
    out = dict(row, optimal=None, length=None, steps=None, excess=None, reached=0,
               outcome=None, chip_time=None, planner_time=None, wall_time=0.0, error=None,
               path=None, version=__version__)
    out.update(values)
    return out


def plan(free, start, target, neighbours, path=False):
    """(length, seconds): the software planner's shortest length (None when unreachable) and
    its wall time, A* from networkx on the grid graph (built beforehand, not timed; the
    least of ``PLANNER_REPEATS`` searches); with ``path`` (cells, length, seconds), the cells
    start first (None when unreachable)."""
    import networkx as nx

    w = free.shape[1]
    g = grid_graph(free, neighbours)
    s, t = start[0] * w + start[1], target[0] * w + target[1]

    def h(a, b):
        dr, dc = abs(a // w - b // w), abs(a % w - b % w)
        if neighbours == 8:
            return max(dr, dc) + (math.sqrt(2) - 1) * min(dr, dc)
        return dr + dc

    seconds = math.inf
    for _ in range(PLANNER_REPEATS):
        t0 = time.perf_counter()
        try:
            nodes = [s] if s == t else nx.astar_path(g, s, t, heuristic=h)
        except (nx.NetworkXNoPath, nx.NodeNotFound):
            nodes = None
        seconds = min(seconds, time.perf_counter() - t0)
    cells = None if nodes is None else [(v // w, v % w) for v in nodes]
    length = None if cells is None else path_length(cells)
    return (cells, length, seconds) if path else (length, seconds)


def run_instance(row, free, options):
    """One instance's result row: the chip's solve with ``options`` (the solve keywords) and
    the software planner's; a failure is recorded, never raised."""
    from .controller import Timing
    from .solve import solve

    t0 = time.perf_counter()
    out = empty_result(row)
    start, target = (row["start_row"], row["start_col"]), (row["target_row"], row["target_col"])
    n = options["neighbours"]
    try:
        mapdata = from_free(free, row["map"])
        mismatch = options["mismatch"]
        if mismatch is not None:
            from cnnpath.netlist.mismatch import Mismatch

            mismatch = Mismatch(**mismatch)
        res = solve([mapdata], start, [target], mode=options["mode"], params=options["params"],
                    ib=options["ib"], reset=options["reset"],
                    timing=Timing(**options["timing"]), mismatch=mismatch, neighbours=n,
                    diag_ron=options["diag_ron"], gates=options["gates"] or None,
                    door_gain=options.get("door_gain"),
                    corner_bias=options.get("corner_bias"))
        planned, out["planner_time"] = plan(mapdata.free, start, target, n)
        optimal = res.bfs_optimum if n == 4 else row["scen_optimal"]
        out.update(optimal=optimal, length=res.length, steps=res.steps,
                   reached=int(res.reached), chip_time=float(res.hardware_time["total"]),
                   path=json.dumps([list(p) for p in res.path]))
        if res.reached and optimal:
            out["excess"] = res.length / optimal - 1
        elif res.reached:
            out["excess"] = 0.0 if res.length == 0 else None
        if n == 8 and (planned is None or abs(planned - optimal) > 1e-6 * max(optimal, 1)):
            out["error"] = (f"the scenario's optimum {optimal:.6f} is not A*'s "
                            f"{'no path' if planned is None else f'{planned:.6f}'} on this "
                            "map (the map or the conventions differ)")
        out["outcome"] = outcome(res.reached, res.reason, res.length, optimal, out["error"],
                                 spurious=res.spurious_steps > 0)
        if out["outcome"] == "optimal":
            out["excess"] = 0.0  # within the optimum's rounding (8 decimals in a scenario)
        if not res.reached and out["error"] is None:
            out["error"] = res.reason
    except CnnpathError as e:
        out.update(error=str(e), outcome="error")
    except Exception as e:  # noqa: BLE001 - one failing instance must not stop the bench
        out.update(error=f"{type(e).__name__}: {e}", outcome="error")
    out["wall_time"] = time.perf_counter() - t0
    return out


def run_bench(scen_paths, db_path, options, every=None, count=None, maps_dir=None,
              max_side=None, workers=None, scheduler=None, client=None, progress=None,
              say=print):
    """Run every selected instance not yet in the results file; return (run, total,
    too_large) counts. ``options``: plain solve keywords (``mode``, ``neighbours``, ``ib``,
    ``params``, ``reset``, ``timing``, ``mismatch``, ``diag_ron``, ``gates``, with 8
    neighbours ``door_gain``, with 4 ``corner_bias``; absent: the defaults)."""
    rows, maps = load_instances(scen_paths, every, count, maps_dir)
    if client is None and scheduler:
        check_scheduler(scheduler)  # a bad address is refused before the file is made
    db = BenchDB(db_path, options_digest(options), version=__version__)
    try:
        db.set_meta({"options": json.dumps(options, sort_keys=True, default=repr),
                     "planner": PLANNER[options["neighbours"]],
                     **{f"map:{name}": str(Path(maps[(scen, name)].source).resolve())
                        for scen, name in maps}})
        db.forget_too_large()  # nothing measured: this run's --max-side decides again
        done = db.done()
        todo = [r for r in rows if (r["scen"], r["index"]) not in done]
        large = [r for r in todo if too_large(r, max_side)]
        db.add([empty_result(r, outcome="too-large") for r in large])
        jobs = [(r, maps[(r["scen"], r["map"])].free, options) for r in todo
                if not too_large(r, max_side)]
        ran = run_tasks(run_instance, jobs, db, workers, scheduler, client, progress,
                        say) if jobs else 0
        return ran, len(rows), sum(1 for r in rows if too_large(r, max_side))
    finally:
        db.close()
