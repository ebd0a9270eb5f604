"""Linear device groups (struct of arrays): resistors, capacitors, linear VCCS.

Node indices are unknown indices; ground is -1. Each group reports its matrix stamps as COO
triplets ``(rows, cols, coef, elem)``: entry value = coef * param[elem], ground entries dropped.
The two-terminal groups also give those values in stamp order (``stamp_values``) and the rows
of the diagonal stamps their stamps begin with (``diagonal_rows``).
"""

import numpy as np

from cnnpath.netlist.blocks import NameIndex, as_names


def _node_indices(a):
    """Node indices ``a`` as int32 while they fit (a group kept for a run costs half as
    much), else int64."""
    a = np.asarray(a)
    if a.dtype.kind not in "iu":
        a = a.astype(np.int64)
    fits = not a.size or (int(a.max()) < 2 ** 31 and int(a.min()) >= -2 ** 31)
    return a.astype(np.int32 if fits else np.int64, copy=False)


def _two_terminal(a, b):
    """Stamp pattern of a conductance between nodes a and b: (rows, cols, coef, elem)."""
    m = len(a)
    rows = np.concatenate([a, b, a, b])
    cols = np.concatenate([a, b, b, a])
    coef = np.repeat(np.array([1.0, 1.0, -1.0, -1.0]), m)
    elem = np.tile(np.arange(m), 4)
    if m and a.min() >= 0 and b.min() >= 0:  # no ground terminal: nothing to drop
        return rows, cols, coef, elem
    keep = (rows >= 0) & (cols >= 0)
    return rows[keep], cols[keep], coef[keep], elem[keep]


def _two_terminal_values(a, b, p):
    """The value coef * p[elem] of each stamp of ``_two_terminal(a, b)``, in its order."""
    vals = np.concatenate([p, p, -p, -p])
    if len(a) and a.min() >= 0 and b.min() >= 0:
        return vals
    ka, kb = a >= 0, b >= 0
    both = ka & kb
    return vals[np.concatenate([ka, kb, both, both])]


def _two_terminal_diagonal(a, b):
    """The rows of the diagonal stamps that begin ``_two_terminal(a, b)``."""
    return np.concatenate([a[a >= 0], b[b >= 0]])


class ResistorGroup:
    """Resistors; ``g`` (conductances) may be rewritten between runs."""

    def __init__(self, names, a, b, r):
        self.names = as_names(names)
        self.a, self.b = _node_indices(a), _node_indices(b)
        self.g = 1.0 / np.asarray(r, dtype=float)
        self.index = NameIndex(self.names)

    def stamps(self):
        return _two_terminal(self.a, self.b)

    def stamp_values(self):
        return _two_terminal_values(self.a, self.b, self.g)

    def diagonal_rows(self):
        return _two_terminal_diagonal(self.a, self.b)

    @property
    def param(self):
        return self.g


class CapacitorGroup:
    """Linear capacitors; charge q_k = C_k (v_a - v_b)."""

    def __init__(self, names, a, b, c):
        self.names = as_names(names)
        self.a = np.asarray(a, dtype=np.int64)
        self.b = np.asarray(b, dtype=np.int64)
        self.c = np.asarray(c, dtype=float)
        self._to_ground = bool(np.all(self.b < 0) and np.all(self.a >= 0))

    def stamps(self):
        return _two_terminal(self.a, self.b)

    def stamp_values(self):
        return _two_terminal_values(self.a, self.b, self.c)

    def diagonal_rows(self):
        return _two_terminal_diagonal(self.a, self.b)

    @property
    def param(self):
        return self.c

    @property
    def to_ground(self):
        """True when every capacitor joins a node (``a``) to ground: q_k = C_k x[a_k]."""
        return self._to_ground

    def charges(self, x):
        """q_k = C_k (v_a - v_b) from the unknowns ``x`` (ground, index -1, is 0 V). With every
        capacitor from a node to ground, C_k v_a: the same numbers (v - 0.0 is v)."""
        if self._to_ground:
            return self.c * x[self.a]
        x_ext = np.append(x, 0.0)
        return self.c * (x_ext[self.a] - x_ext[self.b])


class VccsGroup:
    """Linear voltage-controlled current sources: i(out+ -> out-) = gm (v_c+ - v_c-)."""

    def __init__(self, names, op, om, cp, cm, gm):
        self.names = as_names(names)
        self.op, self.om, self.cp, self.cm = (np.asarray(v, dtype=np.int64) for v in (op, om, cp, cm))
        self.gm = np.asarray(gm, dtype=float)

    def stamps(self):
        m = len(self.gm)
        e = np.arange(m)
        rows = np.concatenate([self.op, self.op, self.om, self.om])
        cols = np.concatenate([self.cp, self.cm, self.cp, self.cm])
        coef = np.concatenate([np.ones(m), -np.ones(m), -np.ones(m), np.ones(m)])
        elem = np.concatenate([e, e, e, e])
        keep = (rows >= 0) & (cols >= 0)
        return rows[keep], cols[keep], coef[keep], elem[keep]

    @property
    def param(self):
        return self.gm
