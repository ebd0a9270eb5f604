"""One-cell doors in walls, and the stronger axis gates the 8-neighbour chip gives them.

A front passing a one-cell opening reaches the cell beyond it through one gate, while that
cell is loaded by its resting neighbours (five with 8 neighbours); it switches late, and a
route through the door arrives later than a longer one round it (docs/path-quality.md).
Multiplying the on-conductance of the two axis gates through a door (``door_scale``) makes
up for it. A door, as ``doors`` tells it from the programmed map alone, is a free cell with

* free cells on both sides along one axis (the way through),
* obstacles (or the array's edge) on both sides along the other, ``run`` cells each way
  (the wall extends beyond the door), and
* on each side of the wall a free 2x2 block holding the cell beyond the door and the one
  next to it along the wall (the door opens into rooms, not into a corridor).

So a gap between two scattered obstacles, whose neighbours along the wall are mostly free,
and a cell of a one-cell corridor, beyond which no 2x2 block is free, are not doors.
"""

import numpy as np

DOOR_RUN = 2  # obstacle cells each way along the wall beyond the door
DOOR_GAIN_8 = 6.0  # default on-conductance factor of a door's axis gates, 8 neighbours
# (chosen on training maps, docs/path-quality.md "Doors")


def doors(free, run=None):
    """(ns, ew): (H, W) bool masks of doors passed north-south and east-west (``run``
    None: ``DOOR_RUN``)."""
    run = DOOR_RUN if run is None else int(run)
    fr = np.asarray(free, dtype=bool)
    return _doors_ns(fr, run), _doors_ns(fr.T, run).T


def _doors_ns(fr, run):
    """Doors passed north-south: the wall runs east-west through the cell."""
    h, w = fr.shape
    m = run + 1  # padding: the array's edge is wall, and beyond it nothing is free
    p = np.pad(fr, m, constant_values=False)

    def at(dr, dc):  # the cell (r + dr, c + dc) of every (r, c)
        return p[m + dr:m + dr + h, m + dc:m + dc + w]

    ok = fr & at(-1, 0) & at(1, 0)
    for k in range(1, run + 1):
        ok &= ~at(0, -k) & ~at(0, k)
    for d in (-1, 1):  # the room beyond, north then south: a free 2x2 block at the door
        side = np.zeros_like(ok)
        for e in (-1, 1):
            side |= at(d, 0) & at(2 * d, 0) & at(d, e) & at(2 * d, e)
        ok &= side
    return ok


def door_scale(free, gain, run=None):
    """(sh, sv): on-conductance factors (H, W-1), (H-1, W) of the axis gates, ``gain`` on
    the two gates through each door (``doors``, ``run`` as there) and 1 elsewhere; None
    when ``gain`` is 1."""
    if gain == 1:
        return None
    fr = np.asarray(free, dtype=bool)
    h, w = fr.shape
    ns, ew = doors(fr, run)
    sh, sv = np.ones((h, w - 1)), np.ones((h - 1, w))
    for r, c in np.argwhere(ns):  # gates (r-1, c)-(r, c) and (r, c)-(r+1, c): 0 < r < H-1
        sv[r - 1:r + 1, c] = gain
    for r, c in np.argwhere(ew):
        sh[r, c - 1:c + 1] = gain
    return sh, sv


def combined_scale(scale, extra):
    """Gate factor pairs multiplied (either may be None: no factor)."""
    if extra is None:
        return scale
    if scale is None:
        return extra
    return scale[0] * extra[0], scale[1] * extra[1]
