"""Vectorised evaluation of B-source expression templates with exact derivatives.

A template is an expression AST (netlist/model.py) whose node references are replaced by
variables ``("var", k)``. One template serves every element that differs only in its nodes:
it is evaluated once per Newton iteration on arrays holding all those elements' voltages.
Univariate piecewise-linear templates (sums, constant scalings, abs, min, max, pwl) are turned
into one exact PWL table and evaluated by binary search.
"""

import numpy as np

from .pwl import PwlEvaluator


def make_template(expr):
    """Return (template AST, list of node names in variable order)."""
    nodes = []

    def walk(e):
        tag = e[0]
        if tag == "v":
            if len(e) == 3:
                return ("sub", walk(("v", e[1])), walk(("v", e[2])))
            name = e[1]
            if name not in nodes:
                nodes.append(name)
            return ("var", nodes.index(name))
        if tag == "num":
            return e
        if tag == "neg":
            return ("neg", walk(e[1]))
        if tag in ("add", "sub", "mul", "div", "pow"):
            return (tag, walk(e[1]), walk(e[2]))
        if tag == "call":
            return ("call", e[1], tuple(walk(a) for a in e[2]))
        if tag == "pwl":
            return ("pwl", walk(e[1]), tuple(e[2]))
        raise ValueError(f"cannot evaluate expression node {tag!r}")

    return walk(expr), nodes


def evaluate(tpl, vars_):
    """Value and derivative list of template ``tpl`` given variable arrays ``vars_``.

    Derivatives are arrays (or None where identically zero), one per variable.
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
            (a, da), (b, db) = ev(e[1]), ev(e[2])
            with np.errstate(divide="ignore", invalid="ignore"):
                return a / b, add_d(da, db, 1.0 / b, -a / (b * b))
        if tag == "pow":
            (a, da), (b, db) = ev(e[1]), ev(e[2])
            with np.errstate(divide="ignore", invalid="ignore"):
                val = np.power(a, b)
                ga = b * np.power(a, b - 1.0)
                gb = np.where(a > 0, val * np.log(np.where(a > 0, a, 1.0)), 0.0)
            return val, add_d(da, db, ga, gb)
        if tag == "call":
            name, args = e[1], [ev(a) for a in e[2]]
            if name == "abs":
                a, da = args[0]
                s = np.where(a >= 0, 1.0, -1.0)
                return np.abs(a), scale_d(da, s)
            if name == "exp":
                a, da = args[0]
                v = np.exp(a)
                return v, scale_d(da, v)
            if name == "sqrt":
                a, da = args[0]
                with np.errstate(divide="ignore", invalid="ignore"):
                    v = np.sqrt(a)
                    return v, scale_d(da, 0.5 / v)
            if name in ("min", "max"):
                (a, da), (b, db) = args
                pick_a = (a <= b) if name == "min" else (a >= b)
                fa = pick_a.astype(float)
                return np.where(pick_a, a, b), add_d(da, db, fa, 1.0 - fa)
            raise ValueError(f"unknown function {name!r}")
        if tag == "pwl":
            a, da = ev(e[1])
            xs = [p[0] for p in e[2]]
            ys = [p[1] for p in e[2]]
            val, slope = PwlEvaluator(xs, ys)(a)
            return val, scale_d(da, slope)
        raise ValueError(f"cannot evaluate expression node {tag!r}")

    return ev(tpl)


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


def pwl_law(tpl):
    """A univariate template written as a PWL law, read off without resampling: ("abs", a, b,
    ((c_k, x_k), ...)) for a + b v + sum c_k |v - x_k| (the compiler's cell law), ("table",
    xs, ys) for s * pwl(v, table); None for any other form (then ``pwl_table`` decides)."""
    if tpl[0] == "pwl" and tpl[1] == ("var", 0):
        return ("table", tuple(p[0] for p in tpl[2]), tuple(p[1] for p in tpl[2]))
    if tpl[0] == "mul" and tpl[1][0] == "num" and tpl[2][0] == "pwl":
        law = pwl_law(tpl[2])
        return law and ("table", law[1], tuple(tpl[1][1] * y for y in law[2]))
    acc = [0.0, 0.0, []]
    return ("abs", acc[0], acc[1], tuple(acc[2])) if _abs_sum(tpl, 1.0, acc) else None


def _num(e):
    """The value of a number node (or a negated one), else None."""
    if e[0] == "num":
        return e[1]
    if e[0] == "neg" and e[1][0] == "num":
        return -e[1][1]
    return None


def _abs_sum(e, s, acc):
    """Add ``s * e`` into acc = [a, b, terms] when e is a sum of a + b v + c |v - x| terms."""
    tag = e[0]
    if tag in ("add", "sub"):
        return _abs_sum(e[1], s, acc) and _abs_sum(e[2], s if tag == "add" else -s, acc)
    if tag == "neg":
        return _abs_sum(e[1], -s, acc)
    if _num(e) is not None:
        acc[0] += s * _num(e)
        return True
    if e == ("var", 0):
        acc[1] += s
        return True
    if tag == "mul":
        for k, f in ((e[1], e[2]), (e[2], e[1])):
            if _num(k) is not None:
                return _abs_sum(f, s * _num(k), acc)
        return False
    if tag == "call" and e[1] == "abs" and e[2][0][0] == "sub" and e[2][0][1] == ("var", 0):
        x = _num(e[2][0][2])
        if x is not None:
            acc[2].append((s, x))
            return True
    return False
