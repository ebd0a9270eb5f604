"""Piecewise-linear functions of one variable: tables, the closed abs() sum, fast evaluation.

A PWL law is given by breakpoints ``xs`` (strictly increasing) and values ``ys``; beyond the
ends it extrapolates linearly, as ngspice's ``pwl()`` does. The same law can be written in
the canonical closed form ``a + b*x + sum_k c_k*|x - x_k|`` over the interior breakpoints,
which ngspice and Xyce both accept.
"""

from dataclasses import dataclass

import numpy as np

FEW_X = 64  # up to this many abscissas, segment() searches instead of comparing


@dataclass(frozen=True)
class PwlTable:
    """Breakpoints ``xs`` and values ``ys`` (tuples of floats), linear extrapolation."""

    xs: tuple
    ys: tuple

    def __post_init__(self):
        if len(self.xs) != len(self.ys) or len(self.xs) < 2:
            raise ValueError("a PWL table needs at least two (x, y) points")
        if any(b <= a for a, b in zip(self.xs, self.xs[1:])):
            raise ValueError("PWL abscissas must be strictly increasing")

    @property
    def slopes(self):
        """Slope of each segment, len(xs) - 1 values."""
        x, y = np.asarray(self.xs), np.asarray(self.ys)
        return np.diff(y) / np.diff(x)

    def __call__(self, x):
        """Value at ``x`` (scalar or array), linear beyond the ends."""
        return self.evaluator()(np.asarray(x, dtype=float))[0]

    def evaluator(self):
        """Return ``f(x) -> (value, slope)`` vectorised over arrays."""
        return PwlEvaluator(self.xs, self.ys)

    def abs_sum(self):
        """Closed form: ``(a, b, ((c_k, x_k), ...))`` with f(x) = a + b x + sum c_k |x - x_k|."""
        s = self.slopes
        b = float(0.5 * (s[0] + s[-1]))
        terms = tuple((float(0.5 * (s[k] - s[k - 1])), float(self.xs[k])) for k in range(1, len(s)))
        x0, y0 = self.xs[0], self.ys[0]
        a = float(y0 - b * x0 - sum(c * abs(x0 - xk) for c, xk in terms))
        return a, b, terms


class PwlEvaluator:
    """Vectorised value and slope of a PWL law; segment index = number of breakpoints <= x.

    The segments of the last call are kept: when every x is still inside its segment (as at
    most Newton iterations of a cell array), slopes and intercepts are not looked up again.
    Given compiled kernels (``kernels``, set by the engine to ``mna.jit.kernels``: numba,
    large arrays) a call after the first is one compiled pass, with the same numbers.
    """

    kernels = None  # (size, work) -> the compiled kernels or None; None here: NumPy only
    _jit = None  # ``kernels()`` once given (False: never), asked at each kept call

    def __init__(self, xs, ys):
        self.xs = np.asarray(xs, dtype=float)
        ys = np.asarray(ys, dtype=float)
        slopes = np.diff(ys) / np.diff(self.xs)
        # segment k covers [xs[k-1], xs[k]); index 0 and len(xs) are the extrapolated ends
        self.seg_slope = np.concatenate(([slopes[0]], slopes, [slopes[-1]]))
        x_left = np.concatenate(([self.xs[0]], self.xs))
        y_left = np.concatenate(([ys[0]], ys))
        self.seg_icpt = y_left - self.seg_slope * x_left
        self.seg_lo = np.concatenate(([-np.inf], self.xs))
        self.seg_hi = np.concatenate((self.xs, [np.inf]))
        self._last = None  # (slope, intercept, lower end, upper end) of each x's segment

    def segment(self, x):
        """Segment index of each x: the count of breakpoints <= x (``searchsorted`` side
        right, without its branches: a few byte-wide comparisons are about 2x faster on an
        array's worth of x; for a few x, searchsorted's one call is faster)."""
        if len(self.xs) > 255 or x.size <= FEW_X:
            return np.searchsorted(self.xs, x, side="right")
        k = (x >= self.xs[0]).view(np.uint8).copy()
        for v in self.xs[1:]:
            k += (x >= v).view(np.uint8)
        return k.astype(np.intp)

    def locate(self, idx, x):
        """(slope, intercept, lower end, upper end) of the segments of ``x``, the values of
        the elements ``idx`` (``PwlRows``: each row's own law)."""
        return self._locate(idx, x)

    def _locate(self, idx, x):
        """(slope, intercept, lower end, upper end) of the segments of ``x`` (the elements
        ``idx``; one law for all, so ``idx`` does not matter here)."""
        k = self.segment(x)
        return tuple(t.take(k) for t in (self.seg_slope, self.seg_icpt, self.seg_lo, self.seg_hi))

    def _kernels(self, size):
        if self._jit is None and self.kernels is not None:
            self._jit = self.kernels(size, work=size)
        return self._jit

    @property
    def tables(self):
        """(breakpoints, and per segment: slope, intercept, lower and upper end), as the
        compiled pass reads them."""
        return self.xs, self.seg_slope, self.seg_icpt, self.seg_lo, self.seg_hi

    def kept(self, x):
        """The kept segments (slope, intercept, lower end, upper end) when a call at ``x``
        would be the compiled pass (kernels given already, segments kept at this shape,
        ``x`` 1-d doubles), else None; with ``moved`` (its slopes when some x left its
        segment) the same call done elsewhere (``jitkernels.law_residual``)."""
        last = self._last
        if not self._jit or last is None or last[0].shape != x.shape or x.ndim != 1 or \
                x.dtype != np.float64:
            return None
        return last

    def moved(self, new_slope):
        """Take up the slopes of a compiled pass some x of which left its segment (the
        other kept arrays it updated in place)."""
        self._last = (new_slope,) + self._last[1:]

    @property
    def slope(self):
        """The kept segments' slopes (the last call's derivative array)."""
        return self._last[0]

    def __call__(self, x):
        last = self._last
        if last is None or last[0].shape != x.shape:
            last = self._locate(slice(None), x)
        elif x.ndim == 1 and x.dtype == np.float64 and self._kernels(x.size):
            val, new = np.empty(x.shape), np.empty(x.shape)
            if self._jit.pwl_keep(x, *last, *self.tables, val, new):
                self.moved(new)
                last = self._last
            return val, last[0]
        else:
            moved = np.flatnonzero((x < last[2]) | (x >= last[3]))
            if moved.size:  # new slopes: the old ones may be held as derivatives
                new = self._locate(moved, x[moved])
                last = (last[0].copy(),) + last[1:]  # the other arrays are this object's own
                for a, b in zip(last, new):
                    a[moved] = b
        self._last = last
        slope, icpt = last[0], last[1]
        val = slope * x
        val += icpt
        return val, slope


class PwlRows(PwlEvaluator):
    """Value and slope of m PWL laws with K breakpoints each, one law per element (row).

    Segment j of row i covers [bp[i, j-1], bp[i, j]) (the ends extrapolate linearly), with
    slope ``slope[i, j]`` and intercept ``icpt[i, j]``; segments are kept between calls as
    ``PwlEvaluator`` keeps them.
    """

    def __init__(self, bp, slope, icpt):
        inf = np.full((bp.shape[0], 1), np.inf)
        self.bp = bp
        self._seg = (slope, icpt, np.hstack((-inf, bp)), np.hstack((bp, inf)))
        self._jit = False  # rows of laws: the NumPy path
        self._last = None

    @classmethod
    def from_tables(cls, xs, ys):
        """Rows of tables ``xs``, ``ys`` (m, K), as ``PwlEvaluator`` builds one table."""
        s = np.diff(ys, axis=1) / np.diff(xs, axis=1)
        slope = np.hstack((s[:, :1], s, s[:, -1:]))
        icpt = np.hstack((ys[:, :1], ys)) - slope * np.hstack((xs[:, :1], xs))
        return cls(np.ascontiguousarray(xs), slope, icpt)

    @classmethod
    def from_abs_sums(cls, a, b, c, x):
        """Rows of f(v) = a + b v + sum_k c_k |v - x_k| (a, b (m,); c, x (m, K))."""
        order = np.argsort(x, axis=1, kind="stable")
        x = np.take_along_axis(x, order, 1)
        c = np.take_along_axis(c, order, 1)
        zero = np.zeros((len(a), 1))
        cum = np.hstack((zero, np.cumsum(c, axis=1)))
        cumx = np.hstack((zero, np.cumsum(c * x, axis=1)))
        slope = b[:, None] + 2.0 * cum - cum[:, -1:]
        icpt = a[:, None] + cumx[:, -1:] - 2.0 * cumx
        return cls(np.ascontiguousarray(x), slope, icpt)

    def _locate(self, idx, x):
        rows = np.arange(len(self.bp)) if isinstance(idx, slice) else idx
        k = (x[:, None] >= self.bp[rows]).sum(axis=1)
        return tuple(t[rows, k] for t in self._seg)
