"""The B sources' residual and Jacobian data summed over their groups in fewer array passes.

``System._evaluate_nonlinear`` adds one n-sized part per group (``part = M_g @ val``, then
``f = p_0 + p_1 + ...``) and ``System.jacobian_nl`` one ``np.bincount`` per group. Where the
order of the additions allows it, these do the same with one pass:

* ``ResidualRows``: when no row is fed by two outputs (of one group or of two), each row's sum
  holds one group's value and +0.0 from every other part; x + 0.0 is x, but for -0.0, which
  it turns into +0.0 (and with one group no addition happens at all). So the values are
  written into one zero array and, with two groups or more, +0.0 is added once.
* ``JacobianSums``: ``np.bincount`` sums each slot from +0.0 in the order of its entries, so
  a sum never is -0.0, and adding such sums slot by slot is adding their entries one after
  another as long as each group has at most one entry per slot; one ``np.bincount`` over the
  groups' entries, group after group, gives the same array. ``-d`` is ``d * -1.0`` (but for
  a NaN's sign, and a Jacobian with a NaN is refused before it is used).
"""

import numpy as np

from cnnpath.devices.bsource import as_slice
from cnnpath.devices.pwl import PwlEvaluator

from .kernels import compact_index, unique


def _distinct(rows):
    return len(unique(rows)) == len(rows)  # not np.unique: it imports numpy.ma (15 ms)


class ResidualRows:
    """Per group: the rows its outputs feed (``pos``, ``neg``: ground left out, each with the
    outputs that feed them, None: all, in order; the rows as a slice when consecutive);
    V type: its branch rows, negated."""

    def __init__(self, n, plans):
        self.n = n
        self.plans = plans
        self.normalise = len(plans) > 1

    @classmethod
    def of(cls, system):
        """The rows of ``system``'s B-source groups, or None when a row is fed twice (or a
        group is not a B source)."""
        if system.mos is not None:
            return None
        plans, hit = [], []
        for g, _, _, sel_n in system.nonlinear_stamps:
            if sel_n is None:  # V type: branch row  v+ - v- - f(x) = 0
                pos, neg = None, (np.asarray(g.branch, np.intp), None)
            else:
                pos, neg = (cls._rows(r) for r in (g.pos, g.neg))
            plans.append((g, pos, neg))
            hit += [r[0] for r in (pos, neg) if r is not None]
        if not plans or not _distinct(np.concatenate(hit) if hit else np.zeros(0, np.intp)):
            return None
        return cls(system.n, [(g, cls._window(pos), cls._window(neg)) for g, pos, neg in plans])

    @staticmethod
    def _window(rows):
        """``rows`` with its row array as a slice when it is a run of consecutive rows fed
        in order (every cell of an array: a copy instead of a scatter, the same values)."""
        if rows is None or rows[1] is not None:
            return rows
        window = as_slice(rows[0])
        return rows if window is None else (window, None)

    @staticmethod
    def _rows(rows):
        keep = rows >= 0
        if not keep.any():
            return None
        if keep.all():
            return np.asarray(rows, np.intp), None
        return np.asarray(rows[keep], np.intp), np.flatnonzero(keep)

    def one_law(self):
        """(group, law) when the B sources are one group of one shared PWL law
        (``PwlEvaluator``) whose element k reads unknown k and feeds row k, for every row in
        order (a cell array's cells): then f is the law's value itself, else None."""
        if len(self.plans) != 1:
            return None
        g, pos, neg = self.plans[0]
        every = slice(0, self.n)
        if neg is not None or pos is None or pos[0] != every or pos[1] is not None or \
                type(g.pwl) is not PwlEvaluator or g.window != every:
            return None
        return g, g.pwl

    def __call__(self, x_ext):
        """(f, derivative arrays) as ``System._evaluate_nonlinear`` returns them; the compiled
        templates under one errstate (``BGroup.kernel``)."""
        f = np.zeros(self.n)
        ders = []
        with np.errstate(all="ignore"):
            for g, pos, neg in self.plans:
                k = g.kernel()
                val, der = g.eval(x_ext) if k is None else k[0]([x_ext[c] for c in k[1]])
                ders.append(der)
                if pos is not None:
                    f[pos[0]] = val if pos[1] is None else val[pos[1]]
                if neg is not None:
                    f[neg[0]] = -(val if neg[1] is None else val[neg[1]])
        if self.normalise:
            f += 0.0
        return f, ders


class JacobianSums:
    """``System.jacobian_nl`` for two groups or more, each with at most one entry per slot
    and no structural zeros left out (``nl_stamps.GroupStamps``): one gather and one
    ``np.bincount`` over every group's entries."""

    def __init__(self, slots, take, sign, nnz):
        self.slots, self.take, self.sign, self.nnz = slots, take, sign, nnz

    @classmethod
    def of(cls, system, takes, wholes):
        """For ``system`` with its groups' (take, sign) ``takes`` and ``_nl_whole``
        ``wholes``, or None."""
        stamps = system.nonlinear_stamps
        if len(stamps) < 2 or any(w is not None for w in wholes) or \
                not all(_distinct(slots) for _, slots, _, _ in stamps):
            return None
        take, sign, offset = [], [], 0
        for (g, slots, _, _), (tk, sg) in zip(stamps, takes):
            size = len(g.names) * g.vin.shape[1]
            take.append(np.asarray(tk, np.int64) + offset)
            sign.append(np.full(len(tk), -1.0) if sg is None else np.asarray(sg, float))
            offset += size
        slots = np.concatenate([s for _, s, _, _ in stamps])
        return cls(slots, compact_index(np.concatenate(take), offset), np.concatenate(sign),
                   system.nnz)

    def __call__(self, ders):
        d = np.concatenate([der.ravel() for der in ders])
        return np.bincount(self.slots, d[self.take] * self.sign, minlength=self.nnz)
