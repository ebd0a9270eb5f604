"""The chip's controller (paper, sec. 4-5): addressing, bias gating, stimulus, winner scan, timing.

``Chip`` holds one compiled array circuit (one ``mna.Simulator``) for the whole solve and does
what the peripheral hardware does, in simulated time:

* ``program(mapdata)``: row/column addressing of the pass gates. Row ``r`` is one row select
  plus the column data of that row's bias sources (the corner bias of the map's obstacle
  corners, netlist/corners.py) and gates (``rh<r>_*`` and ``rv<r>_*``, and with 8
  neighbours the diagonal gates ``rd<r>_*`` and ``ra<r>_*`` of the 2x2 blocks whose top row is
  ``r``); only rows whose data changed are written, each costing ``Timing.t_row``. MOS gates
  compiled with one program line per gate (``lines="gate"``) are re-programmed by their
  lines' source values, the gates of row ``r`` (``mh``, ``mv``, ``md``, ``ma``) together.
* ``arm()`` / ``reset()``: bias gating. Physical: I_B is switched off until every cell is at or
  below V_L (``reset``), then on until every cell is within ``SETTLE_TOL`` of V_L (``arm``),
  both simulated. Ideal: the array is set at its armed rest at no cost.
  A mismatched chip's coupled cells, and those of a chip with the corner bias (each cell's
  V_L at its own bias), rest near, not at, their own V_L: the physical arming ends when
  every cell is within ``SETTLE_TOL`` of V_L or moves slower than ``SETTLE_TOL`` per time
  constant of J's first segment (``Rest``). A cell a draw left without a low state
  (``self_firing``) has J's peak in place of V_L (``CellArrays``): it is reset below it and,
  armed, either its neighbours hold it down or it fires and launches a wave of its own;
  arming runs until the array is at rest, that wave included. The ideal reset sets a uniform
  chip's cells at V_L, its exact rest; a non-uniform chip whose cells all have a low state at
  its exact rest, the DC operating point next to every cell's own V_L (``rest_state``);
  a chip with a cell without a low state (or whose DC rest is not found) at its cells' own
  V_L (the peak for those cells), from where the same arming runs until every cell has
  stopped moving, charged as settling.
* ``wave(target, rc)``: the current pulse at the target starts the trigger wave; the four
  (or eight) neighbours of RC are scanned (``Scanner``) and the engine stops at the winner's
  detection.
* ``flood(target, watch)``: one wave with every cell's first V_W crossing (one-wave mode).

The winner scan: at every scan instant k * ``scan_period`` the neighbours of RC that are free
in the programmed map are read in ``SCAN_ORDER`` (north, east, south, west), with 8
neighbours in ``SCAN_ORDER_8`` (those four, then north-east, south-east, south-west,
north-west); the first one that has reached V_W is
the winner, and a diagonal winner moves the robot diagonally. A diagonal neighbour is scanned
only where the move is allowed, its 2x2 block all free in the programmed map (no corner
cutting): across a blocked corner the wave reaches that cell by another way, and its crossing
says nothing about the move. A diagonal neighbour's crossing is seen ``Timing.diag_delay``
later than an axis neighbour's: a diagonal wins only when it crossed that much before the axis
neighbours. Near an axis direction the diagonal neighbours cross barely later than the axis
one, and without the delay small distortions of the front by nearby obstacles make the robot
zigzag (docs/diagonal.md).
Near ties (docs/path-quality.md): the controller waits ``Timing.tie_window`` (default 6 ns,
3 ns with 8 neighbours: ``default_tie_window``) after the first detection; among the
neighbours seen by then it takes the move that keeps the path shortest for the target it
knows, step length plus the free-space distance left (Manhattan with 4 neighbours, octile
with 8: ``move_ranks``), then the earliest seen, then the scan order. A
front's arrival time is not the path length (fronts slow leaving gaps and bending round
corners), and within a few ns it cannot tell two moves apart; the target's position can.
A cell's crossing time is its first upward crossing of V_W, linearly interpolated between
accepted time points exactly as the engine's ``crossing_level`` does, so hardware mode and
one-wave mode read the same numbers. ``detection_instants`` gives the scan instant at which a
crossing is seen; ``pick_winner`` applies the window, the ranks and the tie order.
"""

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from cnnpath.netlist import mos_gates
from cnnpath.netlist.blocks import GridCells, GridNames
from cnnpath.netlist.compile_map import (axis_gates, compile_circuit, diagonal_gates,
                                         estimate_tp, make_spec)
from cnnpath.netlist.corners import bias_scale
from cnnpath.netlist.couplings import DIAG_RON, K_OPEN, R_ON
from cnnpath.netlist.errors import CnnpathError, SimulationError
from cnnpath.netlist.model import GROUND, Element


SCAN_ORDER = ((-1, 0), (0, 1), (1, 0), (0, -1))  # N, E, S, W: the fixed tie order
# N, E, S, W, then NE, SE, SW, NW: on a tie an axis move wins (docs/diagonal.md)
SCAN_ORDER_8 = SCAN_ORDER + ((-1, 1), (1, 1), (1, -1), (-1, -1))
SQRT2 = math.sqrt(2.0)
SCAN_PERIOD = 1e-9  # s, one scan of the four neighbours (well under t_p ~ 17 ns)
T_ROW = 10e-9  # s, one row select + column data write
DIAG_DELAY = 2.5e-9  # s, a diagonal crossing is seen this much later (docs/path-quality.md)
DIAG_DELAY_4 = 3e-9  # s, recorded by 4-neighbour bench runs given none (bench.run_cmd)
TIE_WINDOW = 6e-9  # s, near ties: neighbours seen this long after the first are ranked
TIE_WINDOW_8 = 3e-9  # s, the same with 8 neighbours (docs/path-quality.md, "A shorter window")
SETTLE_TOL = 1e-6  # V, armed when every cell is within this of V_L
PHASE_TMAX = 20e-9  # s, largest step while the bias is switched (smooth relaxation)
PHASE_TSTOP = 20e-6  # s, a reset or arming that takes longer is a failure
QUIET_RATE = 1e4  # V/s: no cell moving faster than this = the wave has died out
TIMEOUT_FACTOR = 1.5  # timeout = stimulus end + this * N*M * t_p (no path)


@dataclass(frozen=True)
class Timing:
    """Controller time parameters (s)."""

    t_row: float = T_ROW
    scan_period: float = SCAN_PERIOD
    diag_delay: float = DIAG_DELAY  # 8 neighbours only
    tie_window: float | None = None  # near ties are ranked by ``move_ranks``; None: the default

    def for_neighbours(self, n):
        """This timing with a tie window of None replaced by the default of ``n`` neighbours
        (``default_tie_window``)."""
        return self if self.tie_window is not None else replace(
            self, tie_window=default_tie_window(n))


def default_tie_window(n):
    """The tie window when none is given: ``TIE_WINDOW_8`` with 8 neighbours, else
    ``TIE_WINDOW``."""
    return TIE_WINDOW_8 if n == 8 else TIE_WINDOW


def scan_order(n=4):
    """The scan (tie) order of ``n`` neighbours: SCAN_ORDER or SCAN_ORDER_8."""
    return SCAN_ORDER_8 if n == 8 else SCAN_ORDER


def neighbours(rc, shape, n=4, free=None):
    """(r, c) of the in-array neighbours of ``rc`` in the scan order of ``n`` neighbours
    (``scan_order``), and their order positions; with ``free`` (the programmed map's free
    cells) only free neighbours, a diagonal one only where its 2x2 block with ``rc`` is all
    free. The controller masks obstacles because it holds the map it programmed: an
    obstacle cell that sits high (a mismatched cell with no low state) is never a winner."""
    h, w = shape
    cells, pos = [], []
    for k, (dr, dc) in enumerate(scan_order(n)):
        r, c = rc[0] + dr, rc[1] + dc
        if not (0 <= r < h and 0 <= c < w) or (free is not None and not free[r, c]):
            continue
        if dr and dc and free is not None and not (
                free[rc[0], c] and free[r, rc[1]] and free[rc[0], rc[1]]):
            continue
        cells.append((r, c))
        pos.append(k)
    return cells, pos


def scan_delays(pos, delay):
    """Per scanned neighbour (order positions ``pos``), the delay (s) before its crossing is
    seen: ``delay`` for the diagonals of SCAN_ORDER_8, 0 for axis neighbours; None when no
    neighbour is delayed."""
    d = np.where(np.asarray(pos) >= len(SCAN_ORDER), float(delay), 0.0)
    return d if d.any() else None


def detection_instants(cross, period, delay=None):
    """Scan instant (s) at which each crossing time is first seen (``delay`` added first, per
    entry, when given); inf where never crossed."""
    cross = np.asarray(cross, dtype=float)
    if delay is not None:
        cross = cross + delay
    out = np.full(cross.shape, np.inf)
    ok = np.isfinite(cross)
    out[ok] = np.ceil(cross[ok] / period) * period
    return out


def move_ranks(rc, cells, target, n=4):
    """Per neighbour cell of ``rc``, the length of the move to it (1, or sqrt 2 diagonally)
    plus its free-space distance to ``target``: Manhattan with ``n`` = 4 neighbours, octile
    (max + (sqrt 2 - 1) min of the offsets) with 8."""
    c = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    step = np.where((c != np.asarray(rc)).all(axis=1), SQRT2, 1.0)
    d = np.abs(c - np.asarray(target))
    lo, hi = d.min(axis=1), d.max(axis=1)
    return step + hi + (SQRT2 - 1.0 if n == 8 else 1.0) * lo


def scan_ranks(rc, cells, target, n, window):
    """``move_ranks`` when near ties are ranked (``window`` > 0), else None (first seen wins)."""
    return move_ranks(rc, cells, target, n) if window > 0 else None


def pick_winner(cross, period, delay=None, window=0.0, ranks=None):
    """(index, decision instant) of the winner among crossings listed in scan order, or None
    (``delay``: per-entry delays, ``scan_delays``). Without ``ranks`` the first seen wins, at
    its detection instant. With ``ranks`` (``move_ranks``) the controller decides ``window``
    after the first detection (rounded up to a scan instant) among the neighbours seen by
    then: least rank, then earliest seen, then scan order."""
    det = detection_instants(cross, period, delay)
    k = int(np.argmin(det)) if det.size else 0
    if not det.size or not np.isfinite(det[k]):
        return None
    if ranks is None:
        return k, float(det[k])
    decide = decision_instant(det[k], period, window)
    seen = np.flatnonzero(det <= decide)
    key = np.lexsort((seen, det[seen], np.round(np.asarray(ranks)[seen], 9)))
    return int(seen[key[0]]), decide


def decision_instant(first, period, window):
    """The scan instant ``window`` after the first detection ``first`` (rounded up)."""
    if not window > 0:
        return float(first)
    return float(np.ceil((first + window) / period * (1 - 1e-12)) * period)


class Scanner:
    """Track first V_W crossings of a few nodes from accepted points, as the engine does."""

    def __init__(self, idx, x0, level):
        self.idx = np.asarray(idx, dtype=np.int64)
        self.level = float(level)
        self.cross = np.full(self.idx.size, np.nan)
        self.t = 0.0
        self.v = np.asarray(x0, dtype=float)[self.idx]
        self.cross[~(self.v < self.level)] = 0.0
        self.crossed = bool(np.isfinite(self.cross).any())  # some crossing recorded

    def update(self, t, v):
        """Take the accepted point (t, v); v is the full node-voltage vector."""
        b = v[self.idx]
        if b.max() >= self.level:
            hit = np.flatnonzero(np.isnan(self.cross) & (b >= self.level))
            if len(hit):
                a, bb = self.v[hit], b[hit]
                frac = np.where(bb > a, (self.level - a) / np.where(bb > a, bb - a, 1.0), 1.0)
                self.cross[hit] = self.t + np.clip(frac, 0.0, 1.0) * (t - self.t)
                self.crossed = True
        self.t, self.v = t, b


class Quiet:
    """True once no node moves faster than QUIET_RATE after ``t_min`` (the wave is over).

    The node that moved fastest at the last full comparison is looked at first: while it
    still moves faster than the rate, the wave is not over and the other nodes are not read
    (a switching cell keeps that up for several steps)."""

    def __init__(self, x0, t_min, rate=QUIET_RATE):
        self.t, self.v, self.t_min, self.rate = 0.0, np.asarray(x0, dtype=float), t_min, rate
        self._fast = None

    def update(self, t, v):
        dt = t - self.t
        still = False
        if t > self.t_min and dt > 0:
            limit = self.rate * dt
            k = self._fast
            if k is None or abs(v[k] - self.v[k]) <= limit:
                d = np.abs(v - self.v)
                k = self._fast = int(np.argmax(d))
                still = d[k] <= limit
        self.t, self.v = t, v  # the engine never changes an accepted point's vector
        return bool(still)


class Rest:
    """True once every cell is within ``tol`` of ``vl`` or moves slower than ``tol`` per
    ``tau`` (s) between accepted points: the array has come to rest. ``near`` False: only
    moving slower counts (a state set at ``vl`` is not yet at rest)."""

    def __init__(self, x0, cells, vl, tol, tau, near=True):
        self.cells, self.vl, self.tol, self.tau, self.near = cells, vl, tol, tau, near
        self.t, self.v = 0.0, np.asarray(x0, dtype=float)[cells]

    def update(self, t, v):
        b = v[self.cells]
        done = np.abs(b - self.v) * self.tau <= self.tol * (t - self.t)
        if self.near:
            done |= np.abs(b - self.vl) <= self.tol
        self.t, self.v = t, b
        return bool(np.all(done))


def dc_rest(sim, x0):
    """(x, stats, wall time s) of ``sim.rest(x0)`` (``Simulator.rest``), x None and stats {}
    when it does not converge: what ``Chip.take_rest`` takes."""
    t0 = time.perf_counter()
    try:
        x, stats = sim.rest(x0)
    except SimulationError:
        x, stats = None, {}
    return x, stats, time.perf_counter() - t0


@dataclass
class Wave:
    """One stimulated wave: the winner (or None), its crossing and detection times (s)."""

    winner: tuple | None
    t_cross: float
    t_detect: float
    t_end: float
    final: np.ndarray
    crossings: np.ndarray | None = None  # (H, W) first V_W crossing, nan = never (flood)
    stats: dict | None = None


class Chip:
    """One compiled array for a solve: program couplings, gate the bias, run waves."""

    def __init__(self, mapdata, targets, params=None, ib=None, reset="physical",
                 timing=Timing(), ron=R_ON, k=K_OPEN, mismatch=None, cost=None,
                 neighbours=4, diag_ron=DIAG_RON, gates=None, door_gain=None, corner_bias=None,
                 build=True):
        """``build`` False: the circuit is compiled (``circuit``) but no system is built
        (``sim`` None; ``flows.batch`` runs several such chips as one system)."""
        from cnnpath.mna import Simulator

        if reset not in ("physical", "ideal"):
            raise ValueError(f"reset must be 'physical' or 'ideal', not {reset!r}")
        targets = list(dict.fromkeys((int(r), int(c)) for r, c in targets))
        t0 = time.perf_counter()
        self.spec = make_spec(mapdata, targets[0], params, ib=ib, ron=ron, k=k,
                              mismatch=mismatch, cost=cost, neighbours=neighbours,
                              diag_ron=diag_ron, door_gain=door_gain, corner_bias=corner_bias,
                              **(gates or {}))
        self.n_neighbours = self.spec.neighbours
        circuit = compile_circuit(mapdata, self.spec)
        cells = self.spec.cells(mapdata.free)
        self.stim = {targets[0]: "istim"}
        extra = []
        for r, c in targets[1:]:
            name = f"istim{r}_{c}"
            self.stim[(r, c)] = name
            extra.append(Element(name, "I", (GROUND, f"n{r}_{c}"), 0.0))
        circuit = replace(circuit, elements=circuit.elements + tuple(extra))
        t1 = time.perf_counter()
        self.circuit = circuit
        self.sim = Simulator(circuit) if build else None
        # wall time (s) of the chip's compile and its system build (a sweep's overheads)
        self.setup_time = {"compile_time": t1 - t0, "build_time": time.perf_counter() - t1}
        self.shape = mapdata.shape
        h, w = self.shape
        if build:
            self.nodes = self.sim.node_indices(GridCells.every(GridNames("n{}_{}", (h, w))))
            self.n_nodes = len(self.sim.nodes)
        else:  # the cells are the circuit's first nodes, row by row (compile_circuit)
            self.nodes, self.n_nodes = np.arange(h * w), h * w
        self.nodes = self.nodes.reshape(h, w)
        self.bias = GridCells.every(GridNames("i.x{}_{}.ib", (h, w)))
        self.reset_mode = reset
        self.timing = timing.for_neighbours(self.n_neighbours)
        self.ron, self.k = ron, k
        self._set_cells(cells)
        # the slowest time constant of J's first segment (a mismatched chip's rest test)
        p = self.spec.params
        self.tau = p.c_i * p.j_v[1] / (p.j_i[1] * float(np.min(cells.j_scale)))
        self.vw = self.spec.params.vw
        self.tp = estimate_tp(self.spec.params, self.spec.ib)
        q = self.spec.pulse
        self.stim_start = q.td  # no crossing of the target's wave comes before it
        self.stim_end = q.td + q.tr + q.pw + q.tf
        self.timeout = self.stim_end + TIMEOUT_FACTOR * h * w * self.tp
        self.names_h = GridNames("rh{}_{}", (h, w - 1))
        self.names_v = GridNames("rv{}_{}", (h - 1, w))
        self.rh, self.rv = axis_gates(mapdata, self.spec, cells)
        self.names_d = tuple(GridNames(f, (h - 1, w - 1)) for f in ("rd{}_{}", "ra{}_{}"))
        self.diag = diagonal_gates(mapdata, self.spec, cells)
        self.free = mapdata.free  # the programmed map, for the allowed diagonal moves
        if self.spec.gates == "mos":
            self.mos = mos_gates.program_arrays(mapdata, self.spec, cells)
        self.x = None
        # the ideal reset's DC rests (``take_rest``): found, or not (the arming simulated)
        self.arming_stats = {"rests_exact": 0, "rests_simulated": 0,
                             "rest_newton_iterations": 0, "rest_sweeps": 0, "rest_time": 0.0}
        if build:
            self._stim_off()

    def _set_cells(self, cells):
        """Take ``cells`` (``CellArrays``): each cell's bias and resting state, one value or
        per cell (flat) with mismatch or the corner bias."""
        self.cells, self.uniform = cells, cells.uniform
        self.ib = self.spec.ib if cells.uniform else cells.ib.ravel()
        self.vl = self.spec.vl if cells.uniform else cells.vl.ravel()  # the armed state
        self.fires = cells.self_firing  # cells with no low state, or None

    # ---------------------------------------------------------------- addressing
    def program(self, mapdata):
        """Re-address the rows whose gate values or (corner) biases differ from
        ``mapdata``'s; return rows written."""
        if mapdata.shape != self.shape:
            raise ValueError(f"map is {mapdata.shape}, the array is {self.shape}")
        changed = self._program_bias(mapdata)
        if self.spec.gates == "mos":
            return self._program_mos(mapdata, changed)
        rh, rv = axis_gates(mapdata, self.spec, self.cells)
        h = self.shape[0]
        changed |= (rh != self.rh).any(axis=1)
        changed[:h - 1] |= (rv != self.rv).any(axis=1)
        diag = diagonal_gates(mapdata, self.spec, self.cells)
        if diag is not None:
            changed[:h - 1] |= ((diag[0] != self.diag[0]) | (diag[1] != self.diag[1])).any(axis=1)
        rows = np.flatnonzero(changed)
        if rows.size:
            lower = rows[rows < h - 1]
            names = [GridCells.of_rows(self.names_h, rows),
                     GridCells.of_rows(self.names_v, lower)]
            values = [rh[rows].ravel(), rv[lower].ravel()]
            if diag is not None:
                names += [GridCells.of_rows(g, lower) for g in self.names_d]
                values += [diag[0][lower].ravel(), diag[1][lower].ravel()]
            self.sim.set_resistances(names, np.concatenate(values))
            self.rh, self.rv, self.diag = rh, rv, diag
        self.free = mapdata.free
        return int(rows.size)

    def _program_bias(self, mapdata):
        """Set the corner bias of ``mapdata`` (netlist/corners.py) where it differs from the
        programmed one; return the (H,) bool rows whose bias changed."""
        changed = np.zeros(self.shape[0], bool)
        scale = bias_scale(mapdata.free, self.spec.corner_bias)
        old = self.cells.bias_scale
        if scale is None and old is None or (scale is not None and old is not None
                                             and np.array_equal(scale, old)):
            return changed
        cells = self.spec.cells(mapdata.free)
        changed |= (np.asarray(cells.ib) != np.asarray(self.cells.ib)).any(axis=1)
        self._set_cells(cells)
        if self.sim is not None:
            self._bias(True)
        return changed

    def _program_mos(self, mapdata, changed):
        """MOS gates: set the program-line source of every gate that changed (its own line,
        ``lines="gate"``: the circuit keeps its structure); return the rows written, those of
        ``changed`` (bias rows) too."""
        new = mos_gates.program_arrays(mapdata, self.spec, self.cells)
        for (prefix, length, volts), (_, length0, volts0) in zip(new, self.mos):
            diff = volts != volts0
            if (length != length0).any() or (diff.any() and self.spec.lines != "gate"):
                raise CnnpathError("this MOS array has shared program lines and cannot be "
                                   "re-programmed (compile it with lines='gate')")
            changed[:diff.shape[0]] |= diff.any(axis=1)
            for r, c in zip(*np.nonzero(diff)):
                src, node = mos_gates.line_of(prefix, r, c)
                self.sim.set_source(src, dc=float(volts[r, c]))
                if self.x is not None:  # the line is a source: its node follows at once
                    self.x[self.sim.node_index(node)] = volts[r, c]
        self.mos, self.free = new, mapdata.free
        return int(changed.sum())

    # ---------------------------------------------------------------- bias gating
    def _bias(self, on):
        self.sim.set_dc(self.bias, self.ib if on else 0.0)

    def _phase(self, done, what, tmax=PHASE_TMAX, tstop=PHASE_TSTOP):
        """Run from the current state with the current sources until ``done(t, v)``; return
        the time."""
        res = self.sim.tran(self.spec.tstep, tstop, tmax=tmax, uic=True,
                            record=False, x0=self.x, stop=done)
        if res.stopped_at is None:
            raise SimulationError(f"{what} did not finish within {tstop:g} s")
        self.x = res.final[: len(self.sim.nodes)]
        return float(res.stopped_at)

    def arm(self):
        """I_B on until the array rests at V_L; return the settle time (s; 0 when ideal).

        Physical: from the reset state, or from power-up (every cell at 0 V) the first time.
        """
        plan = self.arming()
        return 0.0 if plan is None else self._phase(*plan)

    @property
    def rests(self):
        """True when the ideal reset sets this chip at its exact armed rest (``rest_state``)
        in place of a simulated arming: a non-uniform chip (corner bias, mismatch) whose
        every cell has a low state."""
        return self.reset_mode == "ideal" and not self.uniform and self.fires is None

    def start_state(self):
        """Every cell at its own V_L (the peak for a cell with no low state), the other
        nodes at 0: a uniform chip's exact armed rest, the start of the others'."""
        x = np.zeros(self.n_nodes)
        x[self.nodes.ravel()] = self.vl
        return x

    def arming(self, rest=None):
        """Set the state ``x`` the arming starts from; return the simulated arming as
        ``_phase``'s (done(t, v), what, tmax, tstop), or None when nothing is simulated:
        the ideal reset of a chip whose cells all have a low state, set at its exact armed
        rest (a uniform chip's: every cell at V_L; ``rests``: the DC rest, ``rest_state``).
        ``rest``: that DC rest found on another system (``flows.batch``), False when it was
        not found there; None: found on the chip's own."""
        cells, vl = self.nodes.ravel(), self.vl
        ideal = self.reset_mode == "ideal"
        if ideal:
            self.x = self.start_state()
            if self.uniform:
                return None
            if self.rests:
                rest = self.rest_state() if rest is None else rest
                if rest is not False:
                    self.x = rest
                    return None
        if self.x is None:
            self.x = np.zeros(self.n_nodes)
        if self.uniform:
            return (lambda t, v: np.abs(v[cells] - vl).max() <= SETTLE_TOL, "arming",
                    PHASE_TMAX, PHASE_TSTOP)
        # set at their own V_L, coupled cells are not at rest: only stopping counts
        rest = Rest(self.x, cells, vl, SETTLE_TOL, self.tau, near=not ideal)
        if self.fires is None:
            return rest.update, "arming", PHASE_TMAX, PHASE_TSTOP
        # a cell with no low state may launch a wave: a wave's steps and time limit
        return rest.update, "arming", self.spec.tstep, max(PHASE_TSTOP, self.timeout)

    def rest_state(self):
        """The exact armed rest from ``start_state`` on the chip's own system
        (``Simulator.rest``: the DC operating point with the bias on and every stimulus
        off, Newton with relaxation sweeps), or False when it is not found (``take_rest``)."""
        return self.take_rest(*dc_rest(self.sim, self.start_state()))

    def take_rest(self, x, stats, wall):
        """``x`` (node voltages) when it is the low-state rest, every cell below its law's
        peak voltage, else False (then the arming is simulated); counted in
        ``arming_stats`` with the DC solve's ``stats`` and ``wall`` time (s)."""
        peak = self.spec.params.peak[0] + np.asarray(self.cells.v_shift).ravel()
        low = x is not None and bool(np.all(x[self.nodes.ravel()] < peak))
        a = self.arming_stats
        a["rests_exact" if low else "rests_simulated"] += 1
        a["rest_newton_iterations"] += stats.get("newton_iterations", 0)
        a["rest_sweeps"] += stats.get("sweeps", 0)
        a["rest_time"] += wall
        return x if low else False

    def reset(self):
        """I_B off until every cell is at or below V_L, then on again; return the off time (s)."""
        if self.reset_mode == "ideal":
            self.x = None
            return 0.0
        cells, vl = self.nodes.ravel(), self.vl
        self._bias(False)
        try:
            return self._phase(lambda t, v: bool(np.all(v[cells] <= vl)), "reset")
        finally:
            self._bias(True)

    # ---------------------------------------------------------------- stimulus and waves
    def stimulus(self, target=None):
        """(source name, wave) of every stimulus: the pulse at ``target``, the others off
        (None: every one off)."""
        on = None if target is None else self.stim[target]
        return [(name, self.spec.pulse if name == on else None) for name in self.stim.values()]

    def _stim_off(self):
        self._stim_on(None)

    def _stim_on(self, target):
        for name, wave in self.stimulus(target):
            self.sim.set_source(name, dc=0.0, wave=wave)

    def _run(self, target, stop, crossing_level=None, warm_start=None):
        if self.x is None:
            raise RuntimeError("arm() the array before a wave")
        self._stim_on(target)
        try:
            res = self.sim.tran(self.spec.tstep, self.timeout, tmax=self.spec.tstep, uic=True,
                                record=False, x0=self.x, stop=stop,
                                crossing_level=crossing_level, warm_start=warm_start)
        finally:
            self._stim_off()
        self.x = res.final[: len(self.sim.nodes)]
        return res

    def wave(self, target, rc):
        """Stimulate ``target``, scan the neighbours of ``rc``; stop at the winner's detection."""
        cells, pos = neighbours(rc, self.shape, self.n_neighbours, self.free)
        delay = scan_delays(pos, self.timing.diag_delay)
        window = self.timing.tie_window
        ranks = scan_ranks(rc, cells, target, self.n_neighbours, window)
        idx = [self.nodes[c] for c in cells]
        scan = Scanner(idx, self.x, self.vw)
        quiet = Quiet(self.x, self.stim_end)
        period = self.timing.scan_period
        found = {}

        def pick():
            return pick_winner(scan.cross, period, delay, window, ranks) if scan.crossed else None

        def stop(t, v):
            scan.update(t, v)
            w = pick()
            if w is not None and t >= w[1]:
                found["w"] = w
                return True
            return quiet.update(t, v)

        # the waves of a solve from one target repeat each other up to the arming residue
        res = self._run(target, stop, warm_start=("wave", target))
        if "w" not in found and pick() is not None:  # died out inside the window
            found["w"] = pick()
        if "w" not in found:
            t_end = self.timeout if res.stopped_at is None else float(res.stopped_at)
            return Wave(None, np.nan, np.nan, t_end, self.x, stats=res.stats)
        k, det = found["w"]
        return Wave(cells[k], float(scan.cross[k]), det, float(res.stopped_at), self.x,
                    stats=res.stats)

    def flood(self, target, watch):
        """One wave from ``target`` recording every cell's V_W crossing.

        Stops once every RC in ``watch`` has a decided winner (later winners of a path are
        decided earlier, ``solve.read_path`` checks it) or the wave has died out; then the
        array is at rest and no cell crosses later (``t_end`` inf), as ``wave`` takes a winner
        decided after its wave died out.
        """
        stop, finish = self.flooding(target, watch)
        res = self._run(target, stop, crossing_level=self.vw)
        return finish(np.asarray(res.crossings)[self.nodes], res.stopped_at, res.stats)

    def flooding(self, target, watch):
        """``flood``'s (stop(t, v), finish(crossings, stopped_at, stats) -> Wave): the stop
        test on the chip's node voltages, and the wave from its cells' crossings (H, W) and
        the time the test stopped it (None: it ran to the timeout)."""
        scans, delays, ranks = [], [], []
        window = self.timing.tie_window
        for rc in watch:
            cells, pos = neighbours(rc, self.shape, self.n_neighbours, self.free)
            scans.append(Scanner([self.nodes[c] for c in cells], self.x, self.vw))
            delays.append(scan_delays(pos, self.timing.diag_delay))
            ranks.append(scan_ranks(rc, cells, target, self.n_neighbours, window))
        quiet = Quiet(self.x, self.stim_end)
        period = self.timing.scan_period
        pending = list(range(len(scans)))

        def stop(t, v):
            for j in list(pending):
                scans[j].update(t, v)
                w = (pick_winner(scans[j].cross, period, delays[j], window, ranks[j])
                     if scans[j].crossed else None)
                if w is not None and t >= w[1]:
                    pending.remove(j)
            if not pending:
                return True
            died["out"] = quiet.update(t, v)
            return died["out"]

        died = {"out": False}

        def finish(cross, stopped_at, stats):
            if died["out"]:
                t_end = np.inf
            else:
                t_end = float(stopped_at) if stopped_at is not None else self.timeout
            return Wave(None, np.nan, np.nan, t_end, self.x, crossings=cross, stats=stats)

        return stop, finish
