"""Newton-Raphson for one operating or time point, with ngspice's convergence test.

The Jacobian is ``J = G + ag0*C + dI_nl/dx (+ diagonal holds)``, always taken at the current
iterate; ``mna.linsolve.LinearSolver`` solves with it exactly while factorising rarely.
Reusing stale factors (chord Newton) is deliberately not done: its converged iterates carry
errors of the order of the tolerance, which accumulate along a trigger wave (11 ns over 20
cells in a test). Convergence is ngspice's test on successive iterates: |x_new - x_old| <=
reltol*max(|x_new|, |x_old|) + vntol for node voltages (abstol for branch currents), never on
the first iteration.

There is no separate B-source test, as in ngspice 39: its ASRCconvTest re-evaluates each B
source at CKTrhsOld, the vector the same iteration's load evaluated it at and stored as
ASRCprev_value, so the two values are equal and the test cannot fail (an iterate whose nodes
pass while its B currents moved since the previous load is accepted; tests/mna/test_bsource_conv.py
checks this against ngspice's own iteration count).
"""

import numpy as np

from . import front, jit
from .kernels import DiagonalMatrix, add_matvec, finite


class Tolerances:
    """reltol, vntol, abstol and the per-unknown absolute tolerance vector."""

    def __init__(self, system, reltol=1e-3, vntol=1e-6, abstol=1e-12):
        self.reltol = reltol
        self.atol = np.where(system.is_voltage, vntol, abstol)
        self.atol_min = float(np.min(self.atol)) if len(self.atol) else 0.0
        self.atol_max = float(np.max(self.atol)) if len(self.atol) else 0.0

    def tolerance(self, x_new, abs_old):
        """reltol * max(|x_new|, |x_old|) + atol per unknown (``abs_old``: |x_old|)."""
        tol = np.abs(x_new)
        np.maximum(tol, abs_old, out=tol)
        tol *= self.reltol
        tol += self.atol
        return tol

    def converged(self, x_new, x_old, abs_old=None, lo=None):
        """ngspice's test on every unknown; ``abs_old``: |x_old| if already at hand, ``lo``
        its minimum. Every tolerance is at least reltol * lo + atol_min (rounding is
        monotone), so an update within that passes without the per-unknown tolerances."""
        if abs_old is None:
            abs_old = np.abs(x_old)
        d = np.subtract(x_new, x_old)
        np.abs(d, out=d)
        if len(d):
            if lo is None:
                lo = float(abs_old.min())
            if float(d.max()) <= self.reltol * lo + self.atol_min:
                return True
        return bool((d <= self.tolerance(x_new, abs_old)).all())

    def worst(self, x_new, x_old):
        """Index of the unknown farthest outside its tolerance."""
        tol = self.tolerance(x_new, np.abs(x_old))
        with np.errstate(invalid="ignore"):
            r = np.abs(x_new - x_old) / tol
        r = np.where(np.isfinite(r), r, np.inf)
        return int(np.argmax(r))


QUIET = 1e-12  # a first Newton update provably below this fraction of the tolerance is zero


class TolVec:
    """The per-unknown tolerance ``scale * (reltol |x| + atol)``, built only when a bound needs
    it unknown by unknown; ``floor`` is at most and ``ceiling`` at least each of its entries
    (rounding is monotone); ``lo``: min |x| (another TolVec's of the same |x|), if known."""

    def __init__(self, tol, abs_x, scale=1.0, lo=None, hi=None):
        self._tol, self._abs_x, self._scale = tol, abs_x, scale
        self._full, self._hi = None, hi
        if lo is None:
            lo = float(abs_x.min()) if len(abs_x) else 0.0
        self.lo = lo
        self.floor = scale * (tol.reltol * lo + tol.atol_min)

    @property
    def hi(self):
        """max |x|, computed once."""
        if self._hi is None:
            self._hi = float(self._abs_x.max()) if len(self._abs_x) else 0.0
        return self._hi

    @property
    def ceiling(self):
        return self._scale * (self._tol.reltol * self.hi + self._tol.atol_max)

    @property
    def parts(self):
        """(reltol, atol, |x|, scale): what ``full`` is formed from (for a compiled test)."""
        return self._tol.reltol, self._tol.atol, self._abs_x, self._scale

    @property
    def full(self):
        if self._full is None:
            v = self._tol.reltol * self._abs_x + self._tol.atol
            self._full = v if self._scale == 1.0 else self._scale * v
        return self._full


def _first_bad_row(system, jd):
    """Unknown whose Jacobian row holds the first non-finite entry."""
    k = int(np.argmax(~np.isfinite(jd)))
    return int(system.indices[k])


class NewtonFailure(Exception):
    """Newton did not converge: the worst unknown, and the last iterate evaluated (or None).

    ``culprit`` names the B source whose value or derivative was not finite, if one was."""

    def __init__(self, worst, x=None, culprit=None):
        super().__init__(worst)
        self.worst = worst
        self.x = x
        self.culprit = culprit


def nonfinite_source(system, x):
    """(output unknown, text) of the first B source whose value or derivative is not finite
    at the unknowns ``x``, or None. Evaluated again group by group, on failure only."""
    x_ext = np.append(x, 0.0)  # ground read as index -1
    for groups, typ in ((system.bgroups, "I"), (system.bvgroups, "V")):
        for g in groups:
            val, der = g.eval(x_ext)
            with np.errstate(invalid="ignore"):
                bad = ~np.isfinite(val) | ~np.isfinite(der).all(axis=1)
            if not bad.any():
                continue
            k = int(np.argmax(bad))
            inputs = ", ".join(f"V({system.unknown_name(i)})={x_ext[i]:.6g}"
                               for i in dict.fromkeys(g.vin[k].tolist()) if i >= 0)
            what = "value" if not np.isfinite(val[k]) else "derivative"
            text = (f"B source {g.names[k]}: {typ}= expression has a {what} of "
                    f"{val[k] if what == 'value' else der[k].tolist()} at {inputs or 'no input'}")
            if typ == "V":
                out = int(g.branch[k])
            else:
                out = int(g.pos[k]) if g.pos[k] >= 0 else int(g.neg[k])
            return out, text
    return None


def _failure(system, x, worst):
    """NewtonFailure at iterate ``x``, naming the B source that went non-finite if any."""
    found = nonfinite_source(system, x)
    if found is None:
        return NewtonFailure(worst)
    return NewtonFailure(found[0], culprit=found[1])


MEMO_CALLS = 2  # Newton calls remembered: a resting circuit may alternate between two points


def newton(system, solver, tol, x0, ag0, hist, b, max_iter=100, extra_diag=None, stats=None,
           dc=False, init=None):
    """``_newton``, or a remembered result again when every input is bit-identical to one of
    the last ``MEMO_CALLS`` calls'.

    A resting circuit repeats the same time point exactly (same start, history, sources and
    solver state), or alternates between two (the MOS-gated arrays do, by an ulp at a few
    unknowns); Newton is deterministic when no LU is involved, so the repeat is returned
    without recomputing it. Counted as ``newton_reused``. ``init``: how stateful devices'
    first load starts (``System.start_load``); their state is an input too, and a reused
    call leaves them the state its own run left (``_Memo``).
    An input that is the very array of a remembered call is equal to it (the engine never
    changes an array it handed on, and a remembered call had finite inputs: NaN never
    compares).
    """
    lin = solver.linear_part(ag0, extra_diag)
    if system.stateful:
        system.start_load(init)
    entry = _Memo.entry_of(system, solver)
    key = (solver.linear_key, dc, max_iter, tol)
    memo = solver.newton_memo or ()
    if entry is not None:
        for m in memo:
            if m.matches(system, solver, key, entry, (x0, hist, b)):
                if stats is not None:
                    stats["newton_reused"] = stats.get("newton_reused", 0) + 1
                m.restore(system)
                return m.out
    lu_before = solver.lu_uses
    solver.newton_memo = None
    out = _newton(system, solver, tol, x0, lin, hist, b, max_iter, stats, dc)
    if entry is not None and solver.lu_uses == lu_before:
        kept = tuple(m for m in memo if m.exit == solver.lu_uses)[:MEMO_CALLS - 1]
        solver.newton_memo = (_Memo(system, solver, key, entry, (x0, hist, b), out),) + kept
    return out


class _Memo:
    """One remembered Newton call: its key, entry state, inputs, result, and what it left.

    The entry state is the solver's (``LinearSolver.state_token``: what the first iteration's
    solve reads) and, with stateful devices, theirs (``System.device_entry``: what their
    first load reads besides the iterate). A stateful system's Newton sets the solver up
    anew at each iteration (every load's derivative arrays are new arrays), so its entry
    token is only that no LU was used since (``lu_uses``); its front's active sets and warm
    starts would be state too, so it is remembered only without them. A reuse restores the
    devices' state to the one the call left (the recomputation would leave the same); a
    stateless call is reused only where the solver already holds the state the call left."""

    __slots__ = ("key", "entry", "inputs", "out", "left", "devices", "exit")

    def __init__(self, system, solver, key, entry, inputs, out):
        self.key, self.entry, self.inputs, self.out = key, entry, inputs, out
        self.exit = solver.lu_uses
        self.left = None if system.stateful else solver.state_token()
        self.devices = system.device_exit() if system.stateful else None

    @staticmethod
    def entry_of(system, solver):
        """The entry state of a call now, or None when no call may be remembered."""
        if not system.stateful:
            return solver.state_token()
        if front.forced() or not solver.dominant.starts.idle():
            return None
        return system.device_entry()

    def matches(self, system, solver, key, entry, inputs):
        if self.key != key or solver.lu_uses != self.exit or not all(
                a is m or jit.same(a, m) for a, m in zip(inputs, self.inputs)):
            return False
        if system.stateful:
            return system.same_device_entry(entry, self.entry)
        return solver.same_state(entry, self.entry) and solver.same_state(entry, self.left)

    def restore(self, system):
        if self.devices is not None:
            system.restore_devices(self.devices)


def _residual_kernel(system, jl):
    """The compiled kernels (``jit.kernels``, asked for an array of ``system.n`` unknowns)
    when the linear part is stored by diagonals, else None (the NumPy code)."""
    if not isinstance(jl, DiagonalMatrix):
        return None
    return jit.kernels(system.n)


def _newton(system, solver, tol, x0, lin, hist, b, max_iter, stats, dc):
    """Solve F(x) = (G + ag0 C) x + hist + I_nl(x) - b = 0 by Newton from x0.

    Every update uses the Jacobian at the current iterate (the LU is reused only while that
    Jacobian is unchanged). Returns (x, iterations) where x is the last iterate the circuit
    was evaluated at, as in ngspice. When the update is provably within tolerance
    (``LinearSolver.surely_converged``) the solve is skipped: the outcome is the same.
    The first iteration never converges. With ``dc`` (the operating point) ngspice's
    INITFIX phase comes first: its first passing test only switches to INITFLOAT, and the next
    passing test converges.
    With stateful devices (MOSFETs) no solve is skipped, and an iterate whose load limited a
    device voltage does not converge (ngspice's CKTnoncon; their own tests, MOS1convTest,
    have no effect in ngspice 39, see ``devices.mosfet``).
    Raises NewtonFailure when max_iter is exceeded or an iterate is not finite.
    """
    jl_data, jl = lin  # solver.linear_part(ag0, extra_diag), taken by newton()
    lin_key = solver.linear_key
    f0 = hist - b  # the part of F that does not depend on x
    x = x0
    last = None
    floating = not dc
    x_ext = np.zeros(system.n + 1) if system.nl_reads_ground else None
    bounds = not system.stateful
    k = _residual_kernel(system, jl)
    if k is not None:  # F and |x| of every iteration, written in place
        F, abs_x = np.empty(system.n), np.empty(system.n)
    lo = hi = None  # min |x|, max |x| when the compiled residual gave them
    for it in range(1, max_iter + 1):
        # the B sources and the residual in one compiled call where it applies
        fused = None if k is None or x_ext is not None else \
            system.law_residual(x, k, f0, jl, F, abs_x)
        if fused is not None:
            ders, lo, hi = fused
        else:
            if x_ext is not None:
                x_ext[:-1] = x
            fnl, ders = system.nonlinear(x if x_ext is None else x_ext)
            if k is not None:
                lo, hi = k.newton_residual(f0, fnl, jl.offsets, jl.data, x, F, abs_x)
            else:
                abs_x = np.abs(x)
                F = f0 + fnl
                add_matvec(jl, x, F)
        same = solver.matches(lin_key, ders)
        jnl = None if same else system.nl_jacobian(ders)
        if jnl is not None and not jnl.finite():
            raise _failure(system, x, _first_bad_row(system, jnl.data))
        tv = None  # the bound's tolerances; its max |x| also scales the solve
        if it > 1 and floating and bounds and solver.can_bound(lin_key):
            tv = TolVec(tol, abs_x, lo=lo, hi=hi)
            if solver.surely_converged(F, jnl, tv):
                solver.skipped += 1
                if stats is not None:
                    stats["newton_iterations"] += it
                return x, it
        quiet = False
        if it == 1 and floating and bounds and solver.can_bound(lin_key):
            tv = TolVec(tol, abs_x, QUIET, lo, hi)
            quiet = solver.surely_converged(F, jnl, tv)
        if quiet:
            # a resting circuit: the first update is provably below 1e-12 of the tolerance,
            # far below what the solve itself resolves, so x1 = x0 without solving
            solver.skipped += 1
            x_new = x
        else:
            if not same:
                solver.prepare(jl_data, lin_key, ders, jnl)
            # the scale of the dominant solve (the LU's solve does not read it)
            scale = 0.0 if solver.mode != "dominant" else hi if hi is not None else \
                tv.hi if tv is not None else float(abs_x.max(initial=0.0))
            # updates provably below front.BUDGET of every unknown's tolerance may be left
            # out where the sweeps need not reach (``mna.front``); with stateful devices,
            # of the swept unknowns' (``LinearSolver.swept_budget``); the LU's solve reads none
            floor = 0.0 if solver.mode != "dominant" else \
                TolVec(tol, abs_x, front.BUDGET, lo if tv is None else tv.lo).floor \
                if bounds else solver.swept_budget(tol, abs_x)
            y = solver.solve(F, scale, floor)
        lo_x = lo if tv is None else tv.lo
        if k is not None and not quiet:  # the update, its finiteness and the test in one call
            x_new = np.empty(system.n)
            step = k.newton_step(x, y, x_new, it > 1, abs_x, tol.reltol, tol.atol,
                                 tol.reltol * lo_x + tol.atol_min)
            passed = step == 1
        else:
            if not quiet:
                x_new = x - y
            step = 0 if finite(x_new) else -1
            passed = it > 1 and step == 0 and tol.converged(x_new, x, abs_x, lo_x)
        if step < 0:
            raise _failure(system, x, int(np.argmax(~np.isfinite(x_new))))
        if passed and (bounds or system.devices_converged()):
            if floating:
                # ngspice keeps the iterate its last load was evaluated at (CKTrhsOld):
                # device states and the output belong to x, not to the final solve's x_new
                if stats is not None:
                    stats["newton_iterations"] += it
                return x, it
            floating = True  # INITFIX -> INITFLOAT
        last = (x_new, x)
        x = x_new
    loads = max_iter
    if not bounds:
        # ngspice gives up only after one more load (NIiter tests iterno > maxIter after
        # it): the devices' state then comes from that load, as the retry will see it
        if x_ext is not None:
            x_ext[:-1] = x
        system.nonlinear(x if x_ext is None else x_ext)
        loads += 1
    if stats is not None:
        stats["newton_iterations"] += loads
    raise NewtonFailure(tol.worst(*last), x)
