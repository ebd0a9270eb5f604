"""Transient analysis with ngspice's time-step control (dctran.c), over a compiled System.

Accepted points are handed to ``on_point(t, x)``; ``stop(t, v) -> bool`` ends the run early.
"""

import bisect
import math
import time as _time

import numpy as np

from cnnpath.devices.sources import almost_equal_ulps
from cnnpath.netlist.errors import SimulationError

from . import latent, points
from .linsolve import LinearSolver
from .newton import NewtonFailure, Tolerances


class Breakpoints:
    """ngspice's breakpoint table (CKTbreaks): sorted, starting as [0, TSTOP]; ``set`` is
    CKTsetBreak (a time within min_break of an entry merges: the earlier one stays),
    ``clear_first`` CKTclrBreak."""

    def __init__(self, tstop, min_break):
        self.tstop = tstop
        self.min_break = min_break
        self.t = [0.0, tstop]

    def set(self, x):
        t = self.t
        i = bisect.bisect_right(t, x)
        if i < len(t):
            if t[i] - x <= self.min_break:
                t[i] = x
                return
            if i > 0 and x - t[i - 1] <= self.min_break:
                return
            t.insert(i, x)
        else:
            if x - t[-1] > self.min_break:
                t.append(x)

    def clear_first(self):
        if len(self.t) > 2:
            del self.t[0]
        else:
            self.t[0] = self.t[1]
            self.t[1] = self.tstop

    def __getitem__(self, k):
        return self.t[k]


class TranOptions:
    """The .options that steer transient analysis, with ngspice's defaults."""

    def __init__(self, opts=None):
        o = {k.lower(): v for k, v in (opts or {}).items()}
        self.reltol = float(o.get("reltol", 1e-3))
        self.abstol = float(o.get("abstol", 1e-12))
        self.vntol = float(o.get("vntol", 1e-6))
        self.chgtol = float(o.get("chgtol", 1e-14))
        self.trtol = float(o.get("trtol", 7.0))
        self.gmin = float(o.get("gmin", 1e-12))
        self.itl4 = max(int(float(o.get("itl4", 10))), 100)
        self.itl1 = max(int(float(o.get("itl1", 100))), 100)
        method = str(o.get("method", "trap")).lower()
        if method in ("trapezoidal",):
            method = "trap"
        if method not in ("trap", "gear"):
            raise SimulationError(f"unknown integration method {method!r} (trap or gear)")
        self.method = method
        self.maxord = int(float(o.get("maxord", 2)))
        # ngspice raises the order from 1 to 2 only (dctran.c), for trap and gear alike
        self.maxord = min(max(self.maxord, 1), 2)
        # the operating point's sequence (mna.dcop): first iteration, gmin and source stepping
        self.noopiter = bool(o.get("noopiter", False))
        self.gminsteps = int(float(o.get("gminsteps", 1)))
        self.srcsteps = int(float(o.get("srcsteps", 1)))


OPTRAN_STEP, OPTRAN_TIME = 100e-9, 10e-6
"""ngspice 39's transient operating point: steps of at most 100 ns for 10 us."""


def transient_op(system, options, gmin=0.0):
    """ngspice's optran: a transient from the zero state with every source held at its
    t = 0 value, for ``OPTRAN_TIME``; its last state is the operating point. ``gmin``: a
    conductance from every node to ground meanwhile."""
    last = [np.zeros(system.n)]

    def keep(t, x):
        last[0] = x

    shunt = np.where(system.is_voltage, gmin, 0.0) if gmin else None
    run_transient(system, OPTRAN_STEP, OPTRAN_TIME, last[0], uic=False, options=options,
                  on_point=keep, frozen=True, shunt=shunt)
    return last[0]


def run_transient(system, tstep, tstop, x0, tstart=0.0, tmax=None, uic=True, options=None,
                  on_point=None, stop=None, max_points=None, max_wall=None, solver=None,
                  warm_start=None, on_moved=None, frozen=False, shunt=None):
    """Integrate from the state x0 at t=0 to tstop. Returns a stats dict.

    ``x0`` is the operating point (or the UIC initial vector). ``on_point(t, x)`` receives
    every output point; ``stop(t, x)`` returning True ends the run at that point.
    ``warm_start``: a key naming a family of runs that closely repeat each other (with a
    kept ``solver``); the relaxation sweeps then start from the last such run's solutions
    (``mna.dominant.StartingPoints``). It changes where sweeps begin, not what they meet.
    ``on_moved(idx)`` is called before each ``on_point`` with the unknowns that changed since
    the last point (None: any may have; ``mna.latent`` knows them). ``frozen``: every source
    keeps its t = 0 value and asks for no breakpoint, the waves keep their configuration
    (ngspice's transient operating point, ``mna.dcop``); ``shunt``: a conductance per unknown
    on the Jacobian's diagonal (there, the gmin source stepping leaves on the nodes).
    """
    solver = solver or LinearSolver(system)  # a kept solver reuses factorisations across runs
    starts = solver.dominant.starts
    starts.begin(warm_start)
    try:
        return _integrate(system, tstep, tstop, x0, tstart, tmax, uic, options, on_point, stop,
                          max_points, max_wall, solver, on_moved, frozen, shunt)
    finally:
        starts.end()


def _integrate(system, tstep, tstop, x0, tstart, tmax, uic, options, on_point, stop,
               max_points, max_wall, solver, on_moved=None, frozen=False, shunt=None):
    opt = options if isinstance(options, TranOptions) else TranOptions(options)
    if tstep <= 0 or tstop <= 0:
        raise SimulationError(".tran needs TSTEP > 0 and TSTOP > 0")
    if tstart < 0 or tstart >= tstop:
        raise SimulationError(".tran TSTART must lie in [0, TSTOP)")
    maxstep = tmax if tmax else min(tstep, (tstop - tstart) / 50.0)
    delmin = 1e-11 * maxstep
    if not frozen:
        system.configure(tstep, tstop)
    brk = Breakpoints(tstop, 10.0 * delmin)
    at_break = True  # ngspice's CKTbreak: t = 0, or the step was cut to a breakpoint
    tol = Tolerances(system, opt.reltol, opt.vntol, opt.abstol)
    counts0 = _counts(solver)
    stats = {"accepted": 0, "rejected": 0, "newton_iterations": 0, "newton_failures": 0,
             "newton_reused": 0}
    t0_wall = _time.perf_counter()
    cap = system.cap
    x = np.asarray(x0, dtype=float).copy()
    system.start_transient(x if uic else None)
    if stop is None and getattr(system, "stateful", False) and hasattr(system, "expect_loads"):
        # no step exceeds maxstep and each point loads MOSFETs at least twice (no solve is
        # skipped with them, the first iteration never converges): a sure lower bound
        system.expect_loads(2 * max(0, math.floor(tstop / maxstep) - 1))
    pts = points.first(system, solver, opt, x, shunt)
    deltas = [maxstep] * 7     # deltaOld
    order = 1
    delta = min(tstop / 100.0, tstep) / 10.0
    save_delta = tstop / 50.0
    firsttime = True
    t = 0.0
    n_out = 0
    tols = (opt.reltol, opt.abstol, opt.chgtol, opt.trtol)

    def emit(t_, x_, moved=None):
        nonlocal n_out
        if t_ >= tstart and (not uic or t_ > 0):
            n_out += 1
            if on_moved is not None:
                on_moved(moved)
            if on_point is not None:
                on_point(t_, x_)

    emit(t, x)
    trouble = None
    try:
        while True:
            # ------------------------------------------------------------ accepted point
            if at_break:  # the sources' accept routines schedule their next corners
                for tb in () if frozen else system.accept(t):
                    if tb < t:
                        raise SimulationError(f"a source asks for a breakpoint in the past "
                                              f"({tb:.9g} s at t={t:.9g} s)")
                    brk.set(tb)
                at_break = False
            if t > brk[0]:
                brk.clear_first()
            if tstop - t < brk.min_break:
                break
            if stop is not None and t > 0 and stop(t, x):
                stats["stopped_at"] = t
                break
            if max_points is not None and stats["accepted"] >= max_points:
                raise SimulationError(f"stopped after {stats['accepted']} time points (--max-steps) at t={t:.6g} s")
            if max_wall is not None and _time.perf_counter() - t0_wall > max_wall:
                raise SimulationError(f"stopped after {max_wall:g} s of wall time (--max-wall) at t={t:.6g} s")
            # ------------------------------------------------------------ next step size
            delta = min(delta, maxstep)
            if almost_equal_ulps(t, brk[0], 100) or brk[0] - t <= delmin:
                order = 1
                delta = min(delta, 0.1 * min(save_delta, brk[1] - brk[0]))
                if firsttime:
                    if uic:
                        brk.set(tstep)
                    delta /= 10.0
            while (brk[0] <= t + brk.min_break or almost_equal_ulps(brk[0], t, 100)) and brk[0] < tstop:
                brk.clear_first()
            if t + delta > brk[0]:
                at_break = True
                save_delta = delta
                delta = brk[0] - t
            deltas = [delta] + deltas[:6]
            t_prev = t
            guess = x  # a retry starts where the previous attempt's Newton ended, as in ngspice
            # ------------------------------------------------------------ attempts
            while True:
                olddelta = delta
                t = t_prev + delta
                t_src = 0.0 if frozen else t
                deltas[0] = delta
                pts.formula(opt.method, order, deltas)
                try:
                    try:
                        x_new = pts.newton(tol, guess, t_src, opt.itl4, stats)
                    except latent.Unsuitable:  # the full computation from here on
                        pts = points.full(pts)
                        pts.formula(opt.method, order, deltas)
                        x_new = pts.newton(tol, guess, t_src, opt.itl4, stats)
                    converged = True
                except NewtonFailure as e:
                    converged = False
                    trouble = e.worst
                    stats["newton_failures"] += 1
                    if e.x is not None and np.all(np.isfinite(e.x)):
                        guess = e.x
                if converged:
                    pts.trial(x_new)
                if not converged:
                    stats["rejected"] += 1
                    delta /= 8.0
                    order = 1
                elif firsttime:
                    firsttime = False
                    break
                else:
                    newdelta, kcap = _lte(pts, order, deltas, tols, t, cap=2.0 * delta)
                    newdelta = min(2.0 * delta, newdelta)
                    if newdelta > 0.9 * delta:
                        if order == 1 and opt.maxord > 1:
                            order = 2
                            nd2, _ = _lte(pts, 2, deltas, tols, t)
                            newdelta = min(2.0 * delta, nd2)
                            if newdelta <= 1.05 * delta:
                                order = 1
                        delta = newdelta
                        break
                    stats["rejected"] += 1
                    delta = newdelta
                    guess = x_new
                    if kcap >= 0:
                        trouble = int(cap.a[kcap]) if cap.a[kcap] >= 0 else int(cap.b[kcap])
                if delta <= delmin:
                    if olddelta > delmin:
                        delta = delmin
                    else:
                        where = system.unknown_name(trouble) if trouble is not None else "unknown"
                        raise SimulationError(
                            f"timestep too small at t={t_prev:.9g} s (step {olddelta:.3g} s), "
                            f"trouble node {where}")
            # ------------------------------------------------------------ accept
            pts.accept(x_new)
            pts = points.after_accept(pts)
            x = x_new
            system.accept_state()
            stats["accepted"] += 1
            emit(t, x, pts.last_moved)
    finally:
        pts.close()
        for key, val in pts.counters().items():
            stats[key] = stats.get(key, 0) + val
    stats["points"] = n_out
    for key, (now, before) in zip(_COUNTERS, zip(_counts(solver), counts0)):
        stats[key] = now - before
    stats["wall_time"] = _time.perf_counter() - t0_wall
    return stats


def _lte(pts, order, deltas, tols, t, cap=None):
    """``pts.lte``, raising SimulationError when the charges' divided differences overflow
    (the step it would give is 0 or nan): the solution of an unstable circuit (a negative
    resistor across a capacitor) has grown past floating point's range, no step can follow."""
    with np.errstate(over="ignore", invalid="ignore"):
        newdelta, kcap = pts.lte(order, deltas, tols, cap=cap)
    if not newdelta > 0:
        raise SimulationError(f"the solution diverged at t={t:.9g} s: the capacitor charges "
                              "overflow (an unstable circuit?)")
    return newdelta, kcap


_COUNTERS = ("factorizations", "solves", "solves_skipped", "woodbury_columns", "jacobi_sweeps")


def _counts(solver):
    return (solver.factorizations, solver.solves, solver.skipped, solver.woodbury_columns,
            solver.dominant.sweeps)

