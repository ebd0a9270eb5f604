"""Elements of one kind held in arrays: the data model of large compiled arrays.

A million-cell array is not a million ``Element`` objects. ``Circuit.blocks`` holds
``Block``s instead: a kind, its element names (``GridNames``: formatted on demand, parsed
back without a table), node indices into ``Circuit.block_nodes`` (-1 is ground) and values.
``Block.elements`` expands one into ordinary elements (for text, for comparisons); the MNA
system reads the arrays directly.
"""

import re
from dataclasses import dataclass

import numpy as np

from .expr import map_leaves
from .model import GROUND


def _position(seq, k):
    """Sequence indexing: the items of a slice (a list), else ``k`` as a position in range."""
    if isinstance(k, slice):
        return [seq[i] for i in range(*k.indices(len(seq)))]
    n = len(seq)
    if not -n <= k < n:
        raise IndexError(k)
    return k % n


class GridNames:
    """The names ``fmt.format(r, c)`` of an (h, w) grid, row by row (a read-only sequence).

    ``fmt`` has two ``{}`` fields, for the row and the column (e.g. ``"n{}_{}"``)."""

    def __init__(self, fmt, shape):
        self.fmt, self.shape = fmt, (int(shape[0]), int(shape[1]))
        head, mid, tail = fmt.split("{}")
        self._parse = re.compile(re.escape(head) + r"(\d+)" + re.escape(mid) + r"(\d+)"
                                 + re.escape(tail) + r"\Z")

    def __len__(self):
        return self.shape[0] * self.shape[1]

    def __getitem__(self, k):
        k = _position(self, k)
        if isinstance(k, list):
            return k
        r, c = divmod(k, self.shape[1])
        return self.fmt.format(r, c)

    def __iter__(self):
        h, w = self.shape
        return (self.fmt.format(r, c) for r in range(h) for c in range(w))

    def __eq__(self, other):
        return isinstance(other, GridNames) and (self.fmt, self.shape) == (other.fmt, other.shape)

    def __hash__(self):
        return hash((self.fmt, self.shape))

    def position(self, name):
        """The index of ``name``, or None when it is not one of these names."""
        m = self._parse.match(name)
        if m is None or m.group(1)[:1] == "0" != m.group(1) or m.group(2)[:1] == "0" != m.group(2):
            return None
        r, c = int(m.group(1)), int(m.group(2))
        return r * self.shape[1] + c if r < self.shape[0] and c < self.shape[1] else None

    def cells(self, rows, cols):
        """Positions of the cells (rows[k], cols[k]) (integer arrays)."""
        return np.asarray(rows, np.int64) * self.shape[1] + np.asarray(cols, np.int64)


@dataclass(frozen=True, eq=False)
class Block:
    """Elements of one ``kind`` (R, C, I or B; X as read) in arrays, in ``names`` order.

    ``a``, ``b``: node indices into the circuit's ``block_nodes`` (-1 = ground), current
    from ``a`` to ``b`` for I and B. R: ``values`` ohms; C: farads; I: DC amperes (no waves).
    B: an ``I=`` source whose current is the cell law J_k(v) = s_k J(v_a - d_k) with J given
    by ``law`` = (a, b, ((c_k, x_k), ...)) as in ``compile_map.law_terms``, J(v) =
    a + b v + sum c_k |v - x_k|; ``scale`` and ``shift`` are s and d per element (None: 1, 0).
    Or (a flattened netlist) ``template``, a B-source template (devices/expression.py) on
    the nodes ``vin`` (m, k), shared by every element, with ``rows`` = (a, b, c, x) arrays
    (m,), (m,), (m, K), (m, K): each element's own abs-sum law (then ``template`` only names
    the form).

    As read from text (``lines`` given: each element's line): R, C, I runs of lines, and X
    instances of ``subckt`` with nodes ``ports`` (m, p) and the parameters ``pnames`` given
    as the columns of ``params`` (m, k).
    """

    kind: str
    names: GridNames
    a: np.ndarray | None = None
    b: np.ndarray | None = None
    values: np.ndarray | None = None
    law: tuple | None = None
    scale: np.ndarray | None = None
    shift: np.ndarray | None = None
    template: tuple | None = None
    vin: np.ndarray | None = None
    rows: tuple | None = None
    lines: np.ndarray | None = None
    subckt: str | None = None
    ports: np.ndarray | None = None
    pnames: tuple = ()
    params: np.ndarray | None = None

    def __len__(self):
        return len(self.names)

    def __eq__(self, other):
        if not isinstance(other, Block):
            return NotImplemented
        arrays = ("a", "b", "values", "scale", "shift", "vin", "lines", "ports", "params")
        keys = ("kind", "law", "template", "subckt", "pnames")
        return all(getattr(self, k) == getattr(other, k) for k in keys) and \
            _same_names(self.names, other.names) and \
            (self.rows is None) == (other.rows is None) and \
            (self.rows is None or all(_same(p, q) for p, q in zip(self.rows, other.rows))) and \
            all(_same(getattr(self, k), getattr(other, k)) for k in arrays)

    __hash__ = None

    def law_arrays(self):
        """(a, b, c, x) of every element's own law: arrays (m,), (m,), (m, K), (m, K)."""
        a0, b0, terms = self.law
        m = len(self)
        s = np.ones(m) if self.scale is None else np.asarray(self.scale, float)
        d = np.zeros(m) if self.shift is None else np.asarray(self.shift, float)
        c0 = np.array([t[0] for t in terms], float)
        x0 = np.array([t[1] for t in terms], float)
        return (s * (a0 - b0 * d), s * b0, s[:, None] * c0[None, :], x0[None, :] + d[:, None])

    def elements(self, nodes):
        """The block as ``Element``s; ``nodes`` is the circuit's ``block_nodes``."""
        from .model import Element

        if self.kind == "B":  # the map compiler's laws, imported only where a block has them
            from .compile_map import law_expr

        name = (lambda k: GROUND if k < 0 else nodes[k])  # noqa: E731
        uniform = self.scale is None and self.shift is None
        lines = [0] * len(self) if self.lines is None else self.lines.tolist()
        for k, el in enumerate(self.names):
            if self.kind == "X":
                yield Element(el, "X", tuple(name(int(i)) for i in self.ports[k]),
                              subckt=self.subckt, line=lines[k], params=tuple(
                                  zip(self.pnames, self.params[k].tolist())))
                continue
            pair = (name(int(self.a[k])), name(int(self.b[k])))
            if self.kind == "B" and self.template is not None:
                vin = [name(int(i)) for i in self.vin[k]]
                ex = _on_nodes(self.template, vin) if self.rows is None else law_expr(
                    _row_law(self.rows, k), vin[0])
                yield Element(el, "B", pair, expr=ex)
            elif self.kind == "B":
                law = self.law if uniform else _law_of(self, k)
                yield Element(el, "B", pair, expr=law_expr(law, pair[0]))
            else:
                yield Element(el, self.kind, pair, float(self.values[k]), line=lines[k])


def _same(x, y):
    """Equal arrays (or both None)."""
    if x is None or y is None:
        return x is None and y is None
    return np.array_equal(x, y)


def _same_names(x, y):
    """Equal name sequences (compared name by name unless both are ``GridNames``)."""
    if isinstance(x, GridNames) or isinstance(y, GridNames):
        return x == y
    return len(x) == len(y) and all(p == q for p, q in zip(x, y))


def _on_nodes(tpl, nodes):
    """Template ``tpl`` as an expression on node names (variable k reads ``nodes[k]``)."""
    return map_leaves(tpl, lambda e: ("v", nodes[e[1]]) if e[0] == "var" else e)


def _row_law(rows, k):
    """Element k's law tuple (a, b, ((c, x), ...)) from law rows (a, b, c, x)."""
    a, b, c, x = rows
    return float(a[k]), float(b[k]), tuple(zip(c[k].tolist(), x[k].tolist()))


def _law_of(block, k):
    """Element k's law tuple (``compile_map.scaled_law``)."""
    from .compile_map import scaled_law

    return scaled_law(block.law, 1.0 if block.scale is None else float(block.scale[k]),
                      0.0 if block.shift is None else float(block.shift[k]))


def expanded_elements(circuit):
    """Every element of ``circuit``: its blocks' expanded, then its plain elements.

    Consecutive blocks over grids of one shape are written element by element in turn (a
    cell's capacitor, bias and law together, as a subcircuit instance expands). Blocks as
    read (``lines`` given) and the plain elements are in line order, as in the text."""
    if any(b.lines is not None for b in circuit.blocks):
        out = [e for b in circuit.blocks for e in b.elements(circuit.block_nodes)]
        out.extend(circuit.elements)
        return tuple(sorted(out, key=lambda e: e.line))
    out, run = [], []
    for blk in circuit.blocks + (None,):
        if run and (blk is None or blk.names.shape != run[0].names.shape):
            parts = [list(b.elements(circuit.block_nodes)) for b in run]
            out.extend(e for row in zip(*parts) for e in row)
            run = []
        if blk is not None:
            run.append(blk)
    return tuple(out) + tuple(circuit.elements)


class Names:
    """A read-only sequence of names made of parts (``GridNames`` or lists) in order, with a
    lazy name -> position lookup (``get``, ``[]``, ``in``) that never tabulates a
    ``GridNames``."""

    def __init__(self, parts=()):
        self.parts = [p for p in parts if len(p)]
        self._starts = np.cumsum([0] + [len(p) for p in self.parts])
        self._tables = {}

    def __len__(self):
        return int(self._starts[-1])

    def __getitem__(self, k):
        k = _position(self, k)
        if isinstance(k, list):
            return k
        j = int(np.searchsorted(self._starts, k, side="right")) - 1
        return self.parts[j][k - int(self._starts[j])]

    def __iter__(self):
        for p in self.parts:
            yield from p

    def get(self, name, default=None):
        for j, p in enumerate(self.parts):
            if isinstance(p, GridNames):
                k = p.position(name)
            else:
                if j not in self._tables:
                    self._tables[j] = {n: i for i, n in enumerate(p)}
                k = self._tables[j].get(name)
            if k is not None:
                return int(self._starts[j]) + k
        return default

    def position(self, name):
        """The position of ``name`` (KeyError when absent)."""
        k = self.get(name)
        if k is None:
            raise KeyError(name)
        return k

    def positions(self, names):
        """Positions of ``names`` (an iterable of names, or a ``GridCells`` of one of the
        parts: then computed, not looked up); KeyError names the first unknown one."""
        if isinstance(names, GridCells):
            for j, p in enumerate(self.parts):
                if p == names.grid:
                    return int(self._starts[j]) + names.grid.cells(names.rows, names.cols)
            return np.fromiter((self.position(n) for n in names), dtype=np.int64)
        if isinstance(names, (list, tuple)) and names and all(
                isinstance(n, GridCells) for n in names):
            return np.concatenate([self.positions(n) for n in names])
        return np.fromiter((self.position(n) for n in names), dtype=np.int64)


@dataclass(frozen=True, eq=False)
class GridCells:
    """Some names of a ``GridNames``, given by their cells (rows[k], cols[k])."""

    grid: GridNames
    rows: np.ndarray
    cols: np.ndarray

    def __len__(self):
        return len(self.rows)

    def __iter__(self):
        return (self.grid.fmt.format(int(r), int(c)) for r, c in zip(self.rows, self.cols))

    @classmethod
    def of_rows(cls, grid, rows):
        """Every cell of the given ``rows`` of ``grid``, row by row."""
        rows = np.asarray(rows, np.int64)
        w = grid.shape[1]
        return cls(grid, np.repeat(rows, w), np.tile(np.arange(w, dtype=np.int64), len(rows)))

    @classmethod
    def every(cls, grid):
        """Every cell of ``grid``, row by row."""
        return cls.of_rows(grid, np.arange(grid.shape[0]))


class NameIndex:
    """A mapping name -> position over a ``Names`` (``[]``, ``get``, ``in``)."""

    def __init__(self, names):
        self.names = names if isinstance(names, Names) else Names(
            [names if isinstance(names, GridNames) else list(names)])

    def __getitem__(self, name):
        return self.names.position(name)

    def get(self, name, default=None):
        return self.names.get(name, default)

    def __contains__(self, name):
        return self.names.get(name) is not None

    def __len__(self):
        return len(self.names)

    def positions(self, names):
        return self.names.positions(names)


def as_names(names):
    """``names`` as a sequence a device group keeps: a ``Names``, ``GridNames``,
    ``PathNames`` or ``Picked`` as it is (never tabulated), anything else as a list."""
    return names if isinstance(names, (Names, GridNames, PathNames, Picked)) else list(names)


class PathNames:
    """The names ``lead + heads[i] + tails[j]`` for every head i and tail j, heads outer (a
    read-only sequence): the elements or internal nodes of many subcircuit instances,
    ``heads`` their instance names (a list), e.g. ``c.x0_0.ci`` for lead ``c.`` and tail
    ``.ci``."""

    def __init__(self, heads, tails, lead=""):
        self.heads, self.tails, self.lead = heads, list(tails), lead

    def __len__(self):
        return len(self.heads) * len(self.tails)

    def __getitem__(self, k):
        k = _position(self, k)
        if isinstance(k, list):
            return k
        i, j = divmod(k, len(self.tails))
        return self.lead + self.heads[i] + self.tails[j]

    def __iter__(self):
        lead, tails = self.lead, self.tails
        return (lead + h + t for h in self.heads for t in tails)


class Picked:
    """Items ``seq[order[k]]`` of a sequence (a read-only sequence)."""

    def __init__(self, seq, order):
        self.seq, self.order = seq, np.asarray(order, np.int64)

    def __len__(self):
        return len(self.order)

    def __getitem__(self, k):
        k = _position(self, k)
        if isinstance(k, list):
            return k
        return self.seq[int(self.order[k])]

    def __iter__(self):
        seq = self.seq
        return (seq[k] for k in self.order.tolist())


class NodeValues:
    """Values per node of a ``GridNames`` (a read-only mapping name -> value, e.g. ``.ic``)."""

    def __init__(self, grid, values):
        self.grid, self.values = grid, np.asarray(values, dtype=float)

    def __len__(self):
        return len(self.grid)

    def __iter__(self):
        return iter(self.grid)

    def __getitem__(self, name):
        k = self.grid.position(name)
        if k is None:
            raise KeyError(name)
        return float(self.values[k])

    def get(self, name, default=None):
        k = self.grid.position(name)
        return default if k is None else float(self.values[k])

    def items(self):
        return zip(self.grid, (float(v) for v in self.values))

    def keys(self):
        return iter(self.grid)

    def __eq__(self, other):
        try:
            return len(self) == len(other) and dict(self.items()) == dict(other.items())
        except AttributeError:
            return NotImplemented

    def cells(self):
        """Every node as a ``GridCells`` (positions computed, not looked up)."""
        return GridCells.every(self.grid)
