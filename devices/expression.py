"""Vectorised evaluation of B-source expression templates with exact derivatives.

A template is an expression AST (netlist/model.py) whose node references are replaced by
variables ``("var", k)``. One template serves every element that differs only in its nodes:
it is evaluated once per Newton iteration on arrays holding all those elements' voltages.
Univariate piecewise-linear templates (sums, constant scalings, abs, min, max, pwl) are turned
into one exact PWL table and evaluated by binary search.
"""

import numpy as np

from cnnpath.netlist.templates import make_template, pwl_law  # noqa: F401 (devices' names)

from .pwl import PwlEvaluator


FUDGE = 1e-32
"""ngspice adds gmin * 1e-20 (gmin 1e-12) to a divisor away from zero: x/0 is 1e32 * x."""
EXP_CAP = 227.9559242
"""Above this argument ngspice's B-source exp() returns 1e99."""


def divisor(b):
    """A divisor as ngspice's B-source division uses it: moved FUDGE away from zero (b + FUDGE
    at b >= 0, b - FUDGE elsewhere, NaN too; b - FUDGE is b + -FUDGE in IEEE arithmetic)."""
    return b + np.where(b >= 0, FUDGE, -FUDGE)


def pwr(a, e):
    """ngspice's pwr(a, e): the sign of a times |a|^e (+|a|^e at a = 0)."""
    m = np.power(np.abs(a), e)
    return np.where(a < 0, -m, m)


def evaluate(tpl, vars_):
    """Value and derivative list of template ``tpl`` given variable arrays ``vars_``.

    Derivatives are arrays (or None where identically zero), one per variable. Values and
    derivatives follow ngspice 39's B sources (docs/netlist.md): ``a^b`` is ``|a|^b`` with
    derivative ``b*pwr(a, b-1)`` for a constant b; a divisor is moved ``FUDGE`` away from
    zero; ``exp`` is capped at 1e99; ``abs``, ``min``, ``max`` take ngspice's one-sided
    derivatives at their kinks. Out of ngspice's domain (sqrt of a negative number, 0 to a
    negative power) the value is NaN or inf: the caller reports it.
    """
    nvar = len(vars_)
    m = len(vars_[0]) if nvar else 1

    def add_d(da, db, sa=1.0, sb=1.0):
        out = []
        for x, y in zip(da, db):
            if x is None and y is None:
                out.append(None)
            elif x is None:
                out.append(sb * y)
            elif y is None:
                out.append(sa * x)
            else:
                out.append(sa * x + sb * y)
        return out

    def scale_d(d, s):
        return [None if x is None else s * x for x in d]

    def pick_d(cond, da, db):
        out = []
        for x, y in zip(da, db):
            if x is None and y is None:
                out.append(None)
            else:
                out.append(np.where(cond, 0.0 if x is None else x, 0.0 if y is None else y))
        return out

    def ev(e):
        tag = e[0]
        if tag == "num":
            return np.full(m, float(e[1])), [None] * nvar
        if tag == "var":
            d = [None] * nvar
            d[e[1]] = np.ones(m)
            return vars_[e[1]], d
        if tag == "neg":
            v, d = ev(e[1])
            return -v, scale_d(d, -1.0)
        if tag in ("add", "sub"):
            (a, da), (b, db) = ev(e[1]), ev(e[2])
            s = 1.0 if tag == "add" else -1.0
            return a + s * b, add_d(da, db, 1.0, s)
        if tag == "mul":
            (a, da), (b, db) = ev(e[1]), ev(e[2])
            return a * b, add_d(da, db, b, a)
        if tag == "div":
            # (da*b - a*db) / b^2, the divisor moved away from zero as in the value
            (a, da), (b, db) = ev(e[1]), ev(e[2])
            with np.errstate(over="ignore"):
                sq = b * b + FUDGE
                return a / divisor(b), add_d(da, db, b / sq, -a / sq)
        if tag == "pow":
            return power(e)
        if tag == "call":
            return call(e[1], [ev(a) for a in e[2]])
        if tag == "pwl":
            a, da = ev(e[1])
            xs = [p[0] for p in e[2]]
            ys = [p[1] for p in e[2]]
            val, slope = PwlEvaluator(xs, ys)(a)
            return val, scale_d(da, slope)
        raise ValueError(f"cannot evaluate expression node {tag!r}")

    def power(e):
        (a, da), (b, db) = ev(e[1]), ev(e[2])
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            val = np.power(np.abs(a), b)
            if e[2][0] == "num":  # D(a^c) = c * pwr(a, c-1) * D(a); ngspice folds c = 0 to 0
                c = float(e[2][1])
                return val, [None] * nvar if c == 0 else scale_d(da, c * pwr(a, c - 1.0))
            # D(a^b) = a^b * (b * D(a)/a + D(b) * log|a|), ngspice's log(0) being -1e99
            mag = np.abs(a)
            log = np.where(mag > 0, np.log(np.where(mag > 0, mag, 1.0)), -1e99)
            ga = None if e[1][0] == "num" else val * b / divisor(a)
            return val, add_d(da, db, ga, val * log)

    def call(name, args):
        if name == "abs":
            a, da = args[0]
            return np.abs(a), scale_d(da, np.sign(a))
        if name == "exp":
            a, da = args[0]
            with np.errstate(over="ignore"):
                v = np.where(a > EXP_CAP, 1e99, np.exp(np.minimum(a, EXP_CAP)))
            return v, scale_d(da, v)
        if name == "sqrt":
            a, da = args[0]
            with np.errstate(invalid="ignore"):
                v = np.sqrt(a)  # NaN below 0, where ngspice stops
            return v, scale_d(da, 1.0 / (2.0 * v + FUDGE))
        if name in ("min", "max"):
            (a, da), (b, db) = args
            with np.errstate(invalid="ignore"):
                # ngspice: min = b if a > b else a; its derivative is da only where a < b
                diff = a - b
                take_a = diff < 0 if name == "min" else diff > 0
                val = np.where(a > b, b, a) if name == "min" else np.where(a > b, a, b)
            return val, pick_d(take_a, da, db)
        raise ValueError(f"unknown function {name!r}")

    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        return ev(tpl)  # a NaN or inf is the caller's to report, not numpy's to warn about


# --- exact PWL tables for univariate piecewise-linear templates ---------------------------

class _Lin:
    """A PWL function of one variable: breakpoints xs, values ys, end slopes sl, sr."""

    def __init__(self, xs, ys, sl, sr):
        self.xs, self.ys, self.sl, self.sr = np.asarray(xs, float), np.asarray(ys, float), sl, sr

    def at(self, x):
        x = np.asarray(x, float)
        y = np.interp(x, self.xs, self.ys)
        y = np.where(x < self.xs[0], self.ys[0] + self.sl * (x - self.xs[0]), y)
        return np.where(x > self.xs[-1], self.ys[-1] + self.sr * (x - self.xs[-1]), y)

    def roots_of(self, level):
        """Points where the function crosses ``level`` (including on the extrapolated ends)."""
        d = self.ys - level
        out = []
        for k in range(len(self.xs) - 1):
            if d[k] * d[k + 1] < 0:
                out.append(self.xs[k] - d[k] * (self.xs[k + 1] - self.xs[k]) / (d[k + 1] - d[k]))
        if self.sl != 0 and d[0] * self.sl > 0:
            out.append(self.xs[0] - d[0] / self.sl)
        if self.sr != 0 and d[-1] * self.sr < 0:
            out.append(self.xs[-1] - d[-1] / self.sr)
        return out


def _resample(funcs, extra, op):
    xs = set()
    for f in funcs:
        xs.update(f.xs.tolist())
    xs.update(extra)
    xs = np.array(sorted(xs))
    if len(xs) < 2:
        xs = np.array([xs[0], xs[0] + 1.0])
    h = 1.0
    lo, hi = xs[0] - h, xs[-1] + h
    grid = np.concatenate(([lo], xs, [hi]))
    vals = op(*[f.at(grid) for f in funcs])
    sl = (vals[1] - vals[0]) / h
    sr = (vals[-1] - vals[-2]) / h
    return _Lin(xs, vals[1:-1], sl, sr)


def pwl_table(tpl):
    """Exact (xs, ys) PWL table of a univariate PWL template, or None when it is not one."""

    def lin(e):
        tag = e[0]
        if tag == "num":
            return _Lin([0.0, 1.0], [e[1], e[1]], 0.0, 0.0)
        if tag == "var":
            return _Lin([0.0, 1.0], [0.0, 1.0], 1.0, 1.0)
        if tag == "neg":
            f = lin(e[1])
            return f and _Lin(f.xs, -f.ys, -f.sl, -f.sr)
        if tag in ("add", "sub"):
            f, g = lin(e[1]), lin(e[2])
            if f is None or g is None:
                return None
            s = 1.0 if tag == "add" else -1.0
            return _resample([f, g], [], lambda a, b: a + s * b)
        if tag in ("mul", "div"):
            f, g = lin(e[1]), lin(e[2])
            if f is None or g is None:
                return None
            fc = f.sl == 0 and f.sr == 0 and np.all(f.ys == f.ys[0])
            gc = g.sl == 0 and g.sr == 0 and np.all(g.ys == g.ys[0])
            if tag == "div":
                if not gc or g.ys[0] == 0:
                    return None
                c = 1.0 / g.ys[0]
                return _Lin(f.xs, f.ys * c, f.sl * c, f.sr * c)
            if gc:
                c = g.ys[0]
                return _Lin(f.xs, f.ys * c, f.sl * c, f.sr * c)
            if fc:
                c = f.ys[0]
                return _Lin(g.xs, g.ys * c, g.sl * c, g.sr * c)
            return None
        if tag == "call" and e[1] == "abs":
            f = lin(e[2][0])
            return f and _resample([f], f.roots_of(0.0), np.abs)
        if tag == "call" and e[1] in ("min", "max"):
            f, g = lin(e[2][0]), lin(e[2][1])
            if f is None or g is None:
                return None
            diff = _resample([f, g], [], lambda a, b: a - b)
            op = np.minimum if e[1] == "min" else np.maximum
            return _resample([f, g], diff.roots_of(0.0), op)
        if tag == "pwl":
            f = lin(e[1])
            if f is None:
                return None
            tx = [p[0] for p in e[2]]
            ty = [p[1] for p in e[2]]
            table = _Lin(tx, ty, (ty[1] - ty[0]) / (tx[1] - tx[0]),
                         (ty[-1] - ty[-2]) / (tx[-1] - tx[-2]))
            cuts = [r for level in tx for r in f.roots_of(level)]
            return _resample([f], cuts, lambda a: table.at(a))
        return None

    f = lin(tpl)
    if f is None:
        return None
    # extend by one point on each side so that plain linear extrapolation of the table
    # reproduces the end slopes
    xs = np.concatenate(([f.xs[0] - 1.0], f.xs, [f.xs[-1] + 1.0]))
    ys = np.concatenate(([f.ys[0] - f.sl], f.ys, [f.ys[-1] + f.sr]))
    keep = np.ones(len(xs), bool)
    for k in range(1, len(xs) - 1):  # drop collinear interior points
        s0 = (ys[k] - ys[k - 1]) / (xs[k] - xs[k - 1])
        s1 = (ys[k + 1] - ys[k]) / (xs[k + 1] - xs[k])
        keep[k] = abs(s1 - s0) > 1e-12 * max(abs(s0), abs(s1), 1e-300)
    return xs[keep], ys[keep]
