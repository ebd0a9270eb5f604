"""Time points whose cost follows the front: residual, device laws, Newton's test, charges
and truncation error over the live rows of a large cell array only.

``mna.front`` restricts the relaxation sweeps to the unknowns an update can reach; the rest
of a time point (the residual F, the cell laws, the convergence test, the charges and the
truncation error) read every row. Here they skip the rows that rest.

A row i comes to rest (is *latent*) at an accepted point when its capacitor's charge history
is constant (x_i unchanged over the last maxord + 1 points, and, with trap, no capacitor
current left), it is fed by no time-varying source, and its scaled residual is small:
|c_i| = |F_i / d_i| <= SAFETY tau, tau being the front's source threshold
(``front.threshold``). While the step's integration coefficients (ag0 and the history's)
stay the same and no unknown its row reads moves, a latent row's F_i and d_i repeat bit for
bit (the same inputs through the same operations), so nothing is recomputed: the largest
|c| and |F| over the latent rows are kept as two numbers. At each Newton iteration, when that
|c| is at most the current tau, no latent row is a source of the active set, and the active
set and the update are exactly those the full computation finds (``mna.front``); otherwise,
or when the coefficients change (a new step size or order), every row is live again for that
iteration. A row becomes live as soon as an unknown it reads moves.

What differs from the full computation: between step-size changes the sweeps' contraction
gamma and rho are upper bounds (``DominantJacobian.update_rows``: more sweeps at worst), the
smallest |x| in the budget is a lower bound, and Newton's shortcut test uses kept bounds
(``_surely_converged``), so a point may take a solve more; each update is still within the
front's BUDGET / 2 of J^-1 F and the converged points pass ngspice's test. The truncation
error is taken over the capacitors whose charges moved in the window it reads: a resting one
has zero divided differences and no current, so it allows at least trtol^(1/order) seconds,
far above the 2 x step the caller caps it at (checked: otherwise every capacitor is taken).

When more than ``LIVE_MAX`` of the rows are live the full computation is cheaper: the
transient switches to it (``points.FullPoints``) and back once the front's active set is
below ``LIVE_BACK`` of the unknowns again. Used for systems the front serves
(``front.enabled``, red-black sweeps) made of resistors, grounded capacitors, current
sources and single-input PWL laws (a compiled cell array), from ``MIN_SIZE`` unknowns on
(``enabled``); ``LatentPoints.create`` returns None otherwise. A warm-started run (hardware
mode's waves, ``mna.dominant.StartingPoints``; only with ``CNNPATH_LATENT=1``) takes its
starts on the rows it sweeps, and a solve whose update is provably 0 keeps its place in the
sequence (``StartingPoints.skip``).
"""

import math

import numpy as np

from cnnpath.devices.pwl import PwlEvaluator

from . import accel, front, jit
from .integration import step_formula, truncation_step
from .kernels import DiagonalMatrix, distinct, index_dtype, ranges
from .newton import NewtonFailure

SAFETY = 0.5             # a row comes to rest only with this margin below the threshold
LIVE_MAX = 0.3           # above this share of live rows the full computation is cheaper
LIVE_BACK = 0.15         # ... and below this share of the front's active set the latent one
STAY = 20                # points the full computation runs at least before switching back


class Unsuitable(Exception):
    """The latent points cannot go on (a Jacobian not dominant, a solve that needs an LU):
    the transient continues with the full computation from the state ``to_full`` gives."""


MIN_SIZE = 40000  # unknowns below which the live set is too large a share to pay
SLICE = 1 << 16  # rows the NumPy residual forms at once (its temporaries: ~200 B a row)
# A row formed by the NumPy code of these points costs about 200 ns more than with the kernels
# (a 250 x 250 free wave, 600 ns: 1.18e7 rows, 5.23 s of engine CPU against 2.99 s with them,
# docs/engine.md), where a whole-array element-pass saves 10 ns (``jit.START_WORK``): each row
# counts as this many element-passes.
ROW_WEIGHT = 20


def enabled(n, warm=False):
    """Whether a system of ``n`` unknowns uses latent rows (``CNNPATH_LATENT``,
    ``front.size_switch``, from ``MIN_SIZE`` unknowns: 80 x 80 arrays ran 1.17x slower with
    them, 320 x 320 ones 0.88x the time: docs/engine.md). A ``warm``-started run (hardware
    mode's waves) uses them only when they are switched on: its arming residue keeps nearly
    every row live (two iterations on a 200 x 200 map formed 97 % of the rows and took 1.17x
    the CPU time without them: docs/engine.md)."""
    if warm:
        return accel.current().latent is True
    return front.size_switch("CNNPATH_LATENT", n, MIN_SIZE)


def _pwl_rows(system):
    """Per nonlinear group (group, output rows, sign), when every group is a single-input
    PWL law whose output row is its input node (no off-diagonal entry) and each element has
    one output row of its own; else None."""
    out = []
    for g, _, _, sel_n in system.nonlinear_stamps:
        if sel_n is None or getattr(g, "pwl", None) is None or g.vin.shape[1] != 1:
            return None
        pos, neg = g.pos, g.neg
        if np.all(pos >= 0) and np.all(neg < 0):
            rows, sign = pos, 1.0
        elif np.all(neg >= 0) and np.all(pos < 0):
            rows, sign = neg, -1.0
        else:
            return None
        if not np.array_equal(rows, g.vin[:, 0]) or len(np.unique(rows)) != len(rows):
            return None
        out.append((g, rows, sign))
    return out


class LatentPoints:
    """The state and passes of the transient's time points over the live rows (see the
    module text). The transient calls ``formula``, ``newton``, ``trial``, ``lte`` and
    ``accept`` per point, as it does ``FullPoints`` (``mna.transient``)."""

    @classmethod
    def create(cls, system, solver, opt, x0, qs=None, ccap=None):
        """The latent points for this run, or None when the system or run does not allow
        them; from a state of the full computation when ``qs`` (charges newest first) and
        ``ccap`` (the last capacitor currents) are given."""
        dom = solver.dominant
        s = system
        if not enabled(s.n, not dom.starts.idle()) or dom.reach is None or dom.pinned or \
                s.stateful:
            return None
        if len(s.vsrc) or s.n != s.n_nodes or s.nl_offdiag or s.nl_reads_ground:
            return None
        cap = s.cap
        if len(cap.a) and (np.any(cap.b >= 0) or len(np.unique(cap.a)) != len(cap.a)):
            return None
        groups = _pwl_rows(s)
        if groups is None:
            return None
        return cls(s, solver, opt, x0, groups, qs, ccap)

    @staticmethod
    def wanted(solver):
        """True when the front's last active set is small enough for the latent points."""
        act = solver.dominant.reach.act if solver.dominant.reach is not None else None
        return act is not None and len(act) <= LIVE_BACK * solver.system.n

    def __init__(self, system, solver, opt, x0, groups, qs=None, ccap=None):
        s = self.s = system
        self.solver, self.dom, self.opt = solver, solver.dominant, opt
        self.full_iterations = 0  # iterations that had to read every row
        self.row_work = 0         # rows whose residual was formed, summed over iterations
        self.iterations = 0       # Newton iterations of these points
        n = self.n = s.n
        self.groups = groups
        self.elem = None  # per group: element of each row (-1: none; ``_elements``)
        cap = s.cap
        self.cap_a, self.cap_c = cap.a, cap.c
        self.cap_of = np.full(n, -1, index_dtype(len(cap.a)))
        self.cap_of[cap.a] = np.arange(len(cap.a))
        self.mark = None  # scratch of ``kernels.distinct`` (``_reading``'s NumPy code)
        # one law for every cell, each its own row (``jitkernels.pwl_rows``)
        self._one_law = len(groups) == 1 and type(groups[0][0].pwl) is PwlEvaluator and \
            len(groups[0][1]) == n
        # the kernels' outputs, each as long as its call can write (``_buffer``): rows whose
        # slope changed or unknowns first moved (``_changed``), the front's sources
        # (``jitkernels.live_sources``: ``_big``, ``_ac_big``), the rows that read a moved
        # unknown (``reading_rows``, each row once at most)
        self._changed = self._big = self._rows_buf = np.zeros(0, np.int64)
        self._ac_big = np.zeros(0)
        self._row_mark = np.zeros(n, np.int32)  # ``reading_rows``'s, by token
        self._token = 0
        self._jit, self._jit_work = None, 0
        self.keep_live = np.zeros(n, bool)  # rows a time-varying source feeds never rest
        self.keep_live[system.source_parts(0.0)[1]] = True
        # ``trial``'s scratch: positions in its list of capacitors, which names each of them
        # at most once per kept point and for its moved rows
        self.cap_mark = np.zeros(len(cap.a), index_dtype((opt.maxord + 3) * max(n, len(cap.a))))
        self.col_ptr, self.col_rows = s.indptr, s.indices  # (the pattern's own, not copied)
        self._col_max = int(np.diff(self.col_ptr).max(initial=0))  # the longest column
        self.nstate = opt.maxord + 2
        self.trap = opt.method == "trap"
        x0 = np.asarray(x0, float)
        self.window = []  # capacitors moved at each of the last nstate - 1 accepted points
        if qs is None:
            q = cap.charges(x0)
            self.Q = np.repeat(q[None, :], self.nstate, axis=0)  # charge ring, newest at r
            self.C = np.zeros((2, len(q)))  # capacitor currents, newest at slot rc
        else:  # a state of the full computation: every capacitor may still be moving
            self.Q = np.array(qs[:self.nstate])
            self.C = np.array([ccap, ccap])
            self.window = [np.arange(len(cap.a), dtype=self.cap_of.dtype)] * (self.nstate - 1)
        self.r = 0
        self.rc = 0
        self.hot = self.C[0] != 0.0  # trap: a capacitor with a current left
        # ... and those capacitors, ascending (capacitor indices as ``cap_of`` holds them)
        self.hot_idx = np.flatnonzero(self.hot).astype(self.cap_of.dtype)
        self._busy = np.zeros(len(cap.a) + 1, bool)  # ``_settle``'s, False between points
        # per-row state: residual, nonlinear value and slope (diagonal part), total diagonal
        self.F = np.zeros(n)
        self.fnl = np.zeros(n)
        self.nld = np.zeros(n)
        self.f0 = np.zeros(n)
        self.stamp = np.full(n, -1, np.int32)  # attempt at which f0 was last formed
        self.point = 0
        every = np.arange(n)
        self._nonlinear(every, x0)
        self.d = None
        self.lin_key = None
        self.margin = 0.0  # a lower bound of min(|d_i| - r_i), Varah's margin
        self.live = np.ones(n, bool)
        self.live_idx = every
        self._live_buf = every  # the array live_idx starts (``_extended``)
        self._sorted = True  # live_idx ascending (``_in_order``)
        self._clear_rest()
        self.xmin = float(np.abs(x0).min(initial=np.inf))  # a lower bound of min |x|, kept
        self.moved = np.zeros(n, bool)  # unknowns moved at the current point
        self.moved_list = []
        self.wave_rows = np.zeros(0, np.int64)
        self.ag0 = None
        self.trial_caps = None
        self.tau = 0.0
        self.x = x0  # the last accepted point
        self.last_moved = None  # the unknowns it changed (None: not known)
        self.before = {}  # counters of earlier latent points of the run (``counters``)
        self.points_done = 0

    # ------------------------------------------------------------------ latent scalars
    def _clear_rest(self):
        self.rest_n = 0
        self.rest_key = None  # the integration coefficients the latent rows rest under
        self.rest_cmax = 0.0  # their largest |c| = |F / d| under those coefficients
        self.rest_F = 0.0     # and their largest |F|

    def _rest_bound(self):
        """The largest |c| = |F| / |d| of the latent rows at this point, or inf when it is
        not known: under the coefficients they came to rest with, their residuals and
        diagonals repeat bit for bit (the same inputs, the same operations)."""
        if not self.rest_n:
            return 0.0
        return self.rest_cmax if self.key == self.rest_key else math.inf

    def _wake_all(self):
        """Make every row live; returns those that were latent."""
        new = np.flatnonzero(~self.live)
        self.live[:] = True
        self.live_idx = self._live_buf = np.arange(self.n)
        self._sorted = True
        self._clear_rest()
        return new

    def _wake(self, rows):
        """Make ``rows`` (distinct) live; returns those that were latent."""
        new = rows[~self.live[rows]]
        if new.size:
            self.live[new] = True
            # (appended: keeping them sorted cost 30 to 140 us a wake; ``_in_order`` sorts
            # them once a point)
            self.live_idx = self._extended(new)
            self._sorted = False
        return new

    def _in_order(self):
        """Sort the live rows in place when wakes appended some (``_wake``): the passes
        then walk each whole-array vector upwards. Appended, they made runs of a few dozen
        ascending rows each spanning the array, and the first iteration's pass cost about
        100 ns a row on a 512 x 512 array against 59 ns sorted (docs/engine.md). The order
        changes no number: each row is formed on its own, the maxima and minima taken over
        them are the same, and the front's sources make the same active set."""
        if not self._sorted:
            self.live_idx.sort(kind="stable")  # (ascending runs: timsort merges them)
            self._sorted = True

    def _extended(self, new):
        """``live_idx`` followed by ``new``: written after it into the array it starts when
        that has room (a view taken of the live rows before keeps its rows: within a point
        live_idx only grows, ``_in_order`` sorts it between points), else into a new one
        with room for as many again."""
        cur, buf = self.live_idx, self._live_buf
        m, k = cur.size, new.size
        if m + k > buf.size:
            buf = self._live_buf = np.empty(min(self.n, 2 * (m + k)), np.int64)
            buf[:m] = cur
        buf[m:m + k] = new
        return buf[:m + k]

    # ------------------------------------------------------------------ per point
    def formula(self, method, order, deltas):
        """ag0 of the step (the histories follow per row, ``_history``)."""
        ones, zeros = np.ones(1), np.zeros(1)
        ag0, _ = step_formula(method, order, deltas, [ones, ones], zeros)
        # the coefficients of the charges in the history: with ag0, what F's rows depend on
        w1 = step_formula(method, order, deltas, [ones, zeros], zeros)[1][0]
        w2 = step_formula(method, order, deltas, [zeros, ones], zeros)[1][0]
        self.ag0, self.w1, self.w2 = ag0, w1, w2
        self.key = (ag0, w1, w2, self.s.linear_version)
        self.form = (method, order, list(deltas))
        return ag0

    def _history(self, caps):
        """The history term h (ccap = ag0 q + h) of the capacitors ``caps``."""
        method, order, deltas = self.form
        nst = self.nstate
        qs = [self.Q[(self.r + k) % nst][caps] for k in range(2)]
        _, h = step_formula(method, order, deltas, qs, self.C[self.rc][caps])
        return h

    def _form_f0(self, rows):
        """f0 = hist - b on ``rows`` for this attempt (each row once per attempt)."""
        k = self._kernels()
        if k is not None:
            k.f0_rows(rows, *self._f0_args())
            return
        rows = rows[self.stamp[rows] != self.point]
        if not rows.size:
            return
        self.stamp[rows] = self.point
        k = self.cap_of[rows]
        hist = np.zeros(rows.size)
        has = k >= 0
        hist[has] = self._history(k[has])
        b = self.b_base[rows]
        if self.wave_rows.size:
            at = np.searchsorted(self.wave_rows, rows)
            at = np.minimum(at, self.wave_rows.size - 1)
            hit = self.wave_rows[at] == rows
            b[hit] = self.wave_vals[at[hit]]
        self.f0[rows] = hist - b

    def _f0_args(self):
        """The arguments of ``jitkernels.f0_rows`` after its rows: this attempt's state."""
        method, order, _ = self.form
        mode = 1 if order == 1 else (2 if method == "trap" else 3)
        nst = self.nstate
        return (self.stamp, self.point, self.cap_of, self.Q[self.r], self.Q[(self.r + 1) % nst],
                self.C[self.rc], mode, self.w1, self.w2, self.b_base, self.wave_rows,
                self.wave_vals, self.f0)

    def _fused(self):
        """The kernels with the fused passes (``jitkernels.live_rows``) when the one-law rows allow
        them, else None (the separate passes, or the NumPy code)."""
        k = jit.fused() if self._one_law and self._kernels() is not None else None
        if k is None:
            return None
        g, _, sign = self.groups[0]
        self._law = (g.pwl.xs, g.pwl.seg_slope, g.pwl.seg_icpt, sign)
        return k

    def _kernels(self):
        """``mna.jit``'s kernels once they are given (None before; False: not usable)."""
        k = self._jit
        if k is None:
            k = jit.kernels(self.n, work=ROW_WEIGHT * (self.row_work - self._jit_work))
            self._jit_work = self.row_work
            if k is not None:
                self._jit = k
        return k or None

    def _nonlinear(self, rows, x):
        """Values and slopes of the laws on ``rows``; returns the rows whose slope changed."""
        k = self._kernels() if self._one_law else None
        if k is not None:
            g, _, sign = self.groups[0]
            pwl = g.pwl
            m = k.pwl_rows(rows, x, pwl.xs, pwl.seg_slope, pwl.seg_icpt, sign, self.fnl,
                           self.nld, self._buffer("_changed", rows.size))
            return self._changed[:m].copy()
        acc = np.zeros(rows.size)
        der = np.zeros(rows.size)
        for (g, _, sign), e in zip(self.groups, self._elements()):
            k = e[rows]
            has = k >= 0
            kk = k[has]
            xv = x[rows[has]]
            slope, icpt = g.pwl.locate(kk, xv)[:2]
            val = slope * xv
            val += icpt
            acc[has] += val if sign > 0 else -val
            der[has] += slope if sign > 0 else -slope
        self.fnl[rows] = acc
        changed = rows[der != self.nld[rows]]
        self.nld[rows] = der
        return changed

    def _buffer(self, name, size):
        """The kernels' output array ``name``, at least ``size`` entries long (a call writes at
        most that many: the kernels do not check): a new one, twice as long up to n, when it
        is shorter. Only the entries a call writes are read."""
        buf = getattr(self, name)
        if buf.size < size:
            buf = np.empty(min(self.n, max(size, 2 * buf.size)), buf.dtype)
            setattr(self, name, buf)
        return buf

    def _elements(self):
        """Per group, the element of each row (-1: none), made on first use: only the NumPy
        laws read them (the kernels' one law has one element per row)."""
        if self.elem is None:
            self.elem = []
            for g, rows, _ in self.groups:
                e = np.full(self.n, -1, index_dtype(len(rows)))
                e[rows] = np.arange(len(rows))
                self.elem.append(e)
        return self.elem

    def _products(self, rows, x):
        """The matrix products of ``rows`` (n_diagonals, len(rows)), in the order the
        diagonal product adds them."""
        cols = rows[None, :] + self.offsets[:, None]
        ok = (cols >= 0) & (cols < self.n)
        vals = np.take_along_axis(self.jl.data, np.where(ok, cols, self.n), axis=1)
        return vals * x[np.where(ok, cols, 0)]

    def _residual(self, rows, x):
        """F on ``rows`` at x (f0 formed, law values current); as the full residual adds
        it: (f0 + fnl) then each diagonal's product."""
        if not rows.size:
            return
        self.row_work += rows.size
        k = self._kernels()
        if k is not None:
            k.residual_rows(rows, x, self.f0, self.fnl, self.offsets, self.jl.data, self.F)
            return
        for lo in range(0, rows.size, SLICE):  # row by row the same sums, in slices
            part = rows[lo:lo + SLICE]
            p = self._products(part, x)
            f = self.f0[part] + self.fnl[part]
            for k in range(len(p)):
                f += p[k]
            self.F[part] = f

    def _setup(self, ag0):
        """The linear part for ag0; the whole diagonal when it is new."""
        jl_data, jl = self.solver.linear_part(ag0)
        key = self.solver.linear_key
        if not isinstance(jl, DiagonalMatrix):
            raise Unsuitable()
        self.jl = jl
        self.offsets = self.s.matvec_layout.offsets.astype(np.int64)
        if key != self.lin_key:
            self.d = self.solver.linear_diagonal + self.nld
            if self.dom.setup(jl_data, self.d, None, key, False) is None:
                raise Unsuitable()
            self.margin = float((np.abs(self.d) - self.dom.offsum).min(initial=np.inf))
            self.lin_key = key
            self.solver.mode = None  # the solver's own Newton state is no longer valid
            self.solver.newton_memo = None

    def _slopes_changed(self, changed):
        if changed.size:
            self.d[changed] = self.solver.linear_diagonal[changed] + self.nld[changed]
            self.margin = min(self.margin, float((np.abs(self.d[changed]) -
                                                  self.dom.offsum[changed]).min()))
            if not self.dom.update_rows(self.d, changed):
                raise Unsuitable()

    def newton(self, tol, guess, t, max_iter, stats):
        """Newton at t from ``guess`` (a new array; ngspice's test, the update on the active
        set); returns the iterate the last residual was formed at. Raises NewtonFailure."""
        ag0 = self.ag0
        self.point += 1  # a new attempt: every live row forms f0 again
        self.b_base, self.wave_rows, self.wave_vals = self.s.source_parts(t)
        self._setup(ag0)
        x = guess.copy()
        self._in_order()
        rows = self.live_idx
        reltol = tol.reltol
        atol = tol.atol_min  # every unknown is a node voltage: one absolute tolerance
        for it in range(1, max_iter + 1):
            fused = self._fused()
            live = self.live_idx
            if fused is not None:  # law, f0, residual and min |x| in one pass (``jitkernels.live_rows``)
                m, lo = fused.live_rows(rows, live, x, *self._law, self.fnl, self.nld,
                                        self._buffer("_changed", rows.size),
                                        *self._f0_args(), self.offsets,
                                        self.jl.data, self.F, self.xmin)
                self._slopes_changed(self._changed[:m])
                self.xmin = min(self.xmin, lo)
            else:
                self._slopes_changed(self._nonlinear(rows, x))
                self.xmin = min(self.xmin, float(np.abs(x[live]).min(initial=self.xmin)))
            tau, log_q = front.threshold(self.dom.rho, self._budget(tol))
            self.tau = tau
            woke = self._rest_bound() > tau
            if woke:
                rows = self._wake_all()
                self._slopes_changed(self._nonlinear(rows, x))
                rows = self.live_idx
                live = self.live_idx
                tau, log_q = front.threshold(self.dom.rho, self._budget(tol))
                self.tau = tau
                self.full_iterations += 1
            if fused is None or woke:
                self._form_f0(rows)
                self._residual(rows, x)
            else:
                self.row_work += rows.size
            if fused is not None:  # max |F|, max |x| and the front's sources in one pass
                fmax, hi, nbig = fused.live_sources(live, self.F, x, self.dom.inv_d,
                                                    self.dom.position, tau,
                                                    self._buffer("_big", live.size),
                                                    self._buffer("_ac_big", live.size))
            else:
                fmax = float(np.abs(self.F[live]).max(initial=0.0))
            if it > 1 and self._surely_converged(tol, fmax):
                self.solver.skipped += 1
                stats["newton_iterations"] += it
                self.iterations += it
                return x
            if fused is not None:
                got = self._solve_sources(nbig, x, hi, tau, log_q)
            else:
                hi = float(np.abs(x[live]).max(initial=0.0))
                got = self._solve(live, x, hi, tau, log_q)
            self.solver.solves += 1
            if got is None:
                raise Unsuitable()
            act, y = got
            if self._update(act, y, x, reltol, atol, it > 1):
                stats["newton_iterations"] += it
                self.iterations += it
                return x
            # the rows that read a moved unknown form their residual again
            rows = self._reading(act, y)
            self._wake(rows)
            if fused is None:  # (the fused pass forms f0 with the law next iteration)
                self._form_f0(rows)
        stats["newton_iterations"] += max_iter
        self.iterations += max_iter
        xa = x[act] + y  # the last iterate before the update
        with np.errstate(invalid="ignore", divide="ignore"):
            lim = np.maximum(np.abs(x[act]), np.abs(xa)) * reltol + atol
            worst = int(act[np.argmax(np.abs(y) / lim)]) if act.size else 0
        raise NewtonFailure(worst, x)

    def _update(self, act, y, x, reltol, atol, check):
        """True when ``check`` and the update y on ``act`` passes ngspice's test (x is then
        left as it is); else x[act] -= y and the unknowns moved are recorded. Raises
        NewtonFailure when an updated value is not finite."""
        k = self._kernels()
        if k is not None:
            m = k.newton_update(act, y, x, reltol, atol, check, self.moved,
                                self._buffer("_changed", act.size))
            if m == -1:
                raise NewtonFailure(int(act[np.argmax(~np.isfinite(x[act] - y))]), None)
            if m == -2:
                return True
            if m:
                self.moved_list.append(self._changed[:m].copy())
            return False
        xa = x[act]
        xn = xa - y
        if not np.isfinite(xn).all():
            raise NewtonFailure(int(act[np.argmax(~np.isfinite(xn))]), None)
        if check:
            lim = np.maximum(np.abs(xn), np.abs(xa)) * reltol + atol
            if bool((np.abs(xn - xa) <= lim).all()):
                return True
        x[act] = xn
        mv = act[y != 0.0]
        new = mv[~self.moved[mv]]
        if new.size:
            self.moved[new] = True
            self.moved_list.append(new)
        return False

    def _reading(self, act, y):
        """The rows that read an unknown of ``act`` whose update is nonzero, each once."""
        k = self._kernels()
        if k is not None:
            self._token += 1
            m = k.reading_rows(act, y, self.col_ptr, self.col_rows, self._row_mark, self._token,
                               self._buffer("_rows_buf", min(self.n, act.size * self._col_max)))
            return self._rows_buf[:m].copy()
        mv = act[y != 0.0]
        if self.mark is None:
            self.mark = np.zeros(self.n, np.int64)
        return distinct(self.col_rows[ranges(self.col_ptr[mv], self.col_ptr[mv + 1])],
                        self.mark)

    def _surely_converged(self, tol, fmax_live):
        """Varah's bound ``DominantJacobian.within`` gives, in its first form: every update
        is within tolerance when max |F| / min(|d_i| - r_i) is at most the smallest
        tolerance (``fmax_live``: max |F| of the live rows; the latent rows' |F| and the
        margin are bounds kept as scalars)."""
        if not self.margin > 0.0:
            return False
        fmax = max(fmax_live, self._rest_fmax())
        return fmax / self.margin <= tol.reltol * self.xmin + tol.atol_min

    def _rest_fmax(self):
        """The largest |F| of the latent rows (they rest under these coefficients)."""
        return self.rest_F if self.rest_n else 0.0

    def _budget(self, tol):
        """The front's budget: ``front.BUDGET`` of a lower bound of the smallest tolerance."""
        return front.BUDGET * (tol.reltol * self.xmin + tol.atol_min)

    def _solve(self, live, x, hi, tau, log_q):
        """(unknowns, update) on the active set, or None (an LU would be needed)."""
        dom = self.dom
        ac = np.abs(self.F[live] * dom.inv_d[dom.position[live]])
        if tau > 0.0 and not (ac > tau).any():
            # no source anywhere: every |y*_i| <= tau / (1 - theta) <= BUDGET / 2, so the
            # update 0 is within the front's bound (the kept active set is not swept)
            dom.starts.skip()
            return np.zeros(0, np.int64), np.zeros(0)
        act = dom.front_set(live, ac, tau, log_q) if tau > 0.0 else None
        return self._solve_set(act, x, hi)

    def _solve_sources(self, nbig, x, hi, tau, log_q):
        """``_solve`` from the sources ``jitkernels.live_sources`` wrote (``nbig`` of them
        in ``_big``, ``_ac_big``): the same active set and update."""
        if tau > 0.0 and not nbig:  # no source anywhere (``_solve``)
            return np.zeros(0, np.int64), np.zeros(0)
        act = None
        if tau > 0.0:  # ``DominantJacobian.front_set`` on the sources found
            act = self.dom.reach.active_from(self._big[:nbig].copy(), self._ac_big[:nbig].copy(),
                                             tau, log_q, front.MAX_SHARE * len(self.dom.perm))
        return self._solve_set(act, x, hi)

    def _solve_set(self, act, x, hi):
        """(unknowns, update) on the active set ``act`` (None: every row), or None."""
        dom = self.dom
        if act is None:  # too large a set: every row, the full sweeps
            new = self._wake_all()
            if new.size:  # (their laws are current: their unknowns have not moved)
                self._form_f0(new)
                self._residual(new, x)
            y = dom.solve(self.F, hi, 0.0)
            if y is None:
                return None
            return np.arange(self.n), y
        members = dom.perm[act]
        new = self._wake(members)
        if new.size:  # latent rows the set reaches: their residual (each below tau)
            self._form_f0(new)
            self._residual(new, x)
        return dom.solve_rows(self.F, act, hi)

    def trial(self, x, every=False):
        """Charges and capacitor currents of the converged Newton result ``x``, on the
        capacitors that moved at this or one of the last points (``every``: on all)."""
        moved = np.concatenate(self.moved_list) if self.moved_list else np.zeros(0, np.int64)
        k = self.cap_of[moved]
        parts = [k[k >= 0]] + self.window
        if self.trap:
            parts.append(self.hot_idx)
        self.trial_x = x
        kern = None if every else self._kernels()
        if kern is not None:  # the same capacitors, charges and currents in one compiled pass
            parts = np.concatenate(parts)
            # (each capacitor once: at most as many as there are, however often ``parts``
            # names them; the views kept below hold these arrays whole)
            size = min(parts.size, len(self.cap_a))
            caps, q0, ccap0 = np.empty(size, self.cap_of.dtype), np.empty(size), np.empty(size)
            qa, qb, c1, mode, w1, w2 = self._f0_args()[3:9]  # (the history's inputs)
            m = kern.trial_charges(parts, self.cap_mark, self.cap_a, self.cap_c, x, self.ag0,
                                   qa, qb, c1, mode, w1, w2, caps, q0, ccap0)
            self.trial_caps = (caps[:m], k[k >= 0], q0[:m], ccap0[:m])
            return
        caps = np.arange(len(self.cap_a)) if every else distinct(np.concatenate(parts), self.cap_mark)
        q0 = self.cap_c[caps] * x[self.cap_a[caps]]
        self.trial_caps = (caps, k[k >= 0], q0, self.ag0 * q0 + self._history(caps))

    def lte(self, order, deltas, tols, cap=None):
        """``truncation_step`` over the capacitors of the trial (the others rest: their
        divided differences and currents are zero, so each allows trtol^(1/order) s)."""
        if (2.0 * deltas[0]) ** order > tols[3] and len(self.trial_caps[0]) < len(self.cap_a):
            self.trial(self.trial_x, every=True)  # a resting capacitor could bind
        caps, _, q0, ccap0 = self.trial_caps
        nst = self.nstate
        qs = [q0] + [self.Q[(self.r + k) % nst][caps] for k in range(min(order + 1, nst - 1))]
        d, k = truncation_step(self.form[0], order, qs, ccap0, self.C[self.rc][caps], deltas,
                               *tols, cap=cap)
        return d, (int(caps[k]) if k >= 0 else -1)

    def accept(self, x):
        """The trial becomes the newest point; rows that now rest leave the live set."""
        caps, moved_caps, q0, ccap0 = self.trial_caps
        nst = self.nstate
        self.r = (self.r - 1) % nst
        self.rc = 1 - self.rc
        old = self.C[1 - self.rc]
        kern = self._kernels()
        if kern is not None:  # the same rows and flags in one compiled pass
            hot_caps = np.empty(len(caps) if self.trap else 0, caps.dtype)
            m = kern.keep_trial(caps, q0, ccap0, self.Q[self.r], self.C[self.rc], old,
                                self.trap, self.hot, hot_caps)
            if self.trap:
                self.hot_idx = np.sort(hot_caps[:m], kind="stable")
        else:
            self.Q[self.r, caps] = q0
            self.C[self.rc, caps] = ccap0
            if self.trap:
                hot = (ccap0 != 0.0) | (old[caps] != 0.0)
                self.hot[caps] = hot
                # every hot capacitor is one of the trial's (``trial`` takes them all), the
                # old ones last and ascending: a stable sort merges in the new ones
                self.hot_idx = np.sort(caps[hot], kind="stable")
        self.window = ([moved_caps] + self.window)[:nst - 1]
        self.last_moved = np.zeros(0, np.int64)
        if self.moved_list:
            self.last_moved = np.concatenate(self.moved_list)
            self.moved[self.last_moved] = False
            self.moved_list = []
        self.x = x
        self.points_done += 1
        self._settle(x)

    def _settle(self, x):
        """Certify the live rows that can rest from the next point on (module text)."""
        self._in_order()
        live = self.live_idx
        if not live.size:
            return
        # capacitors whose history still moves: marked in ``_busy`` (False elsewhere, and
        # at its spare last entry, which rows without a capacitor read) for this pass only
        marked = list(self.window) + ([self.hot_idx] if self.trap else [])
        self._mark(marked, True)
        try:
            self._rest(live, self._busy)
        finally:
            self._mark(marked, False)

    def _mark(self, marked, value):
        """``_busy`` at the capacitors of each array of ``marked`` set to ``value`` (by a
        kernel once they are loaded: the NumPy scatters of three arrays of 4 160 int32
        indices, as the window of a 256 x 256 solve names, took 91 us against 17 us)."""
        kern = self._kernels()
        for caps in marked:
            if kern is not None:
                kern.set_flags(caps, self._busy, value)
            else:
                self._busy[caps] = value

    def _rest(self, live, busy):
        """``_settle``'s test of the live rows, ``busy`` marking the capacitors whose
        history still moves."""
        kern = self._kernels()
        if kern is not None:  # the same rows in one compiled pass (``jitkernels.settle_rows``)
            if self.rest_n and self.rest_key != self.key:
                return  # (not reached, as below)
            left = np.empty(live.size, np.int64)
            m, cmax, fmax, n_left = kern.settle_rows(
                live, self.cap_of, busy, self.keep_live, self.F, self.dom.inv_d,
                self.dom.position, SAFETY * self.tau, self.live, left)
            if m:
                self.rest_key = self.key
                self.rest_cmax = max(self.rest_cmax, cmax)
                self.rest_F = max(self.rest_F, fmax)
                self.rest_n += m
                self._live_buf = left
                self.live_idx = left[:n_left]
            return
        k = self.cap_of[live]
        quiet = ~busy[k]  # (k = -1 reads the spare False entry: no capacitor)
        quiet &= ~self.keep_live[live]
        cand = live[quiet]
        if not cand.size:
            return
        ac = np.abs(self.F[cand] * self.dom.inv_d[self.dom.position[cand]])
        ok = ac <= SAFETY * self.tau
        rest = cand[ok]
        if not rest.size:
            return
        if self.rest_n and self.rest_key != self.key:
            return  # (not reached: each iteration wakes them when the coefficients change)
        self.rest_key = self.key
        self.rest_cmax = max(self.rest_cmax, float(ac[ok].max()))
        self.rest_F = max(self.rest_F, float(np.abs(self.F[rest]).max()))
        self.rest_n += rest.size
        self.live[rest] = False
        self.live_idx = self._live_buf = live[self.live[live]]

    def switch(self):
        """True when the full computation would now be cheaper: too many live rows, once
        the rows have had the points they need to come to rest."""
        return self.points_done > self.nstate and self.live_idx.size > LIVE_MAX * self.n

    def handover(self):
        """(x, charges newest first, last capacitor currents, counters): the state the full
        computation (``points.FullPoints``) goes on from; these points are closed."""
        self.close()
        nst = self.nstate
        qs = [self.Q[(self.r + k) % nst].copy() for k in range(nst)]
        return self.x, qs, self.C[self.rc].copy(), self.counters()

    def counters(self):
        """Latent-point counters for the run's statistics."""
        out = dict(self.before)
        for key, val in (("latent_row_work", self.row_work),
                         ("latent_full_iterations", self.full_iterations),
                         ("latent_points", self.points_done), ("latent_stints", 1),
                         ("latent_iterations", self.iterations)):
            out[key] = out.get(key, 0) + val
        return out

    def close(self):
        """The solver's kept state no longer matches what its own Newton expects."""
        self.solver.mode = None
        self.solver.newton_memo = None
        self.dom.forget()

