"""The transient's time points, and the one policy that picks how they are computed.

``FullPoints`` forms every capacitor's charge, history and truncation error and runs the full
Newton (``mna.newton``): the reference computation. ``latent.LatentPoints`` does the same
over the live rows, when the system allows them (``latent.LatentPoints.create``). The
transient asks only this module which to use: ``first`` at the start, ``after_accept`` after
each accepted point, ``full`` when the latent points meet a step they cannot take
(``latent.Unsuitable``). Both give the same numbers, bit for bit.
"""

import numpy as np

from . import jit, latent
from .integration import TruncationMemo, step_formula, truncation_step
from .newton import newton


def first(system, solver, opt, x, shunt=None):
    """The points a run starts with: latent ones where they are allowed, else the full ones
    (which then stay full). ``shunt`` (a conductance per unknown on the Jacobian's diagonal,
    the transient operating point's gmin) takes the full ones, which carry it."""
    if shunt is not None:
        return FullPoints(system, solver, opt, x, shunt=shunt)
    return (latent.LatentPoints.create(system, solver, opt, x)
            or FullPoints(system, solver, opt, x))


def after_accept(pts):
    """The points for the next step: ``pts``, or the other kind when it would now be
    cheaper (full -> latent only for full points that came from latent ones, ``back``)."""
    if isinstance(pts, FullPoints):
        if not (pts.back and pts.points >= latent.STAY and pts.settled()
                and latent.LatentPoints.wanted(pts.solver)):
            return pts
        new = latent.LatentPoints.create(pts.s, pts.solver, pts.opt, pts.x, pts.qs,
                                         pts.ccap_prev)
        if new is None:
            pts.back = False
            return pts
        new.before = pts.before
        return new
    return full(pts, back=True) if pts.switch() else pts


def full(pts, back=False):
    """The full computation from the state of the latent points ``pts`` on (closing them);
    with ``back`` it may return to latent points."""
    x, qs, ccap, counters = pts.handover()
    return FullPoints(pts.s, pts.solver, pts.opt, x, qs, ccap, back=back, before=counters)


def _formula_inputs(method, order, qs, ccap_prev):
    """The arrays ``step_formula`` reads at this method and order."""
    if order == 1:
        return (qs[0],)
    return (qs[0], ccap_prev) if method == "trap" else (qs[0], qs[1])


class FullPoints:
    """The charges, histories and truncation error of every capacitor at each time point,
    and the full Newton (``mna.newton``): the reference computation. ``LatentPoints``
    (``mna.latent``) does the same over the live rows."""

    def __init__(self, system, solver, opt, x, qs=None, ccap_prev=None, back=False,
                 before=None, shunt=None):
        self.s, self.solver, self.opt = system, solver, opt
        self.shunt = shunt  # a conductance per unknown on the diagonal (the transient op's gmin)
        self.back = back  # may switch to latent points (``after_accept``)
        self.before = dict(before or {})  # counters of the latent points before this
        self.points = 0
        self.cap = system.cap
        self.nstate = opt.maxord + 2
        q = self.cap.charges(x)
        self.qs = qs if qs is not None else [q] * self.nstate  # charges, newest first
        self.ccap_prev = ccap_prev if ccap_prev is not None else np.zeros_like(q)
        self.x = x
        self.memo = TruncationMemo()
        self._formed = None  # (key, inputs, ag0, hist_cap, hist) of the last ``formula``
        self._ccap = None  # (q0, hist_cap, ccap0) of the last ``trial``
        self.on_front = False  # every solve of the last Newton run on the front (``newton``)

    def formula(self, method, order, deltas):
        """ag0 and the node sums of the history currents for this attempt's step; the last
        attempt's arrays again when their inputs are the same steps and the same charge and
        current arrays (a resting circuit repeating its point: the same numbers)."""
        key = (method, order, deltas[0], deltas[1])
        inputs = _formula_inputs(method, order, self.qs, self.ccap_prev)
        last = self._formed
        if last is not None and last[0] == key and all(a is b for a, b in zip(inputs, last[1])):
            self.ag0, self.hist_cap, self.hist = last[2:]
        else:
            self.ag0, self.hist_cap = step_formula(method, order, deltas, self.qs,
                                                   self.ccap_prev)
            self.hist = self.s.cap_incidence @ self.hist_cap
            self._formed = (key, inputs, self.ag0, self.hist_cap, self.hist)
        self.xfact = deltas[0] / deltas[1]
        return self.ag0

    def newton(self, tol, guess, t, max_iter, stats):
        b = self.s.source_vector(t)
        solver = self.solver
        before = solver.solves - solver.dominant.front_solves
        x_new, _ = newton(self.s, solver, tol, guess, self.ag0, self.hist, b,
                          max_iter=max_iter, stats=stats, init=("pred", self.xfact),
                          extra_diag=self.shunt)
        # every solve of the point on the front: its rows could come to rest (a point whose
        # first solve sweeps every row, as while an arming residue relaxes, moves them all)
        self.on_front = solver.solves - solver.dominant.front_solves == before
        return x_new

    def settled(self):
        """Whether rows could come to rest now: in a warm-started run (hardware mode's
        waves) only after a point whose every solve was on the front; a point whose first
        solve swept every row (an arming residue relaxing) moved them all."""
        return self.on_front or self.solver.dominant.starts.idle()

    def trial(self, x_new):
        cap = self.cap
        k = None if x_new is self.x or not cap.to_ground else jit.kernels(len(cap.c))
        if k is not None:  # q0 = C x[a] and ccap0 = ag0 q0 + hist_cap in one compiled pass
            self.q0, self.ccap0 = np.empty(len(cap.c)), np.empty(len(cap.c))
            k.charges_currents(cap.c, cap.a, x_new, self.ag0, self.hist_cap, self.q0,
                               self.ccap0)
            self._ccap = (self.q0, self.hist_cap, self.ccap0)
        else:
            self._charges(x_new)
        self.qs_try = [self.q0] + self.qs[: self.nstate - 1]

    def _charges(self, x_new):
        """The trial's charges q0 and currents ccap0 by NumPy (the reference)."""
        if x_new is self.x:  # Newton repeated the last point exactly: same charges
            self.q0 = self.qs[0]
        else:
            self.q0 = self.cap.charges(x_new)
        # the same charges and history (``formula`` sets ag0 with hist_cap): the same currents
        last = self._ccap
        if last is not None and last[0] is self.q0 and last[1] is self.hist_cap:
            self.ccap0 = last[2]
        else:
            self.ccap0 = self.ag0 * self.q0 + self.hist_cap
            self._ccap = (self.q0, self.hist_cap, self.ccap0)

    def lte(self, order, deltas, tols, cap=None):
        """(largest step, capacitor that sets it or -1) for the trial at ``order``."""
        if cap is not None:
            return self.memo(self.opt.method, order, self.qs_try, self.ccap0, self.ccap_prev,
                             deltas, *tols, cap=cap)
        return truncation_step(self.opt.method, order, self.qs_try, self.ccap0,
                               self.ccap_prev, deltas, *tols)

    last_moved = None  # the unknowns the last accepted point changed: not known here

    def accept(self, x_new):
        self.qs = self.qs_try
        self.ccap_prev = self.ccap0
        self.x = x_new
        self.points += 1

    def close(self):
        pass

    def counters(self):
        return self.before
