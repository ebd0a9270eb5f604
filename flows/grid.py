"""Cell grids of array runs, without matplotlib: which vector holds cell (r, c), and crossings.

* ``cell_columns(names)``: the grid shape and the vector index of every cell ``v(n<r>_<c>)``.
* ``CellGrid``: a run's points (rows: time, then vectors) read as (rows, cols) voltage frames;
  ``GridRaw`` is one read from an ngspice rawfile, memory-mapped.
* ``crossings(time, volts, level)``: each column's first upward crossing of ``level``.
"""

import re

import numpy as np

from cnnpath.netlist.errors import CnnpathError

_CELL = re.compile(r"v\(n(\d+)_(\d+)\)$", re.IGNORECASE)


def cell_columns(names):
    """((rows, cols), index array (rows, cols), -1 where absent) of the cells ``v(n<r>_<c>)``
    among vector ``names``; None when no name is a cell voltage."""
    rc = [(k, _CELL.match(n)) for k, n in enumerate(names)]
    rc = [(k, int(m.group(1)), int(m.group(2))) for k, m in rc if m]
    if not rc:
        return None
    cols, rr, cc = (np.array(x) for x in zip(*rc))
    shape = (int(rr.max()) + 1, int(cc.max()) + 1)
    columns = np.full(shape, -1, dtype=np.int64)
    columns[rr, cc] = cols
    return shape, columns


def crossings(time, volts, level):
    """First upward crossing time of ``level`` per column of ``volts`` (P, K), linear between
    points; 0 where the column starts at or above ``level`` (as the engine's
    ``crossing_level``), nan where it never gets there."""
    time, volts = np.asarray(time), np.asarray(volts)
    above = volts >= level
    k = np.argmax(above, axis=0)
    hit = above[k, np.arange(volts.shape[1])] & (k > 0)
    out = np.full(volts.shape[1], np.nan)
    if len(volts):
        out[above[0]] = 0.0
    j = np.flatnonzero(hit)
    k = k[j]
    v0, v1 = volts[k - 1, j], volts[k, j]
    out[j] = time[k - 1] + (level - v0) / (v1 - v0) * (time[k] - time[k - 1])
    return out


class CellGrid:
    """An array run's time axis and per-point (rows, cols) cell voltages.

    ``names`` name the columns of ``data`` (points x vectors, time first); the grid shape is
    the largest row/column in the names + 1; cells missing from the run read as nan.
    """

    def __init__(self, names, data, path="<simulation>", what="the run"):
        self.path = str(path)
        self.data = data
        if not len(self.data):
            raise CnnpathError(f"{what} has no points", file=self.path)
        found = cell_columns(names)
        if found is None:
            raise CnnpathError(f"{what} has no cell voltages v(n<r>_<c>)", file=self.path)
        self.shape, self.columns = found
        self.time = np.array(self.data[:, 0])

    @property
    def tstop(self):
        """Time of the last point (s)."""
        return float(self.time[-1])

    def frame(self, k):
        """Cell voltages (V) of point ``k`` as a (rows, cols) array."""
        return self.block(k, k + 1)[0]

    def block(self, a, b):
        """Cell voltages of points ``a``..``b-1`` as a (b-a, rows, cols) array."""
        rows = np.asarray(self.data[a:b])
        out = np.full((len(rows),) + self.shape, np.nan)
        ok = self.columns >= 0
        out[:, ok] = rows[:, self.columns[ok]]
        return out

    def frame_at(self, t):
        """Cell voltages at time ``t``, linearly interpolated between accepted points."""
        k = int(np.searchsorted(self.time, t))
        if k <= 0:
            return self.frame(0)
        if k >= len(self.time):
            return self.frame(len(self.time) - 1)
        t0, t1 = self.time[k - 1], self.time[k]
        w = (t - t0) / (t1 - t0) if t1 > t0 else 1.0
        return (1.0 - w) * self.frame(k - 1) + w * self.frame(k)


class GridRaw(CellGrid):
    """A ``CellGrid`` read from an ngspice rawfile: binary ones are memory-mapped (a frame
    reads one point's row); ASCII ones are read whole by ``mna.read_raw``."""

    def __init__(self, path):
        from cnnpath.mna import read_raw

        names, data, _ = read_raw(str(path), mmap=True)
        super().__init__(names, data, path, what="rawfile")
