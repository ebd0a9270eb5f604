"""Static figures of the paper from cnnpath's own runs (matplotlib, Agg backend).

* ``GridRaw``: an ngspice rawfile of an array run, memory-mapped; frames of the cell voltages
  ``v(n<r>_<c>)`` as (rows, cols) arrays without loading the waveform history.
* ``plot_frames`` (Figs. 5, 6), ``plot_paths`` (Figs. 7, 8), ``plot_transitions`` (Fig. 9),
  ``plot_cell`` (Figs. 1, 4), ``plot_speed`` (Table 1).

Every figure has a fixed size in pixels (``figsize * DPI``, no tight bounding box), so callers
and tests know the image size; files are written atomically.
"""

import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402

from cnnpath.mna import read_raw  # noqa: E402
from cnnpath.netlist.errors import CnnpathError  # noqa: E402
from cnnpath.netlist.fileio import atomic_output  # noqa: E402

DPI = 100
V_MAX = 1.8  # V, white in the grey images (0 V is black), as in the paper
FRAME_INCH = 2.6  # inches, the longer side of a frame in a frame grid
STRETCH = 2.0  # a very wide or tall frame's longer side grows up to this many FRAME_INCH
MIN_SLOT = 1.0  # inches, narrowest slot of a frame (its time stamp fits)
MIN_WIDTH = 3.4  # inches, narrowest frame figure (its heading fits)
LABEL, GAP, MARGIN, HEAD = 0.3, 0.12, 0.12, 0.72  # inches: time stamp, gaps, heading

plt.rcParams.update({"font.size": 10, "axes.titlesize": 11, "axes.labelsize": 10})

_CELL = re.compile(r"v\(n(\d+)_(\d+)\)$", re.IGNORECASE)


# ----------------------------------------------------------------------------- rawfiles

class GridRaw:
    """An array run's rawfile: time axis and per-point (rows, cols) cell voltages.

    Binary rawfiles are memory-mapped (a frame reads one point's row); ASCII ones are read
    whole by ``mna.read_raw``. The grid shape is the largest row/column in the names + 1;
    cells missing from the file read as nan.
    """

    def __init__(self, path):
        self.path = str(path)
        names, self.data, _ = read_raw(self.path, mmap=True)
        if not len(self.data):
            raise CnnpathError("rawfile has no points", file=self.path)
        rc = [(k, _CELL.match(n)) for k, n in enumerate(names)]
        rc = [(k, int(m.group(1)), int(m.group(2))) for k, m in rc if m]
        if not rc:
            raise CnnpathError("rawfile has no cell voltages v(n<r>_<c>)", file=self.path)
        cols, rr, cc = (np.array(x) for x in zip(*rc))
        self.shape = (int(rr.max()) + 1, int(cc.max()) + 1)
        self.columns = np.full(self.shape, -1, dtype=np.int64)
        self.columns[rr, cc] = cols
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


def is_rawfile(path):
    """True when ``path`` starts like an ngspice rawfile (``Title:``)."""
    try:
        with open(path, "rb") as f:
            return f.read(6) == b"Title:"
    except OSError:
        return False


# ----------------------------------------------------------------------------- helpers

def time_label(t):
    """A time stamp: ``t = 120 ns`` below 10 us, ``t = 12.3 us`` above."""
    return f"t = {t * 1e9:.0f} ns" if t < 10e-6 else f"t = {t * 1e6:.1f} us"


def obstacle_segments(free):
    """Line segments (K, 2, 2) in (x, y) image coordinates along every free/blocked boundary.

    Cell (r, c) covers [c - 0.5, c + 0.5] x [r - 0.5, r + 0.5], as ``imshow`` draws it;
    the outer edge of free cells at the array border is included.
    """
    f = np.pad(np.asarray(free, dtype=bool), 1, constant_values=False)
    h = np.argwhere(f[1:, 1:-1] != f[:-1, 1:-1])  # horizontal edges: between rows r-1 and r
    v = np.argwhere(f[1:-1, 1:] != f[1:-1, :-1])  # vertical edges: between columns c-1 and c
    hy = h[:, 0] - 0.5
    hseg = np.stack([np.stack([h[:, 1] - 0.5, hy], 1), np.stack([h[:, 1] + 0.5, hy], 1)], 1)
    vx = v[:, 1] - 0.5
    vseg = np.stack([np.stack([vx, v[:, 0] - 0.5], 1), np.stack([vx, v[:, 0] + 0.5], 1)], 1)
    return np.concatenate([hseg, vseg]).astype(float)


def draw_outline(ax, free, color="tab:red", lw=0.8):
    """Draw the obstacle outline of a free mask over an image axis."""
    ax.add_collection(LineCollection(obstacle_segments(free), colors=color, linewidths=lw))


def save(fig, path):
    """Write the figure to ``path`` atomically (format from the suffix) and close it."""
    fmt = Path(path).suffix.lstrip(".").lower() or "png"
    try:
        with atomic_output(path, "wb") as f:
            fig.savefig(f, format=fmt, dpi=DPI)
    except (OSError, ValueError) as e:
        raise CnnpathError(f"cannot write figure: {e}", file=str(path)) from None
    finally:
        plt.close(fig)


def _grey(ax, frame):
    ax.imshow(frame, cmap="gray", vmin=0.0, vmax=V_MAX, interpolation="nearest")
    ax.set_xticks([])
    ax.set_yticks([])


# ----------------------------------------------------------------------------- figures

def frame_inches(shape):
    """(width, height) in inches of one frame of an (H, W) array: square cells, the longer
    side FRAME_INCH, stretched up to STRETCH times for very wide or tall arrays."""
    h, w = shape
    a = w / h
    long = FRAME_INCH * min(np.sqrt(max(a, 1 / a)), STRETCH)
    return (long, long / a) if a >= 1 else (long * a, long)


def _slot(shape):
    """(width, height) of a frame's slot in the grid: the frame, at least MIN_SLOT wide."""
    fw, fh = frame_inches(shape)
    return max(fw, MIN_SLOT), fh


def frame_grid(n, cols=None, shape=(1, 1)):
    """(rows, cols) of a grid holding ``n`` frames: by default at most 4 per row and no
    wider than 4 square frames."""
    if cols is None:
        fit = int(4 * FRAME_INCH // _slot(shape)[0])
        cols = min(n, 4, max(fit, 1))
    cols = max(1, min(int(cols), n))
    return -(-n // cols), cols


def frames_figsize(n, cols=None, shape=(1, 1)):
    """Figure size (inches) of ``plot_frames`` for ``n`` frames of an (H, W) array."""
    rows, cols = frame_grid(n, cols, shape)
    sw, sh = _slot(shape)
    width = max(2 * MARGIN + cols * sw + (cols - 1) * GAP, MIN_WIDTH)
    height = HEAD + rows * (LABEL + sh) + (rows - 1) * GAP + MARGIN
    return round(width * DPI) / DPI, round(height * DPI) / DPI  # whole pixels


def frames_heading(shape, title=None):
    """(title, scale note) above a frame grid; the note is kept under a caller's title."""
    h, w = shape
    return (title or f"Cell voltages, {h}x{w} array",
            f"grey scale: black 0 V, white {V_MAX:g} V")


def plot_frames(raw, times, out, free=None, cols=None, title=None):
    """A grid of grey frames (0 V black .. 1.8 V white) at ``times`` with time stamps.

    ``raw`` is a GridRaw; ``free`` (the map's free mask) adds the obstacle outline. Each
    frame keeps the array's aspect (square cells) and the grid is packed around them.
    """
    times = list(times)
    if not times:
        raise CnnpathError("no frame times given")
    if free is not None and np.shape(free) != raw.shape:
        raise CnnpathError(f"map is {np.shape(free)[0]}x{np.shape(free)[1]} but the rawfile's "
                           f"array is {raw.shape[0]}x{raw.shape[1]}", file=raw.path)
    rows, ncol = frame_grid(len(times), cols, raw.shape)
    fig_w, fig_h = frames_figsize(len(times), cols, raw.shape)
    fig = plt.figure(figsize=(fig_w, fig_h))
    fw, fh = frame_inches(raw.shape)
    sw, sh = _slot(raw.shape)
    left = (fig_w - ncol * sw - (ncol - 1) * GAP) / 2
    for k, t in enumerate(times):
        i, j = divmod(k, ncol)
        x = left + j * (sw + GAP) + (sw - fw) / 2
        top = fig_h - HEAD - i * (LABEL + sh + GAP) - LABEL
        ax = fig.add_axes([x / fig_w, (top - fh) / fig_h, fw / fig_w, fh / fig_h])
        _grey(ax, raw.frame_at(t))
        ax.set_aspect("auto")  # the axes already has the array's aspect
        if free is not None:
            draw_outline(ax, free)
        ax.set_title(time_label(t), fontsize=10)
    head, note = frames_heading(raw.shape, title)
    fig.suptitle(head, y=1 - 0.1 / fig_h, va="top")
    fig.text(0.5, 1 - 0.42 / fig_h, note, ha="center", va="top", fontsize=9)
    save(fig, out)


PATHS_FIGSIZE = (6.4, 6.8)


def plot_paths(intensity, target, paths, out, title=None):
    """Map with paths (start first, target last) drawn as arrows, labelled with step counts.

    ``paths`` is a list of (start, cells, steps) with cells [(r, c), ...] (may be empty when no
    path exists); the legend gives each start's step count.
    """
    fig, ax = plt.subplots(figsize=PATHS_FIGSIZE)
    ax.imshow(intensity, cmap="gray", vmin=0.0, vmax=1.0, interpolation="nearest")
    colors = plt.cm.tab10(np.arange(max(len(paths), 1)) % 10)
    for (start, cells, steps), col in zip(paths, colors):
        label = f"R.pt. {start[0]},{start[1]}: " + (
            f"{steps} step{'' if steps == 1 else 's'}" if cells else "no path")
        if len(cells) > 1:
            p = np.asarray(cells, float)
            ax.plot(p[:, 1], p[:, 0], "-", color=col, lw=1.6, label=label)
            every = max(1, len(p) // 20)  # about 20 arrows per path
            k = np.arange(0, len(p) - 1, every)
            ax.quiver(p[k, 1], p[k, 0], p[k + 1, 1] - p[k, 1], p[k + 1, 0] - p[k, 0],
                      color=col, angles="xy", scale_units="xy", scale=1, width=0.006,
                      headwidth=4, headlength=4, zorder=3)
        else:
            ax.plot([], [], "-", color=col, label=label)
        ax.plot(start[1], start[0], "o", color=col, ms=7, mec="k", zorder=4)
        ax.annotate("R.pt.", (start[1], start[0]), textcoords="offset points", xytext=(5, 5),
                    color=col, fontsize=8, fontweight="bold")
    ax.plot(target[1], target[0], "*", color="gold", ms=15, mec="k", zorder=5)
    ax.annotate("T.pt.", (target[1], target[0]), textcoords="offset points", xytext=(6, -10),
                fontsize=9, fontweight="bold")
    h, w = np.shape(intensity)
    ax.set_xlabel("column")
    ax.set_ylabel("row")
    ax.set_title(title or f"Paths to the target {target[0]},{target[1]} ({h}x{w} map)")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=2, fontsize=8,
              frameon=False)
    fig.subplots_adjust(left=0.1, right=0.97, top=0.94, bottom=0.16)
    save(fig, out)


TRANSITIONS_FIGSIZE = (7.0, 4.2)


def plot_transitions(time, volts, cells, vw, out, title=None):
    """v(t) of successive cells along a front, V_W dashed, each t_p interval marked.

    ``time`` (P,) s; ``volts`` (P, K) V of the cells named by ``cells`` (K labels).
    """
    time, volts = np.asarray(time), np.asarray(volts)
    fig, ax = plt.subplots(figsize=TRANSITIONS_FIGSIZE)
    ax.plot(time * 1e9, volts, lw=1.4)
    ax.axhline(vw, color="k", ls="--", lw=0.9)
    ax.annotate(f"V_W = {vw:g} V", (time[0] * 1e9, vw), textcoords="offset points",
                xytext=(2, 4), fontsize=9)
    cross = crossings(time, volts, vw)
    ok = np.isfinite(cross)
    ax.plot(cross[ok] * 1e9, np.full(ok.sum(), vw), "ko", ms=4)
    y = vw - 0.12
    for a, b in zip(cross[:-1], cross[1:]):
        if np.isfinite(a) and np.isfinite(b):
            ax.annotate("", (b * 1e9, y), (a * 1e9, y),
                        arrowprops={"arrowstyle": "<->", "lw": 0.8})
    dt = np.diff(cross[ok])
    if len(dt):
        ax.text(0.98, 0.06, f"t_p = {np.mean(dt) * 1e9:.2f} ns (mean of {len(dt)} intervals)",
                transform=ax.transAxes, ha="right", fontsize=10)
    ax.legend(list(cells), fontsize=8, loc="upper left", ncol=2)
    ax.set_xlabel("time (ns)")
    ax.set_ylabel("cell voltage (V)")
    ax.set_ylim(0.8, 1.9)
    ax.grid(alpha=0.3)
    ax.set_title(title or "Successive transitions along a straight front")
    fig.tight_layout()
    save(fig, out)


def crossings(time, volts, level):
    """First upward crossing time of ``level`` per column of ``volts`` (nan: none), linear."""
    time, volts = np.asarray(time), np.asarray(volts)
    above = volts >= level
    k = np.argmax(above, axis=0)
    hit = above[k, np.arange(volts.shape[1])] & (k > 0)
    out = np.full(volts.shape[1], np.nan)
    j = np.flatnonzero(hit)
    k = k[j]
    v0, v1 = volts[k - 1, j], volts[k, j]
    out[j] = time[k - 1] + (level - v0) / (v1 - v0) * (time[k] - time[k - 1])
    return out


CELL_FIGSIZE = (6.4, 4.4)


def plot_cell(params, ibs, out, title=None):
    """J(v) with horizontal I_B lines; stable states filled, unstable middle states open."""
    v = np.linspace(0.0, 2.0, 801)
    fig, ax = plt.subplots(figsize=CELL_FIGSIZE)
    ax.plot(v, params.J(v) * 1e6, "k-", lw=1.6, label="J(v)")
    for k, ib in enumerate(ibs):
        eq = params.equilibria(ib)
        ax.axhline(ib * 1e6, color="tab:blue", lw=0.6, alpha=0.7)
        ax.annotate(f"{ib * 1e6:g} uA", (0.0, ib * 1e6), textcoords="offset points",
                    xytext=(3, 1), fontsize=7, color="tab:blue")
        if len(eq) == 3:
            ax.plot([eq[0], eq[2]], [ib * 1e6] * 2, "o", color="tab:blue", ms=4,
                    label="stable states" if k == 0 else None)
            ax.plot([eq[1]], [ib * 1e6], "o", mfc="white", color="tab:blue", ms=4,
                    label="unstable state" if k == 0 else None)
    vp, jp = params.peak
    ax.annotate(f"J_P = {jp * 1e6:.2f} uA", (vp, jp * 1e6), textcoords="offset points",
                xytext=(6, 4), fontsize=9)
    if params.ib in ibs and len(params.equilibria(params.ib)) == 3:
        vl, _, vh = params.equilibria(params.ib)
        for x, name, dx, dy in ((vl, "V_L", -90, 28), (vh, "V_H", -100, -45)):
            ax.annotate(f"{name} = {x:.2f} V", (x, params.ib * 1e6), textcoords="offset points",
                        xytext=(dx, dy), fontsize=8, arrowprops={"arrowstyle": "-", "lw": 0.5})
    ax.set_xlim(0, 2.0)
    ax.set_ylim(0, max(30.0, jp * 1e6 + 4))
    ax.set_xlabel("cell voltage v (V)")
    ax.set_ylabel("current (uA)")
    ax.grid(alpha=0.3)
    ax.legend(loc="center right", fontsize=8)
    ax.set_title(title or "Cell I-V law J(v) and the bias lines I_B")
    fig.tight_layout()
    save(fig, out)


SPEED_FIGSIZE = (8.0, 3.8)


def plot_speed(points, out, table=None, title=None):
    """t_p and c_p = 1/t_p against I_B: measured ``points`` [{ib, tp}] and Table 1's.

    ``table`` is (ib array, tp array) of the paper's values (omitted when None).
    """
    ib = np.array([p["ib"] for p in points])
    tp = np.array([p["tp"] for p in points])
    fig, (a1, a2) = plt.subplots(1, 2, figsize=SPEED_FIGSIZE)
    for ax, f, unit in ((a1, lambda t: t * 1e9, "t_p (ns)"), (a2, lambda t: 1e-6 / t,
                                                              "c_p (cells/us)")):
        ax.plot(ib * 1e6, f(tp), "o-", mfc="none", ms=7, label="cnnpath (circuit engine)")
        if table is not None:
            ax.plot(np.asarray(table[0]) * 1e6, f(np.asarray(table[1])), "kx", ms=8,
                    label="paper, Table 1")
        ax.set_xlabel("bias current I_B (uA)")
        ax.set_ylabel(unit)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    a1.set_title("transition time")
    a2.set_title("propagation speed")
    fig.suptitle(title or "Trigger-wave speed against the bias current")
    fig.tight_layout()
    save(fig, out)
