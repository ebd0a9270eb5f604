"""Picture commands write valid, non-blank images of the expected size (small, fast inputs)."""

import json

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image, ImageSequence

from cnnpath.flows import animate, plots
from cnnpath.flows.cli import main
from cnnpath.mna import RawWriter

H, W = 5, 7  # a small array with an obstacle column


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A synthetic rawfile of a front moving right across a HxW array, and its map."""
    d = tmp_path_factory.mktemp("plots")
    free = np.ones((H, W), bool)
    free[1:4, 4] = False
    np.save(d / "map.npy", free)
    t = np.linspace(0.0, 100e-9, 41)
    col = np.arange(W)
    # cell (r, c) switches from 0.97 V to 1.75 V around t = 10 ns * (c + 1)
    v = 0.97 + 0.78 / (1 + np.exp(-(t[:, None] - 10e-9 * (col[None] + 1)) / 1e-9))
    grid = np.repeat(v[:, None, :], H, axis=1)  # (P, H, W)
    names = ["time"] + [f"v(n{r}_{c})" for r in range(H) for c in range(W)] + ["i(vx)"]
    types = ["time"] + ["voltage"] * (H * W) + ["current"]
    rows = np.column_stack([t, grid.reshape(len(t), -1), np.zeros(len(t))])
    for name, ascii_ in (("run.raw", False), ("run_ascii.raw", True)):
        w = RawWriter(d / name, "synthetic", names, types, ascii=ascii_)
        w.add_block(rows)
        w.close()
    return d, free, t, grid


def run(args):
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 0, r.output
    return r


def check_png(path, size):
    im = Image.open(path)
    assert im.format == "PNG"
    assert im.size == size
    a = np.asarray(im.convert("L"), float)
    assert a.std() > 5  # not blank
    return a


def px(figsize):
    return tuple(int(round(x * plots.DPI)) for x in figsize)


def test_gridraw_frames_match_written_values(files):
    d, _, t, grid = files
    for name in ("run.raw", "run_ascii.raw"):
        raw = plots.GridRaw(d / name)
        assert raw.shape == (H, W)
        np.testing.assert_allclose(raw.frame(7), grid[7])
        mid = 0.5 * (t[3] + t[4])
        np.testing.assert_allclose(raw.frame_at(mid), 0.5 * (grid[3] + grid[4]))
    assert isinstance(plots.GridRaw(d / "run.raw").data, np.memmap)


def test_plot_frames(files, tmp_path):
    d, *_ = files
    out = tmp_path / "frames.png"
    run(["plot", "frames", str(d / "run.raw"), "--map", str(d / "map.npy"),
         "--times", "10n,30n,50n,70n,90n", "-o", str(out)])
    check_png(out, px(plots.frames_figsize(5, shape=(H, W))))
    out2 = tmp_path / "every.png"
    run(["plot", "frames", str(d / "run.raw"), "--every", "25n", "-o", str(out2)])
    check_png(out2, px(plots.frames_figsize(4, shape=(H, W))))


def front_raw(path, shape, tstop=100e-9):
    """A rawfile of a front crossing an (h, w) array left to right between 10 and 70 ns."""
    h, w = shape
    t = np.linspace(0.0, tstop, 81)
    at = 10e-9 + 60e-9 * np.arange(w) / max(w - 1, 1)
    v = 0.97 + 0.78 / (1 + np.exp(-(t[:, None] - at[None]) / 1e-9))
    names = ["time"] + [f"v(n{r}_{c})" for r in range(h) for c in range(w)]
    rows = np.column_stack([t, np.repeat(v[:, None, :], h, axis=1).reshape(len(t), -1)])
    wr = RawWriter(path, "front", names, ["time"] + ["voltage"] * (h * w))
    wr.add_block(rows)
    wr.close()
    return path


@pytest.mark.parametrize("shape, fill", [((5, 7), 0.5), ((3, 40), 0.25), ((40, 3), 0.25),
                                         ((1, 90), 0.0)])  # 1 x 90: the time stamps fill it
def test_frames_fill_the_figure_whatever_the_shape(tmp_path, shape, fill):
    raw = front_raw(tmp_path / "f.raw", shape)
    out = tmp_path / "f.png"
    run(["plot", "frames", str(raw), "-o", str(out)])
    a = check_png(out, px(plots.frames_figsize(8, shape=shape)))
    rgb = np.asarray(Image.open(out).convert("RGB")).astype(int)
    grey = (np.ptp(rgb, axis=2) <= 2) & (a > 120) & (a < 250)  # the frames' pixels
    fw, fh = plots.frame_inches(shape)
    assert fh / fw == pytest.approx(shape[0] / shape[1])  # square cells
    edges = 8 * 2 * (fw + fh) * plots.DPI  # a pixel's rounding along every frame's border
    assert grey.sum() == pytest.approx(8 * fw * fh * plots.DPI ** 2, abs=edges)
    assert grey.mean() > fill  # frames, not blank paper (was 0.05 on a 3x40 map)


def test_title_keeps_the_grey_scale_note(files):
    d, *_ = files
    texts = []

    raw = plots.GridRaw(d / "run.raw")
    for title in ("My run", None):
        fig = plots.frames_figure(raw, [10e-9], title=title)
        texts.append([fig._suptitle.get_text()] + [t.get_text() for t in fig.texts])
    note = f"black 0 V, white {plots.V_MAX:g} V"
    assert texts[0][0] == "My run" and any(note in t for t in texts[0][1:])
    assert texts[1][0] == f"Cell voltages, {H}x{W} array" and any(note in t for t in texts[1])


def test_default_frames_span_the_wave_not_the_settled_array(tmp_path, monkeypatch):
    from cnnpath.devices.cell import load_params
    from cnnpath.flows import cmd_plot

    vw = load_params(None).vw
    raw_path = front_raw(tmp_path / "f.raw", (4, 9), tstop=400e-9)  # settled after 71 ns
    seen = {}
    monkeypatch.setattr(plots, "plot_frames", lambda raw, ts, out, **kw: seen.update(ts=ts))
    r = run(["plot", "frames", str(raw_path), "-o", str(tmp_path / "f.png")])
    assert "wrote" in r.output and "8 frames of the 4x9 array" in r.output
    ts = seen["ts"]
    raw = plots.GridRaw(raw_path)
    first, last = cmd_plot.active_interval(raw, vw)
    assert 5e-9 < first < 11e-9 and 65e-9 < last < 71e-9  # the first and last columns
    assert len(ts) == 8 and ts[0] == first and ts[-1] == last
    settled = [t for t in ts if raw.frame_at(t).min() >= vw]
    assert len(settled) <= 1  # the old default (0 .. tstop) showed 6 of 8 settled
    # a run where no cell crosses: the run's span
    flat = tmp_path / "flat.raw"
    w = RawWriter(flat, "flat", ["time", "v(n0_0)"], ["time", "voltage"])
    w.add_block(np.array([[0.0, 0.97], [1e-9, 0.97], [2e-9, 0.97]]))
    w.close()
    assert cmd_plot.active_interval(plots.GridRaw(flat), vw) is None
    assert cmd_plot.frame_times(2e-9, active=None, n=2) == [1e-9, 2e-9]


def test_one_frame_is_singular(files, tmp_path):
    d, *_ = files
    r = run(["plot", "frames", str(d / "run.raw"), "--times", "0", "-o", str(tmp_path / "o.png")])
    assert f"1 frame of the {H}x{W} array" in r.output


def test_frames_outline_and_grey_levels(files, tmp_path):
    """The first frame is uniformly at V_L except the red obstacle outline."""
    d, free, *_ = files
    out = tmp_path / "one.png"
    run(["plot", "frames", str(d / "run.raw"), "--map", str(d / "map.npy"), "--times", "0",
         "-o", str(out)])
    rgb = np.asarray(Image.open(out).convert("RGB")).astype(int)
    red = (rgb[..., 0] > 150) & (rgb[..., 1] < 100) & (rgb[..., 2] < 100)
    assert red.sum() > 20
    grey = round(0.97 / plots.V_MAX * 255)
    assert (np.abs(rgb - grey).max(axis=2) <= 2).sum() > 1000


def test_frames_rejects_bad_input(files, tmp_path):
    d, *_ = files
    r = CliRunner().invoke(main, ["plot", "frames", str(d / "run.raw"), "--times", "1",
                                  "-o", str(tmp_path / "x.png")])
    assert r.exit_code == 2 and "frame times" in r.output
    (tmp_path / "bad.raw").write_text("hello\n")
    r = CliRunner().invoke(main, ["plot", "frames", str(tmp_path / "bad.raw"),
                                  "-o", str(tmp_path / "x.png")])
    assert r.exit_code == 2 and "rawfile" in r.output
    assert not (tmp_path / "x.png").exists()


def test_animate_wave_from_rawfile(files, tmp_path):
    d, free, t, grid = files
    out = tmp_path / "wave.gif"
    r = run(["animate", "wave", str(d / "run.raw"), "--map", str(d / "map.npy"), "--every",
             "10n", "-o", str(out)])
    im = Image.open(out)
    assert im.format == "GIF" and im.is_animated
    frames = [f.convert("L") for f in ImageSequence.Iterator(im)]
    # 0 .. 100 ns every 10 ns: the front has filled the array by 80 ns, so the two frames
    # after it (the same picture) are left out, and the output says so
    assert len(frames) == 9
    assert "9 frames; 2 unchanged frames after t = 80 ns left out" in r.output
    assert im.size == animate.gif_size((H, W))
    means = [np.asarray(f, float).mean() for f in frames]
    assert means[-1] > means[0] + 20  # the array turns white as the front passes
    assert f"reached {free.sum()} of {free.sum()} free cells" in r.output
    # last crossing (column W-1 at 70 ns) from the streamed crossing detector
    cross = animate.raw_crossings(plots.GridRaw(d / "run.raw"), 1.2, block=7)
    np.testing.assert_allclose(cross[:, -1], 70e-9 + 1e-9 * np.log(0.23 / 0.55), atol=1e-9)


def test_animate_wave_from_map_streams_engine(tmp_path):
    free = np.ones((4, 6), bool)
    np.save(tmp_path / "m.npy", free)
    out = tmp_path / "m.gif"
    r = run(["animate", "wave", str(tmp_path / "m.npy"), "--target", "0,0", "--every", "20n",
             "-o", str(out)])
    im = Image.open(out)
    assert im.size == animate.gif_size((4, 6)) and im.n_frames >= 4
    assert "reached 24 of 24 free cells" in r.output


def test_plot_cell(tmp_path):
    out = tmp_path / "cell.png"
    run(["plot", "cell", "-o", str(out)])
    check_png(out, px(plots.CELL_FIGSIZE))


def test_plot_speed_from_json(tmp_path):
    doc = {"VL": 0.97, "VH": 1.75,
           "points": [{"ib": ib * 1e-6, "tp": tp * 1e-9, "cp": 1e9 / tp}
                      for ib, tp in ((19, 27.0), (21, 16.9), (23, 10.2))]}
    (tmp_path / "s.json").write_text(json.dumps(doc))
    out = tmp_path / "speed.png"
    run(["plot", "speed", "--json", str(tmp_path / "s.json"), "-o", str(out)])
    check_png(out, px(plots.SPEED_FIGSIZE))
    (tmp_path / "bad.json").write_text("{}")
    r = CliRunner().invoke(main, ["plot", "speed", "--json", str(tmp_path / "bad.json"),
                                  "-o", str(out)])
    assert r.exit_code == 2 and "points" in r.output


@pytest.mark.slow
def test_plot_transitions(tmp_path):
    out = tmp_path / "tr.png"
    run(["plot", "transitions", "--cells", "3", "-o", str(out)])
    check_png(out, px(plots.TRANSITIONS_FIGSIZE))


def test_plot_paths_drawing(tmp_path):
    free = np.ones((6, 8), bool)
    free[1:5, 3] = False
    out = tmp_path / "paths.png"
    path = [(4, 1), (5, 1), (5, 2), (5, 3), (5, 4), (4, 4), (3, 4)]
    plots.plot_paths(free.astype(float), (3, 4), [((4, 1), path, len(path) - 1),
                                                 ((0, 0), [], 0)], out)
    check_png(out, px(plots.PATHS_FIGSIZE))


def test_obstacle_segments_count():
    free = np.ones((3, 3), bool)
    free[1, 1] = False
    seg = plots.obstacle_segments(free)
    # 4 sides of the blocked cell + the 12 outer edges of the array
    assert seg.shape == (16, 2, 2)


def test_plot_paths_command(tmp_path):
    free = np.ones((5, 6), bool)
    free[0:4, 2] = False
    np.save(tmp_path / "m.npy", free)
    out = tmp_path / "paths.png"
    r = run(["plot", "paths", str(tmp_path / "m.npy"), "--target", "0,4", "--start", "0,0",
             "--start", "4,5", "-o", str(out)])
    check_png(out, px(plots.PATHS_FIGSIZE))
    # around the wall: down column 0..1, along row 4, up to the target (BFS optimum)
    assert "start 0,0: 12 steps" in r.output and "start 4,5: 5 steps" in r.output


def test_animate_solve_shows_every_phase(tmp_path):
    free = np.ones((3, 5), bool)
    np.save(tmp_path / "m.npy", free)
    out = tmp_path / "s.gif"
    r = run(["animate", "solve", str(tmp_path / "m.npy"), "--start", "1,0", "--target", "1,3",
             "--every", "20n", "-o", str(out)])
    assert "3 steps, reached the target" in r.output
    im = Image.open(out)
    assert im.size == animate.gif_size((3, 5)) and im.n_frames > 10
    # the path cells turn green (the palette's "path" colour) as the robot moves
    last = np.asarray(ImageSequence.all_frames(im)[-1].convert("RGB"))
    green = np.all(last == animate.COLOURS["path"], axis=2)
    assert green.sum() == 2 * animate.image_geometry((3, 5))[1] ** 2


@pytest.mark.parametrize("start, target", [((5, 7), (0, 0)), ((0, 0), (5, 7)), ((0, 7), (5, 0)),
                                           ((5, 0), (0, 7))])
def test_path_picture_names_the_map_and_keeps_labels_inside(tmp_path, start, target):
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    import cnnpath

    np.save(tmp_path / "corners.npy", np.ones((6, 8), bool))
    res = cnnpath.solve(tmp_path / "corners.npy", start, target)
    fig = cnnpath.plot_path(res)
    FigureCanvasAgg(fig).draw()
    ax = fig.axes[0]
    assert ax.get_title().startswith("corners.npy (6x8): ")
    box = ax.get_window_extent()
    labels = [t for t in ax.texts if t.get_text() in ("R.pt.", "T.pt.")]
    assert len(labels) == 2
    for t in labels:
        e = t.get_window_extent()
        assert box.x0 <= e.x0 and e.x1 <= box.x1 and box.y0 <= e.y0 and e.y1 <= box.y1, \
            t.get_text()


def test_cost_picture_shows_the_cost_map(tmp_path):
    cost = np.zeros((6, 8))
    cost[:, 4:] = 1.0  # the right half costliest
    np.save(tmp_path / "cost.npy", cost)
    np.save(tmp_path / "m.npy", np.ones((6, 8), bool))
    out, plain = tmp_path / "c.png", tmp_path / "p.png"
    for png, extra in ((out, ["--cost", str(tmp_path / "cost.npy")]), (plain, [])):
        r = CliRunner().invoke(main, ["solve", str(tmp_path / "m.npy"), "--start", "5,0",
                                      "--target", "0,7", "--png", str(png), "-q", *extra])
        assert r.exit_code == 0, r.output
    rgb = np.asarray(Image.open(out).convert("RGB")).astype(int)
    grey = np.asarray(Image.open(plain).convert("RGB")).astype(int)
    # the cost colours (YlOrBr: pale yellow at 0, dark brown at 1) where the plain map is white
    def brown(a):
        return ((a[..., 0] - a[..., 2] > 100) & (a[..., 0] < 180)).sum()

    def pale(a):
        return ((a[..., 0] > 240) & (a[..., 2] < 230)).sum()

    assert brown(rgb) > 1000 and pale(rgb) > 10000  # the two halves of the cost map
    assert brown(grey) < 50 and pale(grey) < 1000  # (the red arrows' antialiased edges)
