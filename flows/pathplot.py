"""The path figure (paper, Fig. 7/8 style): the map, the start (R.pt.), the target (T.pt.)
and one arrow per solution step."""

import io
import os

import numpy as np


def path_png(mapdata, path, target, title="", cost=None):
    """PNG bytes of ``path_figure(mapdata, path, target, title, cost)``."""
    buf = io.BytesIO()
    path_figure(mapdata, path, target, title, cost).savefig(buf, format="png")
    return buf.getvalue()


def _label(ax, text, rc, shape, color, below=False):
    """``text`` beside cell ``rc``, on the side that keeps it inside the axes."""
    (r, c), (h, w) = rc, shape
    right = c < w / 2
    down = below if 1 <= r < h - 2 else r < 1
    ax.annotate(text, (c, r), xytext=(5 if right else -5, -5 if down else 5),
                textcoords="offset points", ha="left" if right else "right",
                va="top" if down else "bottom", color=color, fontsize=9, weight="bold",
                annotation_clip=True)


def path_figure(mapdata, path, target, title="", cost=None):
    """A matplotlib Figure of ``mapdata`` with ``path`` ([(r, c), ...], start first) drawn as
    arrows, the start marked R.pt. and ``target`` T.pt. (labels kept inside the frame); the
    title names the map's source. With ``cost`` (an array of the map's shape in [0, 1]) the
    free cells are coloured by it, with a colour bar, obstacles black."""
    from matplotlib.figure import Figure

    h, w = mapdata.shape
    fig = Figure(figsize=(6.0 + (1.0 if cost is not None else 0.0), 6.0 * h / w + 0.5),
                 dpi=110)
    draw_path(fig.add_subplot(), mapdata, path, target, title, cost)
    fig.tight_layout()
    return fig


def draw_path(ax, mapdata, path, target, title="", cost=None):
    """Draw ``path_figure``'s picture on the matplotlib Axes ``ax``."""
    h, w = mapdata.shape
    if cost is None:
        ax.imshow(mapdata.intensity, cmap="gray", vmin=0.0, vmax=1.0, interpolation="nearest")
    else:
        c = np.ma.masked_array(np.asarray(cost, dtype=float), mask=~mapdata.free)
        ax.set_facecolor("black")
        im = ax.imshow(c, cmap="YlOrBr", vmin=0.0, vmax=1.0, interpolation="nearest")
        ax.figure.colorbar(im, ax=ax, fraction=0.046, pad=0.03,
                           label="cost (0 free .. 1 costliest)")
    p = np.asarray(path, dtype=float).reshape(-1, 2)
    if len(p) > 1:
        d = np.diff(p, axis=0)
        ax.quiver(p[:-1, 1], p[:-1, 0], d[:, 1], d[:, 0], angles="xy", scale_units="xy",
                  scale=1.0, color="tab:red" if cost is None else "tab:blue", width=0.004,
                  headwidth=4, headlength=4)
    ax.plot(p[0, 1], p[0, 0], "o", color="tab:blue", ms=7)
    _label(ax, "R.pt.", (p[0, 0], p[0, 1]), (h, w), "tab:blue")
    ax.plot(target[1], target[0], "*", color="tab:green", ms=12)
    _label(ax, "T.pt.", tuple(target), (h, w), "tab:green", below=True)
    ax.set_xlim(-0.5, w - 0.5)
    ax.set_ylim(h - 0.5, -0.5)
    ax.set_xlabel("column")
    ax.set_ylabel("row")
    name = os.path.basename(getattr(mapdata, "source", "") or "") or "<array>"
    head = title or f"{len(p) - 1} steps"
    ax.set_title(f"{name} ({h}x{w}): {head}", fontsize=10)
