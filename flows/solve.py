"""The path solution algorithm (paper, Fig. 3) on the simulated chip, and its result.

Each iteration: (1) set TC, (2) RC = last winner, (3) stop if RC = TC, (4) program the
couplings from the current map, (5) bias the array, (6) stimulate TC, (7) detect the winner
among RC's neighbours, (8) reset. ``solve`` runs it in one of two modes:

* ``hardware``: one simulated wave per iteration, stopped at the winner's detection;
  obstacles (``frames``) and targets may change from one iteration to the next.
* ``one-wave``: static map and target, so every iteration's wave is the same wave; one wave
  records every cell's first V_W crossing and all winners are read from it with the same
  scan and tie rule (``read_path``). Same path as hardware mode, O(P) simulated time.

No path: when no neighbour of RC switches before the timeout (``Chip.timeout``), the solve
ends after that one iteration with ``reached`` False. When BFS on the map still joins RC to
the target, ``extra["closed_gates"]`` lists the pass gates on that path that grey
differences raised (``couplings.raised_gates``): the couplings that closed it.

Grey maps: ``threshold`` and ``k`` (``maps.resolve``) decide what the chip and BFS see.

Terrain: with ``cost`` (a cost map, netlist/terrain.py) the cells' capacitances are set from
it and the JSON adds ``cost`` (the path's cost) and ``cost_optimum`` (Dijkstra's on the same
weights and neighbours).

Eight neighbours (``neighbours=8``): the array has diagonal gates too and the controller
scans ``SCAN_ORDER_8``; the result adds ``length`` (axis steps + sqrt(2) diagonal steps) and
``optimum_8`` (the shortest such length on the 8-connected graph without corner cutting,
networkx) to the JSON, beside ``bfs_optimum`` (4-neighbour steps).
"""

import math
import time

import numpy as np

from cnnpath.netlist.compile_map import check_neighbours, check_target
from cnnpath.netlist.couplings import (DIAG_RON, K_OPEN, bfs_distances, diagonal_edges,
                                       free_edges, raised_gates)
from cnnpath.netlist.errors import ChoiceError, MapError, SimulationError
from cnnpath.netlist.maps import MapData, resolve
from cnnpath.netlist.terrain import cost_report

from .controller import Chip, Timing, pick_winner, scan_delays, scan_ranks
from .controller import neighbours as scan_cells
from .solve_result import PHASES, Iteration, SolveResult, path_length  # noqa: F401

MODES = ("hardware", "one-wave")
RESETS = ("physical", "ideal")


def parse_coord(text, what, file=None, line=None):
    """``R,C`` -> (r, c); MapError naming ``what`` when malformed."""
    parts = str(text).split(",")
    try:
        r, c = (int(p) for p in parts)
    except ValueError:
        raise MapError(f"malformed {what} {str(text).strip()!r} (expected R,C)",
                       file=file, line=line) from None
    return (r, c)


def as_cell(value, what):
    """A cell given as ``"R,C"`` or a (row, col) pair of integers -> (r, c) of Python ints."""
    if isinstance(value, str):
        return parse_coord(value, what)
    try:
        r, c = value
        if not all(isinstance(x, (int, np.integer)) and not isinstance(x, (bool, np.bool_))
                   for x in (r, c)):
            raise ValueError
    except (TypeError, ValueError):
        raise MapError(f"{what} must be a (row, col) pair of integers, got {value!r}") from None
    return (int(r), int(c))


def check_cell(mapdata, rc, what):
    """Raise MapError unless ``rc`` is a free cell inside ``mapdata`` (``what``: start/target)."""
    try:
        check_target(mapdata, rc)
    except MapError as e:
        raise MapError(what + e.message[len("target"):], file=e.file) from None


def schedule(frames, targets, start):
    """Check the frames and targets; return (frame_of(k), target_of(k)) for iteration k."""
    if not frames:
        raise MapError("no map given")
    if not targets:
        raise MapError("no target given")
    shape = frames[0].shape
    for m in frames[1:]:
        if m.shape != shape:
            raise MapError(f"map is {m.shape[0]}x{m.shape[1]}, the first frame is "
                           f"{shape[0]}x{shape[1]}", file=m.source)
    check_cell(frames[0], start, "start")
    for k in range(max(len(frames), len(targets))):
        check_cell(frames[min(k, len(frames) - 1)], targets[min(k, len(targets) - 1)],
                   "target")

    def frame_of(k):
        return frames[min(k, len(frames) - 1)]

    def target_of(k):
        return tuple(targets[min(k, len(targets) - 1)])

    return frame_of, target_of


def bfs_optimum(mapdata, start, target):
    """4-neighbour shortest path length (steps) over free cells; None when unreachable."""
    d = int(bfs_distances(mapdata.free, target)[start])
    return None if d < 0 else d


def optimum_8(mapdata, start, target):
    """Shortest path length from ``start`` to ``target`` over free cells with 8 neighbours,
    axis steps 1 and diagonal steps sqrt(2), no corner cutting (``couplings.diagonal_edges``),
    by networkx; None when unreachable."""
    import networkx as nx

    w = mapdata.shape[1]
    g = grid_graph(mapdata.free, 8)
    s, t = start[0] * w + start[1], target[0] * w + target[1]
    if s == t:
        return 0.0
    try:
        return float(nx.dijkstra_path_length(g, s, t))
    except (nx.NetworkXNoPath, nx.NodeNotFound):
        return None


def grid_graph(free, neighbours=4):
    """The networkx graph of the free cells (node r * W + c): axis edges of weight 1 and,
    with 8 neighbours, diagonal edges of weight sqrt(2) where no corner is cut."""
    import networkx as nx

    g = nx.Graph()
    i, j = free_edges(free)
    g.add_weighted_edges_from(zip(i.tolist(), j.tolist(), [1.0] * i.size))
    if neighbours == 8:
        i, j = diagonal_edges(free)
        g.add_weighted_edges_from(zip(i.tolist(), j.tolist(), [math.sqrt(2)] * i.size))
    return g


def _optima(mapdata, start, target, n):
    """The ``SolveResult`` keywords of the 8-neighbour optimum ({} with 4 neighbours)."""
    if n != 8:
        return {}
    return {"neighbours": 8, "optimum_8": optimum_8(mapdata, start, target)}


# ----------------------------------------------------------------------------- one wave

def read_path(cross, start, target, period, max_iterations=None, neighbours=4, free=None,
              diag_delay=0.0, tie_window=0.0, t_end=None):
    """Follow winners through a crossing-time grid from ``start`` (scanning ``neighbours``
    4 or 8 cells, diagonals only where ``free`` allows the move and seen ``diag_delay`` late,
    near ties within ``tie_window`` ranked, as the controller scans).

    Returns (path, winners, reached) where winners lists (winner, t_cross, t_decided) per
    iteration; an RC with no crossed neighbour ends the walk (no path), and so does a winner
    the walk has visited before (a loop: each winner depends on RC alone, so the walk would
    repeat the cycle; the path ends with that cell again). ``t_end``: when the recorded wave
    stopped; a decision after it could miss a crossing (SimulationError).
    """
    cross = np.asarray(cross)
    limit = cross.size if max_iterations is None else max_iterations
    rc, path, winners = tuple(start), [tuple(start)], []
    visited = {rc}
    while rc != tuple(target) and len(winners) < limit:
        cells, pos = scan_cells(rc, cross.shape, neighbours, free)
        tc = np.array([cross[c] for c in cells])
        w = pick_winner(tc, period, scan_delays(pos, diag_delay), tie_window,
                        scan_ranks(rc, cells, target, neighbours, tie_window))
        if w is not None and t_end is not None and w[1] > t_end:
            raise SimulationError(f"the winner at {rc[0]},{rc[1]} is decided at {w[1]:.4g} s, "
                                  f"after the recorded wave stopped ({t_end:.4g} s)")
        if w is None:
            winners.append((None, np.nan, np.nan))
            return path, winners, False
        rc = cells[w[0]]
        winners.append((rc, float(tc[w[0]]), w[1]))
        path.append(rc)
        if rc in visited:
            break
        visited.add(rc)
    return path, winners, rc == tuple(target)


def walk_reason(path, winners, reached):
    """The reason a walk read from one wave (``read_path``) stopped short: None when
    ``reached``, else "no path", "loop" (its last cell visited before) or "iteration limit"."""
    if reached:
        return None
    if winners and winners[-1][0] is None:
        return "no path"
    return "loop" if path[-1] in path[:-1] else "iteration limit"


def loop_report(path, first):
    """``{"loop": {...}}`` of a walk that stopped at a cell it had visited: the cell (the
    path's last), the path index of that earlier visit (``first``) and of this one."""
    return {"loop": {"cell": list(path[-1]), "first": int(first), "again": len(path) - 1}}


def solve_one_wave(mapdata, starts, target, params=None, ib=None, reset="ideal",
                   timing=Timing(), max_iterations=None, threshold=None, k=None,
                   mismatch=None, cost=None, neighbours=4, diag_ron=None, gates=None,
                   ron=None, door_gain=None, corner_bias=None):
    """Paths from every start in ``starts`` to ``target`` from one simulated wave (``ron``:
    the axis gates' on-resistance, None: ``R_ON``; the design-space study varies it;
    ``door_gain``: the doors' gate factor, None: the default, netlist/doors.py;
    ``corner_bias``: the bias factor per notch, None: the default, netlist/corners.py).

    Hardware time per iteration: the wave travel and detection of that iteration's winner
    (read from the one wave), the full programming once; with a physical reset the power-up
    arming is simulated, and one reset and re-arm after the wave, charged to every iteration.
    """
    t0 = time.perf_counter()
    mapdata, target, chip = one_wave_chip(mapdata, starts, target, params, ib, reset, timing,
                                          threshold, k, mismatch, cost, neighbours, diag_ron,
                                          gates, ron, door_gain, corner_bias)
    settle0 = chip.arm()
    watch = one_wave_watch(starts, target)
    wave = chip.flood(target, watch) if watch else None
    t_reset = t_settle = 0.0
    if wave is not None and reset == "physical":
        t_reset = chip.reset()
        t_settle = chip.arm()
    out = one_wave_results(chip, mapdata, starts, target, wave, (settle0, t_reset, t_settle),
                           max_iterations, cost)
    wall = time.perf_counter() - t0
    for r in out:
        r.wall_time = wall
    return out


def one_wave_chip(mapdata, starts, target, params=None, ib=None, reset="ideal",
                  timing=Timing(), threshold=None, k=None, mismatch=None, cost=None,
                  neighbours=4, diag_ron=None, gates=None, ron=None, door_gain=None,
                  corner_bias=None, build=True):
    """(resolved map, target, ``Chip``) of a one-wave solve (``solve_one_wave``'s keywords),
    the start and target cells checked; ``build`` as for ``Chip``."""
    target = tuple(target)
    mapdata = resolve(mapdata, threshold, k)
    check_cell(mapdata, target, "target")
    for s in starts:
        check_cell(mapdata, s, "start")
    chip = Chip(mapdata, [target], params, ib, reset, timing, k=_k(k), mismatch=mismatch,
                cost=cost, gates=gates, build=build,
                **_couplings(neighbours, diag_ron, ron, door_gain, corner_bias))
    return mapdata, target, chip


def one_wave_watch(starts, target):
    """The cells whose winners a one-wave solve waits for: the starts but the target."""
    return [tuple(s) for s in starts if tuple(s) != tuple(target)]


def one_wave_results(chip, mapdata, starts, target, wave, settling, max_iterations=None,
                     cost=None):
    """The ``SolveResult`` of each start from the chip's one ``wave`` (None: no start but
    the target); ``settling``: (first arming, reset, re-arming) times (s)."""
    settle0, t_reset, t_settle = settling
    timing = chip.timing
    rows = mapdata.shape[0]
    out = []
    for s in starts:
        s = tuple(s)
        if s == target:
            path, winners, reached = [s], [], True
        else:
            path, winners, reached = read_path(wave.crossings, s, target,
                                               timing.scan_period, max_iterations,
                                               chip.n_neighbours, mapdata.free,
                                               timing.diag_delay, timing.tie_window,
                                               wave.t_end)
        its = []
        for k, (w, tc, det) in enumerate(winners):
            rc = path[k]
            if w is None:
                its.append(Iteration(rc, target, None, wave=chip.timeout))
            else:
                its.append(Iteration(rc, target, w, wave=tc, detection=det - tc))
            it = its[-1]
            it.reset = t_reset
            it.settling = settle0 if k == 0 else t_settle
            if k == 0:
                it.rows_written = rows
                it.programming = rows * timing.t_row
        reason = walk_reason(path, winners, reached)
        loop = loop_report(path, path.index(path[-1])) if reason == "loop" else {}
        out.append(SolveResult(reached, path, its, "one-wave", chip.reset_mode, chip.tp,
                               bfs_optimum(mapdata, s, target), reason,
                               source=mapdata.source, engine=engine_totals(chip),
                               mapdata=mapdata, target=target,
                               extra={**closed_gates(reason, mapdata, path[-1], target, chip),
                                      **cost_report(cost, mapdata.free, path, s, target,
                                                    reached, neighbours=chip.n_neighbours),
                                      **loop},
                               crossings=None if wave is None else wave.crossings,
                               spurious_steps=spurious_steps(its, chip),
                               **_optima(mapdata, s, target, chip.n_neighbours)))
    return out


# ----------------------------------------------------------------------------- hardware

# wall time of a reset and re-arming, in cells of wave travel (python3
# benchmarks/solve_room.py --phases 41,4: 0.132 + 0.032 s against 0.358 s for 36 cells)
RESET_WORK = {"physical": 16.0, "ideal": 1.0}


def _work_left(d, per_reset):
    """Expected work from a cell d steps from the target: waves of d, d-1, ..., 1 cells and a
    reset each (for the progress bar's estimate; waves are O(P^2), eq. 5)."""
    return d * (d + 1) / 2 + per_reset * d if d > 0 else 0.0


def solve_hardware(frames, start, targets, params=None, ib=None, reset="physical",
                   timing=Timing(), progress=None, max_iterations=None, threshold=None, k=None,
                   mismatch=None, cost=None, neighbours=4, diag_ron=None, gates=None,
                   door_gain=None, corner_bias=None):
    """Fig. 3 with one simulated wave per iteration; frame k / target k for iteration k.

    ``progress(done, total, steps)`` after each iteration: work done and expected in all, in
    cells of wave travel (each wave's BFS distance plus ``RESET_WORK``), and steps taken.

    Loop guard: the controller's state at an iteration is RC, the frame it programs and the
    target (their indices, the last repeating); the array is armed to the same rest before
    every wave, so a state seen before would repeat the same waves and winners: the solve
    stops there (``reason`` "loop", before running that iteration)."""
    t0 = time.perf_counter()
    start = tuple(start)
    frames = [resolve(m, threshold, k) for m in frames]
    k_gate = _k(k)  # ``k`` below counts iterations
    frame_of, target_of = schedule(frames, targets, start)
    shape = frames[0].shape
    limit = shape[0] * shape[1] if max_iterations is None else max_iterations
    all_targets = [tuple(t) for t in targets]
    rc, path, its = start, [start], []
    reached, reason = rc == target_of(0), None
    visits, loop = {}, {}  # controller state -> the iteration it was first met
    chip = None
    per_reset, done, distances = RESET_WORK[reset], 0.0, {}
    if gates and gates.get("gates") == "mos" and len(frames) > 1:
        gates = {**gates, "lines": "gate"}  # one program line per gate: re-programmable

    def steps_left(k, cell):
        key = (id(frame_of(k)), target_of(k))
        if key not in distances:
            distances[key] = bfs_distances(frame_of(k).free, target_of(k))
        return max(int(distances[key][cell]), 0)
    while not reached:
        k = len(its)
        tc, m = target_of(k), frame_of(k)
        if rc == tc:
            reached = True
            break
        if k >= limit:
            reason = "iteration limit"
            break
        state = (rc, min(k, len(frames) - 1), min(k, len(targets) - 1))
        if state in visits:
            reason, loop = "loop", loop_report(path, visits[state])
            break
        visits[state] = k
        if chip is None:
            chip = Chip(m, all_targets, params, ib, reset, timing, k=k_gate, mismatch=mismatch,
                        cost=cost, gates=gates,
                        **_couplings(neighbours, diag_ron, None, door_gain, corner_bias))
            rows = shape[0]  # power-up: every row is addressed once
        else:
            rows = chip.program(m)
        it = Iteration(rc, tc, None, rows, rows * timing.t_row)
        it.settling = chip.arm()
        w = chip.wave(tc, rc)
        it.reset = chip.reset()
        its.append(it)
        if w.winner is None:
            it.wave = chip.timeout
            reason = "no path"
            break
        it.winner, it.wave, it.detection = w.winner, w.t_cross, w.t_detect - w.t_cross
        if progress is not None:
            done += max(steps_left(k, rc), 1) + per_reset
            total = done + _work_left(steps_left(k + 1, w.winner), per_reset)
            progress(done, total, len(its))
        rc = w.winner
        path.append(rc)
    final_map, final_target = frame_of(max(len(its) - 1, 0)), target_of(max(len(its) - 1, 0))
    tp = chip.tp if chip is not None else _tp(params, ib)
    return SolveResult(reached, path, its, "hardware", reset, tp,
                       bfs_optimum(final_map, start, final_target), reason,
                       time.perf_counter() - t0, frames[0].source,
                       extra={**closed_gates(reason, final_map, rc, final_target, chip),
                              **cost_report(cost, final_map.free, path, start, final_target,
                                            reached, neighbours=neighbours), **loop},
                       engine=engine_totals(chip),
                       mapdata=final_map, target=final_target,
                       spurious_steps=spurious_steps(its, chip),
                       **_optima(final_map, start, final_target, neighbours))


def _k(k):
    return K_OPEN if k is None else float(k)


def engine_totals(chip):
    """The engine's statistics summed over the solve, with the chip's compile and build wall
    times (``Chip.setup_time``) and, for a chip the ideal reset sets at its DC rest
    (``Chip.rests``), that rest's statistics (``Chip.arming_stats``); {} without a chip."""
    if chip is None:
        return {}
    return {**(chip.sim.totals if chip.sim is not None else {}), **chip.setup_time,
            **(chip.arming_stats if chip.rests else {})}


def spurious_steps(its, chip):
    """Iterations whose winner crossed V_W before the stimulus began (or was above V_W when
    the wave started, crossing time 0): switched by a wave that did not start at the target
    (a cell with no low state fires as the array is armed)."""
    if chip is None:
        return 0
    return sum(1 for it in its if it.winner is not None
               and (it.wave < chip.stim_start or it.wave == 0.0))


def _couplings(neighbours, diag_ron, ron=None, door_gain=None, corner_bias=None):
    """The ``Chip`` keywords of the coupling pattern and the calibrations by the map's walls
    (``diag_ron`` None: ``DIAG_RON``; ``ron`` None: the Chip's default ``R_ON``;
    ``door_gain`` and ``corner_bias`` None: the defaults)."""
    out = {"neighbours": check_neighbours(neighbours),
           "diag_ron": DIAG_RON if diag_ron is None else float(diag_ron),
           "door_gain": door_gain, "corner_bias": corner_bias}
    return out if ron is None else {**out, "ron": float(ron)}


def closed_gates(reason, mapdata, rc, target, chip):
    """``{"closed_gates": [...]}`` when the chip found no path from ``rc`` but BFS on
    ``mapdata`` does: the gates on that path raised by grey differences (may be empty, when
    none is raised and the wave itself failed); ``{}`` otherwise."""
    if reason != "no path" or chip is None:
        return {}
    gates = raised_gates(mapdata, rc, target, chip.ron, chip.k)
    if gates is None:
        return {}
    lead = "m" if chip.spec.gates == "mos" else "r"  # mh/mv: the MOS gates' names
    return {"closed_gates": [{"gate": lead + n[1:], "cells": [list(a), list(b)], "ohms": r}
                             for n, a, b, r in gates]}


def _tp(params, ib):
    from .estimate import default_tp

    return default_tp(ib, params)


def default_mode(frames, targets):
    """The mode when none is asked for: one-wave for a static map and target (the same path
    as hardware mode from one wave, 20 to 60 times faster on the room example,
    docs/controller.md), hardware when the map or the target moves (one wave cannot follow
    them)."""
    return "hardware" if len(frames) > 1 or len(targets) > 1 else "one-wave"


MODE_HELP = ("hardware: one wave per step; one-wave: every step read from one wave, the same "
             "path 20 to 60 times faster on the room example [default: one-wave; hardware "
             "with moving maps or targets, which one wave cannot follow].")


def solve(frames, start, targets, mode=None, params=None, ib=None, reset=None,
          timing=Timing(), progress=None, max_iterations=None, threshold=None, k=None,
          mismatch=None, cost=None, neighbours=4, diag_ron=None, gates=None, door_gain=None,
          corner_bias=None):
    """Solve from ``start`` to ``targets`` (one per iteration, the last repeats) on ``frames``.

    ``mode`` None: ``default_mode`` (one-wave unless the map or the target moves);
    ``reset`` defaults to physical in hardware mode and ideal in one-wave mode; ``threshold``
    and ``k`` choose how grey maps are treated (``maps.resolve``; ``k`` None: ``K_OPEN``);
    ``mismatch`` (a ``netlist.mismatch.Mismatch``) draws one chip's device deviations;
    ``cost`` (a ``netlist.terrain.CostMap`` or array of the map's shape) weights the terrain;
    ``neighbours`` 4 or 8 (diagonal gates of on-resistance ``diag_ron``, None: ``DIAG_RON``);
    ``gates`` the ``CompileSpec`` keywords of MOS pass gates (None: resistors); ``door_gain``
    the doors' gate factor (None: ``compile_map.default_door_gain``, netlist/doors.py);
    ``corner_bias`` the bias factor per notch of a cell (None:
    ``compile_map.default_corner_bias``, netlist/corners.py; 0: I_B everywhere).
    """
    if isinstance(frames, MapData):
        frames = [frames]
    if not isinstance(frames, (list, tuple)) or not all(isinstance(m, MapData) for m in frames):
        raise MapError("frames must be a list of loaded maps (MapData); cnnpath.solve also "
                       "takes file names and arrays")
    start = as_cell(start, "start")
    targets = [as_cell(t, "target") for t in targets]
    if mode is None:
        mode = default_mode(frames, targets)
    if mode not in MODES:
        raise ChoiceError(f"unknown mode {mode!r} (choose from {', '.join(MODES)})")
    if reset is None:
        reset = "physical" if mode == "hardware" else "ideal"
    if reset not in RESETS:
        raise ChoiceError(f"unknown reset {reset!r} (choose from {', '.join(RESETS)})")
    neighbours = check_neighbours(neighbours)
    if diag_ron is not None and not diag_ron > 0:
        raise MapError(f"diag_ron must be positive, got {diag_ron:g}")
    if not timing.scan_period > 0 or not timing.t_row >= 0:
        raise MapError("scan period must be positive and row time not negative")
    if not timing.diag_delay >= 0:
        raise MapError(f"diagonal delay must not be negative, got {timing.diag_delay:g}")
    timing = timing.for_neighbours(neighbours)
    if not timing.tie_window >= 0:
        raise MapError(f"tie window must not be negative, got {timing.tie_window:g}")
    if mode == "hardware":
        return solve_hardware(frames, start, targets, params, ib, reset, timing, progress,
                              max_iterations, threshold, k, mismatch, cost, neighbours,
                              diag_ron, gates, door_gain, corner_bias)
    if len(frames) != 1 or len(targets) != 1:
        raise MapError("one-wave mode needs a static map and a fixed target "
                       "(use --mode hardware with --maps or --targets)")
    frames = [resolve(frames[0], threshold, k)]
    schedule(frames, targets, tuple(start))
    res = solve_one_wave(frames[0], [start], targets[0], params, ib, reset, timing,
                         max_iterations, k=k, mismatch=mismatch, cost=cost,
                         neighbours=neighbours, diag_ron=diag_ron, gates=gates,
                         door_gain=door_gain, corner_bias=corner_bias)[0]
    if progress is not None:
        progress(1.0, 1.0, res.iterations)
    return res
