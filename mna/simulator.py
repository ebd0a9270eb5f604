"""The engine's public API: compile a circuit once, run transient analyses on it."""

import numpy as np

from cnnpath.netlist.blocks import NodeValues
from cnnpath.netlist.errors import NetlistError
from cnnpath.netlist.limits import check_memory, circuit_bytes, engine_bytes
from cnnpath.netlist.model import GROUND

from . import accel, forms, heap
from .dcop import operating_point, rest_point
from .linsolve import LinearSolver
from .system import System
from .transient import TranOptions, run_transient, transient_op


class Result:
    """Accepted points of one run (or only crossings and the final state when not recorded)."""

    def __init__(self, sim, times, rows, stats, crossings, final):
        self._sim = sim
        self.time = np.asarray(times)
        self.states = rows  # (P, n unknowns) or None
        self.stats = stats
        self.crossings = crossings
        self.final = final
        self.stopped_at = stats.get("stopped_at")

    @property
    def voltages(self):
        return self.states[:, : self._sim.system.n_nodes]

    def v(self, node):
        return self.states[:, self._sim.node_index(node)]

    def i(self, vsource):
        return self.states[:, self._sim.branch_index(vsource)]


class Simulator:
    """A compiled circuit. ``tran`` runs a transient analysis; values can be rewritten."""

    def __init__(self, circuit):
        from cnnpath.netlist.flatten import flatten, needs_flatten
        given = circuit
        if needs_flatten(circuit):
            circuit = flatten(circuit)
        check_memory(circuit_bytes(circuit), f"compiling {circuit.element_count} elements")
        self.circuit = circuit
        heap.map_big_arrays(circuit.element_count)  # freed big arrays leave (``mna.heap``)
        self.system = System(circuit)
        if given.element_count <= forms.CHECK_MAX and forms.checkable(given):
            forms.check_block_path(given, self.system)
        self.nodes = self.system.nodes
        self._solver = None  # kept across runs: factorisations are reused by step size
        self.totals = {}  # engine statistics summed over every run of this simulator

    # -------------------------------------------------------------- addressing
    def node_index(self, name):
        try:
            return self.system.node_index[name.lower()]
        except KeyError:
            raise NetlistError(f"no node named {name!r}") from None

    def node_indices(self, names):
        """Unknown indices of nodes: names, or a ``GridCells`` of a compiled array's nodes."""
        try:
            return self.system.node_index.positions(names) if hasattr(
                self.system.node_index, "positions") else np.fromiter(
                (self.system.node_index[n.lower()] for n in names), dtype=np.int64)
        except KeyError as e:
            raise NetlistError(f"no node named {e.args[0]!r}") from None

    def branch_index(self, name):
        try:
            return self.system.n_nodes + self.system.branch_names.index(name.lower())
        except ValueError:
            raise NetlistError(f"no voltage source named {name!r}") from None

    def set_resistances(self, names, values):
        """Rewrite resistor values (ohm) by element name; takes effect at the next run."""
        grp = self.system.res
        grp.g[_indices(grp, names, "resistor")] = 1.0 / np.asarray(values, dtype=float)
        self.system.update_linear()

    def set_source(self, name, dc=None, wave=None):
        """Rewrite an independent source's DC level (when given) and its wave (None removes it)."""
        for grp in (self.system.isrc, self.system.vsrc):
            k = grp.index.get(name.lower())
            if k is not None:
                if dc is not None:
                    grp.dc[k] = dc
                    grp.version += 1
                if wave is None:
                    grp.waves.pop(k, None)
                else:
                    grp.waves[k] = wave
                return
        raise NetlistError(f"no independent source named {name!r}")

    def set_dc(self, names, value):
        """Set the DC level of the named current sources (bias gating: I_B on or off)."""
        grp = self.system.isrc
        grp.dc[_indices(grp, names, "current source")] = value
        grp.version += 1

    # -------------------------------------------------------------- analyses
    @accel.held
    def initial_state(self, uic=True, options=None, ic=None, x0=None):
        """The t=0 state: UIC (ic values, others 0) or the DC operating point."""
        s = self.system
        pos, vals = _ic_positions(s, self.circuit.ic if ic is None else ic)
        if x0 is not None:
            x = np.zeros(s.n)
            x[: len(x0)] = x0
            return x
        if uic:
            x = np.zeros(s.n)
            x[pos] = vals
            return x
        opts = TranOptions(self._options(options))
        return operating_point(s, opts, dict(zip(pos.tolist(), vals.tolist())),
                               optran=lambda gmin: transient_op(s, opts, gmin))

    @accel.held
    def rest(self, x0, options=None):
        """(node voltages, stats) of the DC operating point next to the state ``x0`` (node
        voltages) with the sources' present DC values (``dcop.rest_point``: Newton by
        relaxation sweeps, no LU); raises SimulationError when it does not converge."""
        s = self.system
        x = np.zeros(s.n)
        x[: len(x0)] = x0
        x, stats = rest_point(s, TranOptions(self._options(options)), x)
        return x[: len(self.nodes)], stats

    def _options(self, options):
        o = dict(self.circuit.options)
        o.update(options or {})
        return o

    @accel.held
    def tran(self, tstep, tstop, tstart=0.0, tmax=None, uic=True, options=None, stop=None,
             record=True, crossing_level=None, progress=None, x0=None, on_point=None,
             max_points=None, max_wall=None, warm_start=None):
        """Run a transient analysis (``.tran tstep tstop tstart tmax``, ``uic``).

        ``stop(t, v)`` ends the run at an accepted point; ``record`` keeps every point;
        ``crossing_level`` records each node's first upward crossing; ``x0`` starts from a
        state; ``max_points`` / ``max_wall`` bound the run; ``warm_start``: a key shared by
        runs that closely repeat each other, whose sweeps then start from the last one's
        solutions (``mna.transient.run_transient``).
        """
        s = self.system
        opts = TranOptions(self._options(options))
        if record and tstop > tstart:
            points = int((tstop - tstart) / (tmax or min(tstep, tstop / 50.0))) + 1
            check_memory(circuit_bytes(self.circuit) + engine_bytes(0, s.n, points),
                         f"recording at least {points} points of {s.n} unknowns")
        s.configure(tstep, tstop)  # wave defaults, for the operating point too
        x_init = self.initial_state(uic=uic, options=options, x0=x0)
        times, rows = [], []
        nn = s.n_nodes
        cross = None
        last = {"t": None, "x": None}
        if crossing_level is not None:
            cross = np.full(nn, np.nan)
            level = float(crossing_level)
            below = x_init[:nn] < level
            cross[~below] = 0.0

        moved = {"idx": None}  # the unknowns the point changed (None: any)
        heap_pages = heap.Trimmer(s.n)  # a big array's freed pages go back (``mna.heap``)

        def on_moved(idx):
            moved["idx"] = idx

        def point(t, x):
            if record:
                times.append(t)
                rows.append(x)
            if cross is not None and last["x"] is not None:
                v0, v1 = last["x"][:nn], x[:nn]
                idx = moved["idx"]
                if idx is None:
                    hit = np.flatnonzero(np.isnan(cross) & (v1 >= level))
                else:  # only a node that moved can cross for the first time
                    idx = idx[idx < nn]
                    hit = idx[np.isnan(cross[idx]) & (v1[idx] >= level)]
                    hit.sort()
                if len(hit):
                    a, b = v0[hit], v1[hit]
                    frac = np.where(b > a, (level - a) / np.where(b > a, b - a, 1.0), 1.0)
                    cross[hit] = last["t"] + np.clip(frac, 0.0, 1.0) * (t - last["t"])
            last["t"], last["x"] = t, x
            heap_pages.tick()
            if on_point is not None:
                on_point(t, x)
            if progress is not None:
                progress(t, tstop)

        last["t"], last["x"] = 0.0, x_init
        if self._solver is None:
            self._solver = LinearSolver(s)
        heap.heap_big_arrays()  # the run's temporaries reused on the heap (``mna.heap``)
        dom = self._solver.dominant
        front0 = (dom.unknown_sweeps, dom.front_solves)
        stats = run_transient(s, tstep, tstop, x_init, tstart=tstart, tmax=tmax, uic=uic,
                              solver=self._solver,
                              options=opts, on_point=point,
                              stop=(lambda t, x: stop(t, x[:nn])) if stop else None,
                              max_points=max_points, max_wall=max_wall,
                              warm_start=warm_start,
                              on_moved=on_moved if cross is not None else None)
        for key, val in stats.items():
            if key != "stopped_at" and isinstance(val, (int, float)):
                self.totals[key] = self.totals.get(key, 0) + val
        # the front's counters (``mna.front``), in the totals only (not in the stats files)
        for key, now, before in zip(("unknown_sweeps", "front_solves"),
                                    (dom.unknown_sweeps, dom.front_solves), front0):
            self.totals[key] = self.totals.get(key, 0) + now - before
        states = np.array(rows) if record and rows else (np.zeros((0, s.n)) if record else None)
        final = last["x"][:nn]
        return Result(self, times, states, stats, cross, final)


def _ic_positions(system, ic):
    """(unknown indices, values) of the ``.ic`` nodes; NetlistError names an unknown node."""
    if isinstance(ic, NodeValues):  # a compiled array's: positions computed, not looked up
        try:
            return system.node_index.positions(ic.cells()), ic.values
        except (KeyError, AttributeError):
            ic = dict(ic.items())
    pos, vals = [], []
    for node, v in ic.items():
        if node == GROUND:
            continue
        if node not in system.node_index:
            raise NetlistError(f".ic names unknown node {node!r}")
        pos.append(system.node_index[node])
        vals.append(v)
    return np.array(pos, dtype=np.int64), np.array(vals, dtype=float)


def _indices(group, names, what):
    """Positions of the named elements in a device group; a one-line error for an unknown one."""
    try:
        return group.index.positions(names)
    except KeyError as e:
        raise NetlistError(f"no {what} named {e.args[0]!r}") from None
