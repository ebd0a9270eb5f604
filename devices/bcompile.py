"""B-source templates compiled once to straight-line NumPy code: the tree walk's numbers
without walking the tree.

``devices.expression.evaluate`` walks a template per Newton iteration, keeping a derivative
list per node whose ``None`` entries (identically zero) depend on the tree alone. ``compile``
does that walk once and writes a Python function of the same NumPy operations on the same
operands, in the same order, so each value and derivative is the same array bit for bit
(tests/devices/test_bcompile.py); what it leaves out is exact: products with the ones array of a
variable's own derivative (x * 1 = x), and the zero derivatives. The function also fills the
(m, k) derivative array itself. Floating-point warnings are not raised (``evaluate`` silences
them in its overflowing operations only; the caller reports non-finite results either way).
The operations that read no variable (constants, their quotients, the ones array, the
derivative columns they make) are done once per group size and kept: the same operations on
the same operands, so the same arrays; each call does only the ones that read a variable.
"""

import re

import numpy as np

from .expression import EXP_CAP, FUDGE, divisor, pwr
from .pwl import PwlEvaluator

ONE = "ONE"  # a variable's own derivative: the ones array, never written out


_NAME = re.compile(r"\b(?:t\d+|v\d+)\b")


class _Writer:
    def __init__(self, nvar):
        self.nvar = nvar
        self.lines = []  # (name, text, fixed): fixed when it reads no variable
        self.consts = {}
        self.fixed = {"ONES"}  # names whose value reads no variable
        self.k = 0

    def let(self, text):
        name = f"t{self.k}"
        self.k += 1
        fixed = all(u in self.fixed for u in _NAME.findall(text))
        if fixed:
            self.fixed.add(name)
        self.lines.append((name, text, fixed))
        return name

    def const(self, value):
        name = f"c{len(self.consts)}"
        self.consts[name] = value
        return name

    def scale(self, factor, d):
        """``factor * x`` for each derivative (factor an expression; x the ONE array: factor
        itself, as ``factor * ones`` is)."""
        return [None if x is None else (factor if x == ONE else self.let(f"{factor} * {x}"))
                for x in d]

    def neg(self, d):
        # -1.0 * x as evaluate's scale_d (it keeps a NaN's sign where -x would flip it)
        return [None if x is None else self.let("-ONES" if x == ONE else f"-1.0 * {x}")
                for x in d]

    def ev(self, e):
        """(value name, derivative names or None or ONE) of node ``e``."""
        tag = e[0]
        if tag == "num":
            return self.let(f"np.full(m, {self.const(float(e[1]))})"), [None] * self.nvar
        if tag == "var":
            d = [None] * self.nvar
            d[e[1]] = ONE
            return f"v{e[1]}", d
        if tag == "neg":
            a, da = self.ev(e[1])
            return self.let(f"-{a}"), self.neg(da)
        if tag in ("add", "sub"):
            (a, da), (b, db) = self.ev(e[1]), self.ev(e[2])
            op = "+" if tag == "add" else "-"
            out = []
            for x, y in zip(da, db):
                if x is None and y is None:
                    out.append(None)
                elif x is None:
                    out.append(y if tag == "add" else self.neg([y])[0])
                elif y is None:
                    out.append(x)
                else:
                    out.append(self.let(f"{'ONES' if x == ONE else x} {op} "
                                        f"{'ONES' if y == ONE else y}"))
            return self.let(f"{a} {op} {b}"), out
        if tag == "mul":
            (a, da), (b, db) = self.ev(e[1]), self.ev(e[2])
            return self.let(f"{a} * {b}"), self._combine(da, db, b, a)
        if tag == "div":
            (a, da), (b, db) = self.ev(e[1]), self.ev(e[2])
            val = self.let(f"{a} / {self.let(f'divisor({b})')}")
            sq = self.let(f"{b} * {b} + FUDGE")
            sa = self.let(f"{b} / {sq}") if any(x is not None for x in da) else None
            sb = self.let(f"{self.let(f'-{a}')} / {sq}") if any(y is not None for y in db) \
                else None
            return val, self._combine(da, db, sa, sb)
        if tag == "pow":
            return self._power(e)
        if tag == "call":
            return self._call(e[1], [self.ev(a) for a in e[2]])
        if tag == "pwl":
            a, da = self.ev(e[1])
            xs = self.const([p[0] for p in e[2]])
            ys = self.const([p[1] for p in e[2]])
            pair = self.let(f"PwlEvaluator({xs}, {ys})({a})")
            val, slope = self.let(f"{pair}[0]"), self.let(f"{pair}[1]")
            return val, self.scale(slope, da)
        raise ValueError(f"cannot evaluate expression node {tag!r}")

    def _combine(self, da, db, sa, sb):
        """``evaluate``'s add_d(da, db, sa, sb): sa * x + sb * y, one side where the other
        is zero."""
        out = []
        for x, y in zip(da, db):
            if x is None and y is None:
                out.append(None)
            elif x is None:
                out.append(self.scale(sb, [y])[0])
            elif y is None:
                out.append(self.scale(sa, [x])[0])
            else:
                px, py = self.scale(sa, [x])[0], self.scale(sb, [y])[0]
                out.append(self.let(f"{px} + {py}"))
        return out

    def _power(self, e):
        (a, da), (b, db) = self.ev(e[1]), self.ev(e[2])
        val = self.let(f"np.power(np.abs({a}), {b})")
        if e[2][0] == "num":  # ngspice folds D(a^0) to 0, as evaluate does
            c = self.const(float(e[2][1]))
            if float(e[2][1]) == 0 or all(x is None for x in da):
                return val, [None] * len(da)
            f = self.let(f"{c} * pwr({a}, {c} - 1.0)")
            return val, self.scale(f, da)
        ga = None
        if e[1][0] != "num" and any(x is not None for x in da):
            ga = self.let(f"{self.let(f'{val} * {b}')} / {self.let(f'divisor({a})')}")
        gb = None
        if any(y is not None for y in db):
            mag = self.let(f"np.abs({a})")
            log = self.let(f"np.where({mag} > 0, np.log(np.where({mag} > 0, {mag}, 1.0)), "
                           "-1e99)")
            gb = self.let(f"{val} * {log}")
        return val, self._combine(da, db, ga, gb)

    def _call(self, name, args):
        if name == "abs":
            a, da = args[0]
            sign = self.let(f"np.sign({a})") if any(x is not None for x in da) else None
            return self.let(f"np.abs({a})"), self.scale(sign, da)
        if name == "exp":
            a, da = args[0]
            v = self.let(f"np.where({a} > EXP_CAP, 1e99, np.exp(np.minimum({a}, EXP_CAP)))")
            return v, self.scale(v, da)
        if name == "sqrt":
            a, da = args[0]
            v = self.let(f"np.sqrt({a})")
            f = self.let(f"1.0 / (2.0 * {v} + FUDGE)") if any(x is not None for x in da) \
                else None
            return v, self.scale(f, da)
        if name in ("min", "max"):
            (a, da), (b, db) = args
            diff = self.let(f"{a} - {b}")
            take = self.let(f"{diff} < 0" if name == "min" else f"{diff} > 0")
            val = self.let(f"np.where({a} > {b}, {b}, {a})" if name == "min" else
                           f"np.where({a} > {b}, {a}, {b})")
            out = []
            for x, y in zip(da, db):
                if x is None and y is None:
                    out.append(None)
                else:
                    xs = "0.0" if x is None else "ONES" if x == ONE else x
                    ys = "0.0" if y is None else "ONES" if y == ONE else y
                    out.append(self.let(f"np.where({take}, {xs}, {ys})"))
            return val, out
        raise ValueError(f"unknown function {name!r}")


def compile_template(tpl, nvar):
    """A function ``f(vals) -> (value (m,), derivatives (m, nvar))`` computing what
    ``evaluate(tpl, vals)`` and ``BGroup.eval`` compute from it, or None for a template it
    cannot write (then the tree walk serves). Every call returns new arrays."""
    w = _Writer(nvar)
    try:
        val, der = w.ev(tpl)
    except ValueError:
        return None
    ones = any("ONES" in text for _, text, _ in w.lines)
    # what the per-call lines, the value and the derivative columns left to fill read of
    # the lines done once
    later = " ".join(text for _, text, fixed in w.lines if not fixed)
    read = set(_NAME.findall(later)) | {val} | {d for d in der if d not in w.fixed}
    kept = [name for name, _, fixed in w.lines if fixed and name in read]
    kept += ["ONES"] if "ONES" in later else []
    # setup(m): the lines that read no variable, and the derivative array with its columns
    # that read none filled in (zeros where a derivative is identically zero)
    setup = ["def setup(m):"] + (["    ONES = np.ones(m)"] if ones else [])
    setup += ["    with np.errstate(all='ignore'):"]
    setup += [f"        {name} = {text}" for name, text, fixed in w.lines if fixed]
    setup += [f"        out = np.zeros((m, {nvar}))"]
    filled = []
    for j, d in enumerate(der):
        if d is not None and (d == ONE or d in w.fixed):
            setup.append(f"        out[:, {j}] = {'1.0' if d == ONE else d}")
            filled.append(j)
    setup.append(f"    return ({', '.join(kept + ['out'])},)")
    head = ["def f(vals):", "    m = len(vals[0])"]
    head += [f"    v{j} = vals[{j}]" for j in range(nvar)]
    head += ["    if KEPT[0] != m:", "        KEPT[:] = [m, setup(m)]",
             f"    {', '.join(kept + ['out0'])}, = KEPT[1]"]
    body = [f"        {name} = {text}" for name, text, fixed in w.lines if not fixed]
    guard = ["    with np.errstate(all='ignore'):"] if body else []
    tail = ["    out = out0.copy()"]
    for j, d in enumerate(der):
        if d is not None and j not in filled:
            tail.append(f"    out[:, {j}] = {d}")
    if val.startswith("v"):
        value = f"np.array({val}, dtype=float)"
    elif val in w.fixed:
        value = f"{val}.copy()"
    else:
        value = val
    tail.append(f"    return {value}, out")
    # ``bare``: the same without its own errstate, for a caller that holds one for many
    bare = ["def bare(vals):"] + head[1:] + ["    " + line[8:] for line in body] + tail
    src = "\n".join(setup + head + guard + body + tail + bare) + "\n"
    space = dict(np=np, FUDGE=FUDGE, EXP_CAP=EXP_CAP, divisor=divisor, pwr=pwr,
                 PwlEvaluator=PwlEvaluator, KEPT=[None, None], **w.consts)
    exec(compile(src, "<b-source template>", "exec"), space)  # noqa: S102 (our own text)
    f = space["f"]
    f.source = src
    f.bare = space["bare"]
    return f
