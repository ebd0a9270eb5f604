"""Static figures of the paper from cnnpath's own runs (matplotlib, outside pyplot).

* ``frames_figure`` (Figs. 5, 6), ``paths_figure`` (Figs. 7, 8), ``transitions_figure``
  (Fig. 9), ``cell_figure`` (Figs. 1, 4), ``speed_figure`` (Table 1), ``crossings_figure``
  return a matplotlib ``Figure``; ``plot_frames``, ``plot_paths``, ... write the same figure
  to a file (atomically). Rawfiles are read as cell grids by ``grid.GridRaw``.

Figures are made without pyplot (no backend is selected, no figure is kept alive) under
``STYLE`` (the caller's rcParams are left alone). Every figure has a fixed size in pixels
(``figsize * DPI``, no tight bounding box), so callers and tests know the image size.
"""

import functools
from pathlib import Path

import numpy as np

from cnnpath.netlist.errors import CnnpathError
from cnnpath.netlist.fileio import atomic_output

from .grid import GridRaw, crossings  # noqa: F401 (GridRaw: the commands' rawfile reader)

DPI = 100
V_MAX = 1.8  # V, white in the grey images (0 V is black), as in the paper
FRAME_INCH = 2.6  # inches, the longer side of a frame in a frame grid
STRETCH = 2.0  # a very wide or tall frame's longer side grows up to this many FRAME_INCH
MIN_SLOT = 1.0  # inches, narrowest slot of a frame (its time stamp fits)
MIN_WIDTH = 3.4  # inches, narrowest frame figure (its heading fits)
LABEL, GAP, MARGIN, HEAD = 0.3, 0.12, 0.12, 0.72  # inches: time stamp, gaps, heading

STYLE = {"font.size": 10, "axes.titlesize": 11, "axes.labelsize": 10}
MAX_FRAMES = 48
DEFAULT_FRAMES = 8


def _mpl():
    """matplotlib with its ``figure`` and ``collections``, imported by the first figure (about
    0.4 s of CPU): the plot and animate commands' help and constants need none of it."""
    import matplotlib
    import matplotlib.collections
    import matplotlib.figure

    return matplotlib


def frame_times(tstop, times=None, every=None, n=DEFAULT_FRAMES, limit=MAX_FRAMES, active=None):
    """Frame times (s): the given ``times``, multiples of ``every`` up to ``tstop``, or ``n``
    evenly spaced times over ``active`` (first, last) or, without it, ending at ``tstop``.
    Raise CnnpathError past ``limit`` frames."""
    if times and every:
        raise CnnpathError("give --times or --every, not both")
    if times:
        out = list(times)
    elif every:
        if every <= 0:
            raise CnnpathError("--every must be positive")
        out = list(np.arange(1, int(np.floor(tstop / every * (1 + 1e-9))) + 1) * every)
        if not out:
            raise CnnpathError(f"--every {every:g} s is longer than the run ({tstop:g} s)")
    elif active is not None and active[1] > active[0]:
        out = list(np.linspace(active[0], active[1], n))
    else:
        out = list(np.linspace(0.0, tstop, n + 1)[1:])
    if len(out) > limit:
        raise CnnpathError(f"{len(out)} frames requested; at most {limit} (use a larger --every)")
    if any(t < 0 or t > tstop * (1 + 1e-9) for t in out):
        raise CnnpathError(f"frame times must lie in [0, {tstop:g}] s (the run's span)")
    return out


# ----------------------------------------------------------------------------- rawfiles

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
    ax.add_collection(_mpl().collections.LineCollection(obstacle_segments(free), colors=color,
                                                        linewidths=lw))


def save(fig, path):
    """Write the figure to ``path`` atomically (format from the suffix)."""
    fmt = Path(path).suffix.lstrip(".").lower() or "png"
    try:
        with atomic_output(path, "wb") as f:
            fig.savefig(f, format=fmt, dpi=DPI)
    except (OSError, ValueError) as e:
        raise CnnpathError(f"cannot write figure: {e}", file=str(path)) from None


def styled(fn):
    """Run a figure function under ``STYLE`` (the user's rcParams are left alone)."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with _mpl().rc_context(STYLE):
            return fn(*args, **kwargs)

    return wrapper


def subplots(figsize, rows=1, cols=1, **kw):
    """A (Figure, axes) pair outside pyplot: nothing is registered, shown or kept alive."""
    fig = _mpl().figure.Figure(figsize=figsize, dpi=DPI)
    return fig, fig.subplots(rows, cols, **kw)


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


@styled
def frames_figure(raw, times, free=None, cols=None, title=None):
    """A grid of grey frames (0 V black .. 1.8 V white) at ``times`` with time stamps.

    ``raw`` is a ``grid.CellGrid`` (a rawfile's or a simulation's); ``free`` (the map's free
    mask) adds the obstacle outline. Each frame keeps the array's aspect (square cells) and
    the grid is packed around them.
    """
    times = list(times)
    if not times:
        raise CnnpathError("no frame times given")
    if free is not None and np.shape(free) != raw.shape:
        raise CnnpathError(f"map is {np.shape(free)[0]}x{np.shape(free)[1]} but the rawfile's "
                           f"array is {raw.shape[0]}x{raw.shape[1]}", file=raw.path)
    rows, ncol = frame_grid(len(times), cols, raw.shape)
    fig_w, fig_h = frames_figsize(len(times), cols, raw.shape)
    fig = _mpl().figure.Figure(figsize=(fig_w, fig_h), dpi=DPI)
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
    return fig


PATHS_FIGSIZE = (6.4, 6.8)


@styled
def paths_figure(intensity, target, paths, title=None):
    """Map with paths (start first, target last) drawn as arrows, labelled with step counts.

    ``paths`` is a list of (start, cells, steps) with cells [(r, c), ...] (may be empty when no
    path exists); the legend gives each start's step count.
    """
    fig, ax = subplots(PATHS_FIGSIZE)
    ax.imshow(intensity, cmap="gray", vmin=0.0, vmax=1.0, interpolation="nearest")
    colors = _mpl().colormaps["tab10"](np.arange(max(len(paths), 1)) % 10)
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
    return fig


TRANSITIONS_FIGSIZE = (7.0, 4.2)


@styled
def transitions_figure(time, volts, cells, vw, title=None):
    """v(t) of successive cells along a front, V_W dashed, each t_p interval marked.

    ``time`` (P,) s; ``volts`` (P, K) V of the cells named by ``cells`` (K labels).
    """
    time, volts = np.asarray(time), np.asarray(volts)
    fig, ax = subplots(TRANSITIONS_FIGSIZE)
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
    return fig


CELL_FIGSIZE = (6.4, 4.4)


@styled
def cell_figure(params, ibs, title=None):
    """J(v) with horizontal I_B lines; stable states filled, unstable middle states open."""
    v = np.linspace(0.0, 2.0, 801)
    fig, ax = subplots(CELL_FIGSIZE)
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
    return fig


SPEED_FIGSIZE = (8.0, 3.8)


@styled
def speed_figure(points, table=None, title=None):
    """t_p and c_p = 1/t_p against I_B: measured ``points`` [{ib, tp}] and Table 1's.

    ``table`` is (ib array, tp array) of the paper's values (omitted when None).
    """
    ib = np.array([p["ib"] for p in points])
    tp = np.array([p["tp"] for p in points])
    fig, (a1, a2) = subplots(SPEED_FIGSIZE, 1, 2)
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
    return fig


CROSSINGS_FIGSIZE = (6.4, 5.6)


@styled
def crossings_figure(cross, free=None, title=None):
    """Crossing times (s, an (H, W) array) as a colour image in ns with a colour bar; nan
    cells (never crossed) are left white; ``free`` adds the obstacle outline."""
    cross = np.asarray(cross, dtype=float)
    fig, ax = subplots(CROSSINGS_FIGSIZE)
    cmap = _mpl().colormaps["viridis"].with_extremes(bad="white")
    im = ax.imshow(np.ma.masked_invalid(cross * 1e9), cmap=cmap, interpolation="nearest")
    if free is not None:
        draw_outline(ax, free)
    fig.colorbar(im, ax=ax, label="first crossing (ns)", shrink=0.85)
    h, w = cross.shape
    ok = np.isfinite(cross)
    ax.set_xlabel("column")
    ax.set_ylabel("row")
    ax.set_title(title or f"Wave arrival, {h}x{w} array ({int(ok.sum())} of {h * w} cells "
                          "crossed)")
    fig.tight_layout()
    return fig


# ----------------------------------------------------------------------------- files

def plot_frames(raw, times, out, **kw):
    """``frames_figure(raw, times, **kw)`` written to ``out``."""
    save(frames_figure(raw, times, **kw), out)


def plot_paths(intensity, target, paths, out, **kw):
    """``paths_figure(intensity, target, paths, **kw)`` written to ``out``."""
    save(paths_figure(intensity, target, paths, **kw), out)


def plot_transitions(time, volts, cells, vw, out, **kw):
    """``transitions_figure(time, volts, cells, vw, **kw)`` written to ``out``."""
    save(transitions_figure(time, volts, cells, vw, **kw), out)


def plot_cell(params, ibs, out, **kw):
    """``cell_figure(params, ibs, **kw)`` written to ``out``."""
    save(cell_figure(params, ibs, **kw), out)


def plot_speed(points, out, **kw):
    """``speed_figure(points, **kw)`` written to ``out``."""
    save(speed_figure(points, **kw), out)
