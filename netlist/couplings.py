"""Template image method: pass-gate resistances between 4-neighbours from pixel intensities.

The coupling between 4-neighbours p and q is a resistor ``R = R_on + k * |I_p - I_q|``.
``R_on`` (default 40 kOhm = 1/G) couples two pixels of equal intensity; ``k`` (default
1e12 Ohm) makes a full contrast (|dI| = 1) an effectively open gate: at the largest possible
voltage across it the current is below a picoampere, six orders under the bias margin that
decides whether a cell switches. Every 4-neighbour pair always gets its pass gate, so
re-programming a map only changes values, never the circuit's structure.

Names: ``rh<r>_<c>`` joins (r, c) and (r, c+1); ``rv<r>_<c>`` joins (r, c) and (r+1, c).
``gate_names`` and ``gate_values`` use one fixed order (all ``rh`` row-major, then all
``rv`` row-major), the order ``program`` returns for ``Simulator.set_resistances``.
"""

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components, dijkstra

R_ON = 40e3
K_OPEN = 1e12


def gate_resistances(intensity, ron=R_ON, k=K_OPEN, scale=None):
    """(rh, rv): arrays of shape (H, W-1) and (H-1, W) of pass-gate resistances in Ohm.

    ``scale``: (sh, sv) factors of each gate's on-conductance (device mismatch), or None."""
    a = np.asarray(intensity, dtype=np.float64)
    on_h, on_v = (ron, ron) if scale is None else (ron / scale[0], ron / scale[1])
    rh = on_h + k * np.abs(a[:, 1:] - a[:, :-1])
    rv = on_v + k * np.abs(a[1:, :] - a[:-1, :])
    return rh, rv


def gate_values(intensity, ron=R_ON, k=K_OPEN):
    """All pass-gate resistances as one 1-D array in ``gate_names`` order."""
    rh, rv = gate_resistances(intensity, ron, k)
    return np.concatenate((rh.ravel(), rv.ravel()))


def gate_names(shape):
    """All pass-gate element names for an (H, W) array, in the fixed order."""
    h, w = shape
    names = [f"rh{r}_{c}" for r in range(h) for c in range(w - 1)]
    names += [f"rv{r}_{c}" for r in range(h - 1) for c in range(w)]
    return names


def program(mapdata, ron=R_ON, k=K_OPEN):
    """(names, values) re-programming every pass gate of the array for ``mapdata``."""
    return gate_names(mapdata.shape), gate_values(mapdata.intensity, ron, k)


def free_graph(free):
    """Sparse adjacency (CSR) of 4-neighbouring free cells, cell index r*W + c."""
    free = np.asarray(free, dtype=bool)
    h, w = free.shape
    idx = np.arange(h * w).reshape(h, w)
    eh = free[:, 1:] & free[:, :-1]
    ev = free[1:, :] & free[:-1, :]
    i = np.concatenate((idx[:, :-1][eh], idx[:-1, :][ev]))
    j = np.concatenate((idx[:, 1:][eh], idx[1:, :][ev]))
    ones = np.ones(i.size, dtype=np.int8)
    return coo_matrix((ones, (i, j)), shape=(h * w, h * w)).tocsr()


def bfs_distances(free, source):
    """Steps from ``source`` (r, c) to every cell over free 4-neighbours; -1 where unreachable."""
    free = np.asarray(free, dtype=bool)
    h, w = free.shape
    d = dijkstra(free_graph(free), directed=False, indices=source[0] * w + source[1],
                 unweighted=True)
    out = np.where(np.isfinite(d), d, -1).astype(np.int64)
    return out.reshape(h, w)


def free_regions(free):
    """(count, labels): 4-connected regions of free cells; obstacle cells get label -1."""
    free = np.asarray(free, dtype=bool)
    n, labels = connected_components(free_graph(free), directed=False)
    labels = labels.reshape(free.shape)
    # obstacle cells are singletons in the graph; relabel free regions 0..m-1
    lab = np.where(free, labels, -1)
    uniq, inv = np.unique(lab[free], return_inverse=True)
    lab[free] = inv
    return uniq.size, lab
