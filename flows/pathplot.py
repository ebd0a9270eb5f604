"""The path figure (paper, Fig. 7/8 style): the map, the start (R.pt.), the target (T.pt.)
and one arrow per solution step."""

import io

import numpy as np


def path_png(mapdata, path, target, title=""):
    """PNG bytes of ``path_figure(mapdata, path, target, title)``."""
    buf = io.BytesIO()
    path_figure(mapdata, path, target, title).savefig(buf, format="png")
    return buf.getvalue()


def path_figure(mapdata, path, target, title=""):
    """A matplotlib Figure of ``mapdata`` with ``path`` ([(r, c), ...], start first) drawn as
    arrows, the start marked R.pt. and ``target`` T.pt."""
    from matplotlib.figure import Figure

    h, w = mapdata.shape
    fig = Figure(figsize=(6.0, 6.0 * h / w + 0.4), dpi=110)
    draw_path(fig.add_subplot(), mapdata, path, target, title)
    fig.tight_layout()
    return fig


def draw_path(ax, mapdata, path, target, title=""):
    """Draw ``path_figure``'s picture on the matplotlib Axes ``ax``."""
    h, w = mapdata.shape
    ax.imshow(mapdata.intensity, cmap="gray", vmin=0.0, vmax=1.0, interpolation="nearest")
    p = np.asarray(path, dtype=float).reshape(-1, 2)
    if len(p) > 1:
        d = np.diff(p, axis=0)
        ax.quiver(p[:-1, 1], p[:-1, 0], d[:, 1], d[:, 0], angles="xy", scale_units="xy",
                  scale=1.0, color="tab:red", width=0.004, headwidth=4, headlength=4)
    ax.plot(p[0, 1], p[0, 0], "o", color="tab:blue", ms=7)
    ax.annotate("R.pt.", (p[0, 1], p[0, 0]), xytext=(4, 4), textcoords="offset points",
                color="tab:blue", fontsize=9, weight="bold")
    ax.plot(target[1], target[0], "*", color="tab:green", ms=12)
    ax.annotate("T.pt.", (target[1], target[0]), xytext=(4, -10), textcoords="offset points",
                color="tab:green", fontsize=9, weight="bold")
    ax.set_xlim(-0.5, w - 0.5)
    ax.set_ylim(h - 0.5, -0.5)
    ax.set_xlabel("column")
    ax.set_ylabel("row")
    ax.set_title(title or f"{len(p) - 1} steps", fontsize=10)
