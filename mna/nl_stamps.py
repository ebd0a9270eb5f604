"""A nonlinear group's Jacobian entries scattered without its structural zeros.

A level-1 MOSFET's derivative array holds four entries per instance that are zero whatever the
voltages (the bulk-drain row does not depend on the gate or the source, the bulk-source row not
on the drain or the gate: ``MosGroup.structural_zeros``). ``System.jacobian_nl`` sums each
group's entries per slot by ``np.bincount``, starting from +0.0; such a sum never becomes -0.0,
and adding +-0.0 to anything else leaves it unchanged, so leaving the structural zeros out gives
the same array bit for bit with a third fewer entries. The sparse pattern keeps their slots.
Where the compiled MOS load runs (``mna.jit.mos_kernel``), ``stamp_jit.scatter`` does the
gather and the sums in one pass, in ``np.bincount``'s order.
"""

import numpy as np


def compiled(system):
    """``mna.stamp_jit`` when ``system`` has MOSFETs whose compiled load is in use (the same
    switch and start, ``mna.jit.mos_kernel``), else None."""
    mos = getattr(system, "mos", None)
    loader = getattr(mos, "kernel_loader", None)
    if loader is None or loader(0) is None:
        return None
    from . import stamp_jit

    return stamp_jit


def whole_and_distinct(pairs, once):
    """(whole, positions, values) when the (positions, values) ``pairs`` of
    ``System._scatter`` are one whole array (positions None: a group's summed data, a new
    array the caller owns, which holds no -0.0) and one pair of distinct positions
    (``once``) with float values, in either order; else None. Their sum from a zero array,
    0.0 + (0.0 + w) + whole or 0.0 + whole + (0.0 + w) at the positions and 0.0 + whole
    elsewhere, is then ``stamp_jit.add_distinct(whole, positions, values)``: 0.0 + x is x
    where x is not -0.0, and x + y is y + x."""
    if len(pairs) != 2:
        return None
    (a, wa), (b, wb) = pairs
    if a is None and b is not None and once[1]:
        whole, idx, w = wa, b, wb
    elif b is None and a is not None and once[0]:
        whole, idx, w = wb, a, wa
    else:
        return None
    if whole.dtype != np.float64 or w.dtype != np.float64 or whole.ndim != 1 or \
            not whole.flags.c_contiguous or not whole.flags.writeable:
        return None
    return whole, idx, np.ascontiguousarray(w)


class GroupStamps:
    """``np.bincount(slots, der.ravel()[take] * sign, minlength=nnz)`` of one group's stamps
    (``slots``, ``take``, ``sign``: as ``System`` builds them), without the entries
    ``group.structural_zeros()`` marks."""

    def __init__(self, group, slots, take, sign, nnz):
        keep = ~np.asarray(group.structural_zeros(), bool).ravel()[take]
        self.group = self.mos = group  # ``mos``: what ``compiled`` asks
        self.slots = np.ascontiguousarray(slots[keep], np.int64)
        self.take = np.ascontiguousarray(take[keep], np.int64)
        self.sign = np.ascontiguousarray(sign[keep], float)
        self.nnz = nnz
        # the compiled scatter's copy: 32-bit positions, the positive rows' entries first
        self._npos = int(np.count_nonzero(self.sign > 0))
        self._split = bool(np.all(self.sign[:self._npos] == 1.0) and
                           np.all(self.sign[self._npos:] == -1.0))
        self._slots32 = self.slots.astype(np.int32) if nnz < 2 ** 31 else self.slots
        self._take32 = self.take.astype(np.int32) if self.take.max(initial=0) < 2 ** 31 \
            else self.take

    @classmethod
    def of(cls, group, slots, take, sign, nnz):
        """The stamps of ``group`` when it declares structural zeros, else None."""
        if sign is None or getattr(group, "structural_zeros", None) is None:
            return None
        return cls(group, slots, take, sign, nnz)

    def fuse(self, n, incidence):
        """Have the group's compiled load form this data and the rows' residual part in the
        same call (``MosGroup.fuse_stamps``) where that is the same numbers: the entries are
        split by sign as ``stamp_jit.scatter`` takes them and the residual is a product
        (``incidence.adds``: some row is fed twice). True when it does."""
        g = self.group
        fuse = getattr(g, "fuse_stamps", None)
        pos, neg = np.asarray(g.pos, np.int64), np.asarray(g.neg, np.int64)
        if fuse is None or not self._split or not incidence.adds:
            return False
        fuse(n, self.nnz, pos.astype(np.int32), neg.astype(np.int32), self._slots32,
             self._take32, self._npos)
        return True

    def __call__(self, der):
        """The group's Jacobian data (nnz,) from its derivative array ``der``: a new array,
        the caller's (the compiled load's own is handed out once)."""
        fused = getattr(self.group, "fused_jacobian", None)
        data = None if fused is None else fused(der)
        if data is not None:
            return data
        d = der.ravel()
        stamp_jit = compiled(self) if self._split else None
        if stamp_jit is not None:
            out = np.zeros(self.nnz)
            stamp_jit.scatter(out, self._slots32, np.ascontiguousarray(d, float), self._take32,
                              self._npos)
            return out
        return np.bincount(self.slots, d[self.take] * self.sign, minlength=self.nnz)
