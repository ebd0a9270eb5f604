"""A rawfile's vectors: name, type and the unknown each one reads, in ngspice 39's order.

Without ``.save`` ngspice 39 writes ``time``, then ``v(node)`` for every node in order of
first appearance, then ``i(source)`` for every branch: B sources with ``V=`` before V
sources, each kind in reverse order of appearance (the order its setup numbers them).
``saved`` keeps the vectors ``.save`` cards list, in their order; ``matching`` those whose
names match glob patterns.
"""

import fnmatch
import re
import warnings
from dataclasses import dataclass

import numpy as np

from cnnpath.netlist.errors import CnnpathWarning, NetlistError


@dataclass(frozen=True)
class Vectors:
    """Rawfile variables after ``time``: ``names``, ``types`` and ``columns`` (the index of
    each one's unknown in the engine's state vector, of length ``n_state``)."""

    names: tuple
    types: tuple
    columns: np.ndarray
    n_state: int

    def raw_names(self):
        """(names, types) of the rawfile header, ``time`` first."""
        return ["time", *self.names], ["time", *self.types]

    @property
    def identity(self):
        """True when the vectors are the whole state vector, in its order."""
        return np.array_equal(self.columns, np.arange(self.n_state))

    def take(self, keep):
        """The vectors at positions ``keep``, in that order."""
        keep = np.asarray(keep, dtype=np.int64)
        return Vectors(tuple(self.names[k] for k in keep), tuple(self.types[k] for k in keep),
                       self.columns[keep], self.n_state)


def all_vectors(sim):
    """Every vector of ``sim`` (an mna.Simulator) in ngspice 39's default order."""
    s = sim.system
    branch = {name: s.n_nodes + k for k, name in enumerate(s.branch_names)}
    els = sim.circuit.elements
    bv = [e.name for e in els if e.kind == "B" and e.btype == "V"]
    vs = [e.name for e in els if e.kind == "V"]
    order = bv[::-1] + vs[::-1]
    names = tuple([f"v({n})" for n in s.nodes] + [f"i({b})" for b in order])
    types = ("voltage",) * len(s.nodes) + ("current",) * len(order)
    cols = np.concatenate([np.arange(s.n_nodes), [branch[b] for b in order]]).astype(np.int64)
    return Vectors(names, types, cols, s.n)


def saved(vectors, saves, source=None):
    """The ``vectors`` a netlist's ``.save`` list (``Circuit.saves``) names, in its order;
    all of them for an empty list or one holding ``all``. A name the circuit lacks is dropped
    with a warning, as ngspice 39 drops it; NetlistError when none is left (ngspice then
    runs no analysis)."""
    if not saves or "all" in saves:
        return vectors
    where = {n: k for k, n in enumerate(vectors.names)}
    keep = [where[n] for n in saves if n in where]
    unknown = [n for n in saves if n not in where]
    if not keep:
        raise NetlistError(f".save names no vector of the circuit ({', '.join(unknown)}); "
                           "ngspice 39 runs no analysis then", file=source)
    if unknown:
        warnings.warn(f".save {' '.join(unknown)}: not in the circuit, not saved (as in "
                      "ngspice 39)", CnnpathWarning, stacklevel=2)
    return vectors.take(keep)


def matching(vectors, patterns):
    """The ``vectors`` whose names match any of the glob ``patterns`` (fnmatch, case
    ignored), pattern by pattern, each pattern's matches in the vectors' order, no repeats.
    NetlistError names a pattern that matches nothing."""
    taken, keep = set(), []
    for pat in patterns:
        match = re.compile(fnmatch.translate(pat.lower())).match
        hits = [k for k, n in enumerate(vectors.names) if match(n)]
        if not hits:
            raise NetlistError(f"--save {pat!r} matches no vector (names look like "
                               f"{', '.join(vectors.names[:2]) or 'v(node)'})")
        keep += [k for k in hits if k not in taken]
        taken.update(hits)
    return vectors.take(keep)
