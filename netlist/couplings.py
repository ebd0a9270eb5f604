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

Eight neighbours (``compile --neighbours 8``) add two diagonal gates per 2x2 block with top
left cell (r, c): ``rd<r>_<c>`` joins (r, c) and (r+1, c+1), ``ra<r>_<c>`` joins (r, c+1)
and (r+1, c). No corner cutting: a diagonal gate is ``R = R_on,d + k * (max - min)`` of the
four intensities of its block, so it is on only when the whole block is one level (all free,
or all obstacle) and open (R_on,d + k on a binary map) when any cell of the block differs,
even a cell of the other diagonal. Open gates stay in the circuit, as the axis gates do.
A straight wall (or the array's edge) removes the diagonal gates across it; the mirror image
of each is the axis gate along the wall, so with 8 neighbours an axis gate between free cells
gets the removed diagonals' conductance (``1/R_on,d`` on a binary map; with grey levels and
mismatch draws as those gates would have it) per side where both cells beyond it are blocked
(``mirror_conductance``): a front then runs along a wall as in open space.
"""

import functools

import numpy as np

R_ON = 40e3
K_OPEN = 1e12
DIAG_RON = 100e3  # on-resistance of a diagonal gate: the most isotropic front (docs/diagonal.md)


def gate_resistances(intensity, ron=R_ON, k=K_OPEN, scale=None):
    """(rh, rv): arrays of shape (H, W-1) and (H-1, W) of pass-gate resistances in Ohm.

    ``scale``: (sh, sv) factors of each gate's on-conductance (device mismatch), or None."""
    a = np.asarray(intensity, dtype=np.float64)
    on_h, on_v = (ron, ron) if scale is None else (ron / scale[0], ron / scale[1])
    rh = on_h + k * np.abs(a[:, 1:] - a[:, :-1])
    rv = on_v + k * np.abs(a[1:, :] - a[:-1, :])
    return rh, rv


def diagonal_resistances(intensity, ron, k=K_OPEN, scale=None):
    """(rd, ra): arrays of shape (H-1, W-1) of diagonal pass-gate resistances in Ohm, each
    ``ron + k * (max - min)`` of its 2x2 block's intensities (no corner cutting).

    ``scale``: (sd, sa) factors of each gate's on-conductance (device mismatch), or None."""
    a = np.asarray(intensity, dtype=np.float64)
    quad = (a[:-1, :-1], a[:-1, 1:], a[1:, :-1], a[1:, 1:])
    spread = np.maximum.reduce(quad) - np.minimum.reduce(quad)
    on_d, on_a = (ron, ron) if scale is None else (ron / scale[0], ron / scale[1])
    return on_d + k * spread, on_a + k * spread


def mirror_conductance(free, diag_ron, intensity=None, k=K_OPEN, scale=None):
    """(gh, gv): conductance (S) added to the axis gates, shapes (H, W-1) and (H-1, W), with
    8 neighbours, per side of a gate between free cells p, q where both cells beyond it are
    blocked or outside the array: the mirror images of that side's two diagonal gates, which
    the wall removed (the module docstring). Each image joins p and q, so it is a diagonal
    gate over the mirrored block (p, q, q, p): ``1/(R_on,d / s + k |I_p - I_q|)``, ``s`` that
    diagonal's mismatch factor (``scale`` = (sd, sa), (H-1, W-1) each, or None; 1 at the
    array's edge, where no gate was drawn), and the two diagonals of a side are averaged."""
    fr = np.asarray(free, dtype=bool)
    h, w = fr.shape
    f = np.pad(fr, 1, constant_values=False)
    a = np.zeros((h, w)) if intensity is None else np.asarray(intensity, dtype=np.float64)
    ones = np.ones((h - 1, w - 1))
    # every block's two diagonal factors, padded with nominal blocks all round: block (i, j)
    # (top left cell (i, j)) at [i + 1, j + 1]
    sd, sa = (np.pad(x, 1, constant_values=1.0) for x in ((ones, ones) if scale is None
                                                           else scale))

    def image(grey, b):  # the mean image conductance of the two diagonals of blocks ``b``
        return 0.5 * sum(1.0 / (diag_ron / s[b] + k * grey) for s in (sd, sa))

    # gate (r, c)-(r, c+1): padded cells (r+1, c+1), (r+1, c+2); blocks (r-1, c) and (r, c)
    pair = f[1:-1, 1:-2] & f[1:-1, 2:-1]
    up, down = ~f[:-2, 1:-2] & ~f[:-2, 2:-1], ~f[2:, 1:-2] & ~f[2:, 2:-1]
    grey = np.abs(a[:, 1:] - a[:, :-1])
    gh = np.where(pair & up, image(grey, np.s_[0:h, 1:w]), 0.0)
    gh += np.where(pair & down, image(grey, np.s_[1:h + 1, 1:w]), 0.0)
    # gate (r, c)-(r+1, c): blocks (r, c-1) and (r, c)
    pair = f[1:-2, 1:-1] & f[2:-1, 1:-1]
    left, right = ~f[1:-2, :-2] & ~f[2:-1, :-2], ~f[1:-2, 2:] & ~f[2:-1, 2:]
    grey = np.abs(a[1:, :] - a[:-1, :])
    gv = np.where(pair & left, image(grey, np.s_[1:h, 0:w]), 0.0)
    gv += np.where(pair & right, image(grey, np.s_[1:h, 1:w + 1]), 0.0)
    return gh, gv


def with_mirror(r, g):
    """Resistances ``r`` in parallel with conductances ``g`` (``r`` itself where g = 0)."""
    return np.where(g > 0, 1.0 / (1.0 / r + g), r)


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


def free_edges(free):
    """(i, j): cell indices (r*W + c) of every 4-neighbour pair of free cells, i < j."""
    free = np.asarray(free, dtype=bool)
    h, w = free.shape
    idx = np.arange(h * w).reshape(h, w)
    eh = free[:, 1:] & free[:, :-1]
    ev = free[1:, :] & free[:-1, :]
    i = np.concatenate((idx[:, :-1][eh], idx[:-1, :][ev]))
    j = np.concatenate((idx[:, 1:][eh], idx[1:, :][ev]))
    return i, j


def diagonal_edges(free):
    """(i, j): cell indices of every diagonal pair whose 2x2 block is all free, i < j
    (``rd`` pairs then ``ra`` pairs, row-major): the diagonal moves without corner cutting."""
    free = np.asarray(free, dtype=bool)
    h, w = free.shape
    idx = np.arange(h * w).reshape(h, w)
    ok = free[:-1, :-1] & free[:-1, 1:] & free[1:, :-1] & free[1:, 1:]
    i = np.concatenate((idx[:-1, :-1][ok], idx[:-1, 1:][ok]))
    j = np.concatenate((idx[1:, 1:][ok], idx[1:, :-1][ok]))
    return i, j


def free_graph(free, weights=None):
    """Sparse adjacency (CSR) of 4-neighbouring free cells, cell index r*W + c.

    ``weights`` (optional) gives each ``free_edges`` pair's weight, else 1."""
    h, w = np.shape(free)
    i, j = free_edges(free)
    data = np.ones(i.size, dtype=np.int8) if weights is None else weights
    from scipy.sparse import coo_matrix  # graph functions only: the CLI imports the constants

    return coo_matrix((data, (i, j)), shape=(h * w, h * w)).tocsr()


def raised_gates(mapdata, start, target, ron=R_ON, k=K_OPEN):
    """Pass gates that grey differences raise above ``ron`` on the free path from ``start`` to
    ``target`` crossing fewest of them (shortest among those), in path order.

    Returns [(name, (r, c), (r, c), ohms)], or None when no free path joins the two cells:
    with ``mapdata.free`` read as BFS reads it, these are the couplings a wave must cross.
    """
    free, a = mapdata.free, mapdata.intensity
    h, w = free.shape
    i, j = free_edges(free)
    ohms = ron + k * np.abs(a.ravel()[i] - a.ravel()[j])
    raised = ohms > ron
    graph = free_graph(free, np.where(raised, 1.0 + h * w, 1.0))
    s, t = start[0] * w + start[1], target[0] * w + target[1]
    from scipy.sparse.csgraph import dijkstra

    d, pred = dijkstra(graph, directed=False, indices=t, return_predecessors=True)
    if not np.isfinite(d[s]):
        return None
    out, cell = [], s
    flat = a.ravel()
    while cell != t:
        nxt = int(pred[cell])
        lo, hi = min(cell, nxt), max(cell, nxt)
        r_ohm = ron + k * abs(flat[lo] - flat[hi])
        if r_ohm > ron:
            r, c = divmod(lo, w)
            name = f"rh{r}_{c}" if hi == lo + 1 else f"rv{r}_{c}"
            out.append((name, (r, c), divmod(hi, w), float(r_ohm)))
        cell = nxt
    return out


BFS_KEPT, BFS_KEPT_CELLS = 8, 1 << 16  # distance tables kept: the latest maps of this size


def bfs_distances(free, source):
    """Steps from ``source`` (r, c) to every cell over free 4-neighbours; -1 where unreachable.

    A level-synchronous BFS on the grid: one vectorised step per distance (no graph built).
    The tables of the last ``BFS_KEPT`` maps of at most ``BFS_KEPT_CELLS`` cells are kept
    (a sweep's chips of one map and target ask for the same one): each call gets a copy."""
    free = np.asarray(free, dtype=bool)
    if free.size > BFS_KEPT_CELLS:
        return _bfs(free, source)
    return _kept_bfs(free.shape, (int(source[0]), int(source[1])), free.tobytes()).copy()


@functools.lru_cache(maxsize=BFS_KEPT)
def _kept_bfs(shape, source, free_bytes):
    return _bfs(np.frombuffer(free_bytes, dtype=bool).reshape(shape), source)


def _bfs(free, source):
    h, w = free.shape
    dist = np.full(h * w, -1, dtype=np.int64)
    flat = free.ravel()
    s = int(source[0]) * w + int(source[1])
    if not flat[s]:
        dist[s] = 0  # as a graph search from an isolated node: itself at 0, nothing else
        return dist.reshape(h, w)
    open_ = flat.copy()  # free and not yet reached
    open_[s] = False
    dist[s] = 0
    front, d = np.array([s], dtype=np.int64), 0
    col = np.arange(h * w, dtype=np.int64) % w
    slot = np.empty(h * w, dtype=np.int64)
    while front.size:
        d += 1
        c = col[front]
        nbrs = np.concatenate((front[c > 0] - 1, front[c < w - 1] + 1,
                               front[front >= w] - w, front[front < (h - 1) * w] + w))
        nbrs = nbrs[open_[nbrs]]
        slot[nbrs] = np.arange(nbrs.size)  # one entry per cell survives: the last written
        nbrs = nbrs[slot[nbrs] == np.arange(nbrs.size)]
        open_[nbrs] = False
        dist[nbrs] = d
        front = nbrs
    return dist.reshape(h, w)


def free_regions(free):
    """(count, labels): 4-connected regions of free cells; obstacle cells get label -1."""
    free = np.asarray(free, dtype=bool)
    from scipy.sparse.csgraph import connected_components

    n, labels = connected_components(free_graph(free), directed=False)
    labels = labels.reshape(free.shape)
    # obstacle cells are singletons in the graph; relabel free regions 0..m-1
    lab = np.where(free, labels, -1)
    uniq, inv = np.unique(lab[free], return_inverse=True)
    lab[free] = inv
    return uniq.size, lab
