"""Obstacle corners (notches) and the higher bias the 4-neighbour chip gives the cells at them.

A **notch** of a free cell is a right angle of two free axis neighbours whose diagonal cell
between them is an obstacle (or beyond the array's edge): 0 to 4 per cell. A front reaching
the cell from one of the two must turn round that obstacle's corner, and the cell is driven
through fewer gates than it loads, so it switches late: with 4 neighbours the wave takes
16 ns per cell on open ground and 20 to 21 ns at two notches (docs/path-quality.md,
"Corners"). A cell's bias ``I_B x (1 + corner_bias x its notches)`` (``bias_scale``) makes up
for it; obstacle cells, which have no notches, keep ``I_B``. A straight wall and a straight
one-cell corridor have no notches; the cells on each side of a one-cell door have two each.
"""

import numpy as np

CORNER_BIAS_4 = 0.03  # default bias factor per notch, 4 neighbours and the default cell
# (chosen on training maps, docs/path-quality.md "Corners"; 0: no correction)


def notches(free):
    """(H, W) int: each free cell's notches (0 to 4; the array's edge is an obstacle)."""
    fr = np.asarray(free, dtype=bool)
    h, w = fr.shape
    p = np.pad(fr, 1, constant_values=False)
    at = lambda dr, dc: p[1 + dr:1 + dr + h, 1 + dc:1 + dc + w]  # noqa: E731
    return sum((fr & at(dr, 0) & at(0, dc) & ~at(dr, dc)).astype(int)
               for dr in (-1, 1) for dc in (-1, 1))


def bias_scale(free, factor):
    """(H, W) bias factors ``1 + factor x notches``; None when ``factor`` is 0 or the map
    has no notch (every cell at ``I_B``)."""
    if factor == 0:
        return None
    n = notches(free)
    if not n.any():
        return None
    return 1.0 + float(factor) * n
