"""Benchmark maps of the Moving AI kinds, and scenario files for them in the Moving AI format.

The generators return a boolean array (True = free), seeded: ``random_map`` (obstacle cells
at a density), ``rooms_map`` (square rooms, one door in each wall between two rooms),
``maze_map`` (a perfect maze of corridors of one width) and ``warehouse_map`` (rows of
shelves between aisles). Moving AI's own are 512 x 512 (random, rooms, mazes) and the
warehouses of the multi-agent set about 63 x 161; any size is accepted here.
``write_map`` writes the ``.map`` text; ``make_scenario`` draws start/goal pairs with their
optimum (octile, no corner cutting, by networkx) and ``format_scen`` (netlist/scen.py) writes
them.
"""

import math

import numpy as np

from cnnpath.netlist.couplings import free_regions
from cnnpath.netlist.errors import MapError
from cnnpath.netlist.scen import Instance

KINDS = ("random", "rooms", "maze", "warehouse")
BUCKET = 4.0  # Moving AI's bucket width: instance k of a file lies in bucket optimal // 4


def random_map(h, w, density=0.2, seed=0):
    """Each cell an obstacle with probability ``density``."""
    return np.random.default_rng(seed).random((h, w)) >= density


def rooms_map(h, w, room=8, seed=0):
    """Rooms of ``room`` x ``room`` free cells inside one-cell walls; every wall between two
    neighbouring rooms has one door, at a random place."""
    rng = np.random.default_rng(seed)
    free = np.ones((h, w), dtype=bool)
    step = room + 1
    free[room::step, :] = False
    free[:, room::step] = False
    for r0 in range(0, h, step):
        for c0 in range(0, w, step):
            r1, c1 = min(r0 + room, h), min(c0 + room, w)
            if c1 < w:  # the wall to the right
                free[r0 + rng.integers(r1 - r0), c1] = True
            if r1 < h:  # the wall below
                free[r1, c0 + rng.integers(c1 - c0)] = True
    return free


def maze_map(h, w, corridor=1, seed=0):
    """A perfect maze (one path between any two cells, depth-first) of corridors
    ``corridor`` cells wide between one-cell walls."""
    rng = np.random.default_rng(seed)
    step = corridor + 1
    rows, cols = max((h + 1) // step, 1), max((w + 1) // step, 1)
    free = np.zeros((h, w), dtype=bool)

    def carve(r, c, dr=0, dc=0):
        r0, c0 = r * step - (step if dr > 0 else 0), c * step - (step if dc > 0 else 0)
        r1 = r * step + corridor + (step if dr < 0 else 0)
        c1 = c * step + corridor + (step if dc < 0 else 0)
        free[max(r0, 0):r1, max(c0, 0):c1] = True

    seen = np.zeros((rows, cols), dtype=bool)
    stack = [(0, 0)]
    seen[0, 0] = True
    carve(0, 0)
    while stack:
        r, c = stack[-1]
        nxt = [(r + dr, c + dc, dr, dc) for dr, dc in ((0, 1), (1, 0), (0, -1), (-1, 0))
               if 0 <= r + dr < rows and 0 <= c + dc < cols and not seen[r + dr, c + dc]]
        if not nxt:
            stack.pop()
            continue
        nr, nc, dr, dc = nxt[rng.integers(len(nxt))]
        seen[nr, nc] = True
        carve(nr, nc, dr, dc)  # the new cell and the wall back to (r, c)
        stack.append((nr, nc))
    return free


def warehouse_map(h, w, shelf=10, aisle=2, margin=2, seed=0):
    """Shelves ``shelf`` cells long and 2 deep, in rows, with aisles ``aisle`` wide between
    them and a free ``margin`` around (the layout of the multi-agent warehouses; ``seed``
    is not used: the layout is regular)."""
    free = np.ones((h, w), dtype=bool)
    for r in range(margin, h - margin - 1, 2 + aisle):
        for c in range(margin, w - margin - shelf + 1, shelf + aisle):
            free[r:r + 2, c:c + shelf] = False
    return free


def make_map(kind, h, w, seed=0, **kw):
    """The ``kind`` generator's map (``KINDS``)."""
    gens = {"random": random_map, "rooms": rooms_map, "maze": maze_map,
            "warehouse": warehouse_map}
    if kind not in gens:
        raise MapError(f"unknown map kind {kind!r} (choose from {', '.join(KINDS)})")
    return gens[kind](h, w, seed=seed, **kw)


def write_map(free):
    """The Moving AI ``.map`` text of a boolean map (``.`` free, ``@`` blocked)."""
    h, w = free.shape
    body = "\n".join("".join("." if f else "@" for f in row) for row in free)
    return f"type octile\nheight {h}\nwidth {w}\nmap\n{body}\n"


def write_benchmark(folder, name, free, count, seed=0, min_optimal=1.0):
    """Write the map ``free`` as ``folder/name`` and ``count`` instances of it (``make_scenario``)
    as ``folder/name.scen``; return the scenario file's path and the instances."""
    from pathlib import Path

    from cnnpath.netlist.scen import format_scen

    folder = Path(folder)
    (folder / name).write_text(write_map(free))
    insts = make_scenario(free, name, count, seed=seed, min_optimal=min_optimal)
    scen = folder / f"{name}.scen"
    scen.write_text(format_scen(insts))
    return scen, insts


def make_scenario(free, map_name, count, seed=0, min_optimal=1.0):
    """``count`` instances on ``free`` between cells of its largest 4-connected region, at
    least ``min_optimal`` apart, sorted by optimum (octile, no corner cutting); buckets as
    Moving AI's (``optimal // 4``)."""
    import networkx as nx

    from .solve import grid_graph

    rng = np.random.default_rng(seed)
    n, labels = free_regions(free)
    if n == 0:
        raise MapError(f"{map_name} has no free cell")
    sizes = np.bincount(labels[labels >= 0])
    cells = np.argwhere(labels == int(np.argmax(sizes)))
    h, w = free.shape
    g = grid_graph(free, 8)
    found = []
    for _ in range(count * 50):
        if len(found) == count:
            break
        gr, gc = (int(v) for v in cells[rng.integers(len(cells))])
        dist = nx.single_source_dijkstra_path_length(g, gr * w + gc) if len(cells) > 1 else {}
        far = [(node, d) for node, d in dist.items() if d >= min_optimal]
        if far:
            node, d = far[rng.integers(len(far))]
            found.append(((node // w, node % w), (gr, gc), float(d)))
    if len(found) < count:
        raise MapError(f"{map_name}: only {len(found)} of {count} pairs at least "
                       f"{min_optimal:g} apart")
    found.sort(key=lambda f: f[2])
    return [Instance(k, int(math.floor(d / BUCKET)), map_name, w, h, s, t, d)
            for k, (s, t, d) in enumerate(found)]
