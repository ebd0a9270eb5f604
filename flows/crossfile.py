"""Crossings files (``cnnpath simulate --crossings FILE.npy``): each cell's first upward
crossing time (s) of a level, NaN where it never crosses, 0 where it starts at or above.

For a netlist written by ``cnnpath compile`` (its header records the map's size) the array
has the map's shape, cell (r, c) being node ``n<r>_<c>``. For any other netlist it is flat
over the circuit's nodes, and a names file beside it (``FILE.npy`` -> ``FILE.names.txt``)
lists their vectors ``v(node)``, one a line, in the array's order.
"""

import warnings
from itertools import islice
from pathlib import Path

import numpy as np

from cnnpath.netlist.errors import CnnpathError, CnnpathWarning
from cnnpath.netlist.fileio import atomic_output, check_writable, write_text_atomic

HEADER_LINES = 4  # the compiler's header line with the map size is the second line


def names_path(path):
    """The names file beside a flat crossings file: ``.npy`` replaced by ``.names.txt``."""
    p = Path(path)
    return p.with_name((p.name[:-4] if p.name.endswith(".npy") else p.name) + ".names.txt")


def netlist_shape(netlist):
    """(rows, cols) from the header of a netlist file written by ``cnnpath compile``; None
    for any other netlist (or one that cannot be read: the reader reports that)."""
    from cnnpath.netlist.compile_map import header_shape

    try:
        with open(netlist, encoding="latin-1") as f:
            return header_shape(islice(f, HEADER_LINES))
    except OSError:
        return None


def layout(sim, shape):
    """How a run's node crossings (engine node order) are stored: ``(index, names)``.

    With ``shape`` (a compiled map's) and every node ``n<r>_<c>`` present: the (rows, cols)
    array of node indices, names None. Otherwise all nodes in order and their vector names.
    """
    if shape is not None:
        where = sim.system.node_index
        idx = np.array([where.get(f"n{r}_{c}", -1) for r in range(shape[0])
                        for c in range(shape[1])], dtype=np.int64).reshape(shape)
        if (idx >= 0).all():
            return idx, None
        warnings.warn(f"the netlist's header records a {shape[0]}x{shape[1]} map but not every "
                      "cell node n<r>_<c> exists: crossings are written flat, with names",
                      CnnpathWarning, stacklevel=2)
    nodes = sim.system.nodes
    return np.arange(len(nodes)), [f"v({n})" for n in nodes]


def check_writable_pair(path, flat):
    """Fail now when the crossings file (and, ``flat``, its names file) cannot be written."""
    check_writable(path)
    if flat:
        check_writable(names_path(path))


def write_crossings(path, cross, names=None):
    """Write ``cross`` to ``path`` (.npy) and, given ``names``, the names file beside it;
    each file atomically, the names file first (a flat array never appears without it)."""
    if names is not None:
        write_text_atomic(names_path(path), "".join(n + "\n" for n in names))
    with atomic_output(path, "wb") as f:
        np.save(f, np.asarray(cross, dtype=np.float64))


def load_crossings(path, grid=False):
    """A crossings file's array (float, s); with ``grid`` it must be a map-shaped 2-D one.
    CnnpathError when it cannot be read or is not a crossings array."""
    try:
        a = np.load(path, allow_pickle=False)
    except OSError as e:
        raise CnnpathError(f"cannot read crossings: {e.strerror or e}", file=str(path)) from None
    except ValueError:
        raise CnnpathError("not a crossings file (a .npy array of times from `cnnpath "
                           "simulate --crossings`)", file=str(path)) from None
    if not isinstance(a, np.ndarray) or a.dtype.kind != "f" or a.ndim not in (1, 2) \
            or a.size == 0:
        raise CnnpathError("not a crossings file (expected a 1-D or 2-D float array of "
                           "times)", file=str(path))
    if grid and a.ndim != 2:
        raise CnnpathError("a flat crossings file (of a netlist not written by `cnnpath "
                           "compile`) has no map shape to draw", file=str(path))
    if (a[np.isfinite(a)] < 0).any() or np.isinf(a).any():
        raise CnnpathError("not a crossings file (negative or infinite times)", file=str(path))
    return a
