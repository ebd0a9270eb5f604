"""Integration formulas as coefficient sets, and the charge-based truncation error (LTE).

Backward Euler (gear or trap at order 1), trapezoidal and variable-step Gear (BDF2) at order
2, as in ngspice's NIcomCof/NIintegrate.
The LTE estimate follows ngspice's CKTterr: divided differences of the capacitor charges.
"""

import math

import numpy as np

from . import jit

TRAP_COEFF = (0.5, 0.08333333333)
GEAR_COEFF = (0.5, 0.2222222222, 0.1363636364, 0.096, 0.07299270073, 0.05830903790)


def step_formula(method, order, deltas, qs, ccap1):
    """Coefficient ag0 and per-capacitor history h so that ccap = ag0*q + h at the new point.

    ``deltas``: step sizes newest first (deltas[0] is the step being taken); ``qs``: charges at
    the accepted points, newest first; ``ccap1``: capacitor currents at the last point.
    Backward Euler: ccap = (q - q1)/h0. Trapezoidal (order 2): ccap = 2/h0 (q - q1) - ccap1.
    Gear order 2 (variable-step BDF2): ccap = ag0 q + ag1 q1 + ag2 q2.
    """
    h0 = deltas[0]
    if order == 1:
        ag0 = 1.0 / h0
        return ag0, -ag0 * qs[0]
    if method == "trap":
        ag0 = 2.0 / h0
        return ag0, -ag0 * qs[0] - ccap1
    h1 = deltas[1]
    ag0 = (2.0 * h0 + h1) / (h0 * (h0 + h1))
    ag1 = -(h0 + h1) / (h0 * h1)
    ag2 = h0 / (h1 * (h0 + h1))
    return ag0, ag1 * qs[0] + ag2 * qs[1]


class _Parts:
    """|a| and (a - b) / d of the last few charge and current arrays, kept by identity (a
    point's newest arrays are the next point's older ones; none is changed in place), and
    scratch arrays for the LTE's intermediate results."""

    def __init__(self):
        self._abs, self._slope = [], []  # newest first
        self._scratch = ()

    def abs(self, a):
        for key, v in self._abs:
            if key is a:
                return v
        v = np.abs(a)
        self._abs = [(a, v)] + self._abs[:3]
        return v

    def slope(self, a, b, d):
        for ka, kb, kd, v in self._slope:
            if ka is a and kb is b and kd == d:
                return v
        v = (a - b) / d
        self._slope = [(a, b, d, v)] + self._slope[:5]  # two levels of order 2's differences
        return v

    def scratch(self, n):
        """Three float arrays of length n, overwritten by every call."""
        if not self._scratch or len(self._scratch[0]) != n:
            self._scratch = (np.empty(n), np.empty(n), np.empty(n))
        return self._scratch


def _allows(cap, work, q0_abs, reltol, abstol, chgtol, trtol, delta, factor, order=1):
    """True when every capacitor's LTE step at ``order`` (1 or 2), as ``truncation_step``
    computes it, is at least ``cap``: its smallest tolerance is at least max(abstol, reltol
    max(min |q0|, chgtol) / delta) and its largest error factor * max |dd| (``work``: the
    divided differences), and rounding is monotone, so this quotient, rounded the same way,
    is at most every capacitor's (at order 2 its square root too: sqrt is monotone)."""
    return _allows_within(cap, float(work.max()), float(work.min()), float(q0_abs.min()),
                          reltol, abstol, chgtol, trtol, delta, factor, order)


def _allows_within(cap, hi, lo, q_min, reltol, abstol, chgtol, trtol, delta, factor, order):
    """``_allows`` from the divided differences' largest and smallest entries ``hi``, ``lo``
    and min |q0| ``q_min``."""
    w = max(factor * max(hi, -lo), abstol)
    if not w > 0.0:  # abstol 0 and no error: the quotients decide
        return False
    t = max(abstol, max(q_min, chgtol) * reltol / delta)
    bound = t * trtol / w
    return (bound if order == 1 else math.sqrt(bound) if bound >= 0 else -1.0) >= cap


def truncation_step(method, order, qs, ccap0, ccap1, deltas, reltol, abstol, chgtol, trtol,
                    parts=None, cap=None):
    """Largest step the LTE of every capacitor allows (ngspice CKTterr, minimised).

    ``qs``: charges at the newest order+2 points, newest first; ``deltas``: the last
    order+1 step sizes, newest first; ``parts``: a ``_Parts`` to reuse pieces across calls.
    Intermediate results go to scratch arrays, each operation as written in CKTterr (the
    products and sums only swap their operands, which IEEE arithmetic allows exactly).
    ``cap``: a step the caller never exceeds; (cap, -1) when a bound proves every capacitor
    allows at least that much (at orders 1 and 2, without the per-capacitor quotients).
    """
    parts = parts or _Parts()
    if len(ccap0) == 0:
        return np.inf, -1
    tol, work, qtol = parts.scratch(len(ccap0))
    factor = TRAP_COEFF[order - 1] if method == "trap" else GEAR_COEFF[order - 1]
    k = jit.kernels(len(ccap0)) if order <= 2 else None
    if k is not None:  # the same arithmetic in two compiled passes
        d0 = deltas[0]
        if order == 1:
            hi, lo, q_min = k.lte_differences(qs[0], qs[1], qs[2], d0, deltas[1], work)
        else:
            hi, lo, q_min = k.lte_differences2(qs[0], qs[1], qs[2], qs[3], d0, deltas[1],
                                               deltas[2], work)
        if cap is not None and _allows_within(cap, hi, lo, q_min, reltol, abstol, chgtol,
                                              trtol, d0, factor, order):
            return cap, -1
        d, i = k.lte_steps(work, qs[0], qs[1], ccap0, ccap1, reltol, abstol, chgtol, trtol,
                           d0, factor)
        return float(d if order == 1 else np.sqrt(d)), i
    if order == 1:  # second divided difference, written out
        d0, d1 = deltas[0], deltas[1]
        np.subtract(parts.slope(qs[0], qs[1], d0), parts.slope(qs[1], qs[2], d1), out=work)
        work /= d0 + d1
        if cap is not None and _allows(cap, work, parts.abs(qs[0]), reltol, abstol, chgtol,
                                       trtol, d0, factor):
            return cap, -1
    elif order == 2:  # the loop below for order 2, written out: each level's newest
        # difference is new, the older ones are the last point's (kept by identity)
        d0, d1, d2 = deltas[0], deltas[1], deltas[2]
        s0, s1 = parts.slope(qs[0], qs[1], d0), parts.slope(qs[1], qs[2], d1)
        u1 = parts.slope(s1, parts.slope(qs[2], qs[3], d2), d2 + d1)
        np.subtract(parts.slope(s0, s1, d1 + d0), u1, out=work)
        work /= (d2 + d1) + d0
        if cap is not None and _allows(cap, work, parts.abs(qs[0]), reltol, abstol, chgtol,
                                       trtol, d0, factor, order=2):
            return cap, -1
    else:
        diff = list(qs[: order + 2])
        dt = list(deltas[: order + 1])
        j = order
        while True:
            for i in range(j + 1):
                diff[i] = (diff[i] - diff[i + 1]) / dt[i]
            j -= 1
            if j < 0:
                break
            for i in range(j + 1):
                dt[i] = dt[i + 1] + deltas[i]
        np.copyto(work, diff[0])
    # tol = max(abstol + reltol max(|i0|, |i1|), reltol max(|q0|, |q1|, chgtol) / delta)
    np.maximum(parts.abs(ccap0), parts.abs(ccap1), out=tol)
    tol *= reltol
    tol += abstol
    np.maximum(parts.abs(qs[0]), parts.abs(qs[1]), out=qtol)
    np.maximum(qtol, chgtol, out=qtol)
    qtol *= reltol
    qtol /= deltas[0]
    np.maximum(tol, qtol, out=tol)
    # dels = trtol tol / max(abstol, factor |dd|)
    np.abs(work, out=work)
    work *= factor
    np.maximum(work, abstol, out=work)
    tol *= trtol
    tol /= work
    k = int(tol.argmin())  # the method: np.argmin's Python wrapper costs each point
    d = tol[k]
    if order == 2:
        d = np.sqrt(d)
    elif order > 2:
        d = np.exp(np.log(d) / order)
    return float(d), k


def _same(a, b):
    """Whether arrays ``a`` and ``b`` hold the same values (at once when one object; by
    ``jit.same``, which stops at the first difference once the kernels are loaded)."""
    return a is b or jit.same(a, b)


class TruncationMemo:
    """``truncation_step`` that returns its last result when called again with the same charge
    arrays (the same objects: a resting circuit repeats its point), equal capacitor currents
    (often the same objects, ``points.FullPoints``) and the same steps and order; otherwise
    computes."""

    def __init__(self):
        self._last = None
        self._parts = _Parts()

    def __call__(self, method, order, qs, ccap0, ccap1, deltas, *tols, cap=None):
        key = (method, order, tuple(deltas[: order + 1]), tols, cap)
        last = self._last
        if last is not None and last[0] == key and \
                all(a is b for a, b in zip(qs[: order + 2], last[1])) and \
                _same(ccap0, last[2]) and _same(ccap1, last[3]):
            return last[4]
        out = truncation_step(method, order, qs, ccap0, ccap1, deltas, *tols,
                              parts=self._parts, cap=cap)
        self._last = (key, list(qs[: order + 2]), ccap0, ccap1, out)
        return out
