"""Animated GIFs of trigger waves: frames rendered one at a time, never the waveform history.

``GifFrames`` turns (rows, cols) voltage arrays into small palette images (0-1.8 V grey,
obstacle outline, time stamp, optional marked cells) and writes them as one GIF (Pillow).
``raw_wave`` streams frames from a memory-mapped rawfile (``plots.GridRaw``) or from a
crossings file (``CrossingGrid``: the cells switched by each frame's time); ``engine_wave``
runs the map's array circuit and renders frames from the engine's ``on_point`` callback,
keeping only the previous accepted point; ``solve_animation`` does the same across every
phase of a hardware-mode solve (arm, wave, winner, reset).
"""

import hashlib
import io

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from cnnpath.netlist.errors import CnnpathError
from cnnpath.netlist.fileio import write_bytes_atomic

from .plots import V_MAX, time_label

GREYS = 248  # palette entries 0..GREYS-1: grey levels; the rest are marker colours
COLOURS = {"outline": (220, 40, 40), "target": (255, 200, 0), "start": (40, 200, 255),
           "path": (60, 220, 60), "winner": (255, 0, 255), "bar": (0, 0, 0),
           "text": (255, 255, 255)}
INDEX = {name: GREYS + k for k, name in enumerate(COLOURS)}
SIDE = 320  # px: arrays are scaled up (integer factor) towards this size
MAX_SIDE = 480  # px: larger arrays are reduced (block mean) to fit
BAR = 16  # px, height of the time-stamp bar above the image
HOLD_MS = 1200  # the last frame stays this long
SLOW_PHASE = 4  # arming and reset are drawn this many times more sparsely than waves
FRAMES = 60  # default frame count of a wave animation


def _palette():
    grey = np.linspace(0, 255, GREYS).round().astype(int)
    pal = [int(g) for g in grey for _ in range(3)]
    for rgb in COLOURS.values():
        pal += list(rgb)
    return pal + [0] * (768 - len(pal))


def image_geometry(shape):
    """(reduce, scale) for an array of ``shape``: block size to average, then upscale factor."""
    side = max(shape)
    reduce = max(1, -(-side // MAX_SIDE))
    scale = max(1, SIDE // -(-side // reduce))
    return reduce, scale


def gif_size(shape):
    """(width, height) in pixels of every frame ``GifFrames`` makes for an array ``shape``."""
    reduce, scale = image_geometry(shape)
    h, w = (-(-n // reduce) * scale for n in shape)
    return w, h + BAR


class GifFrames:
    """Render voltage frames into palette images and write them as an animated GIF.

    ``free`` (bool array of the map) draws the obstacle outline; ``marks`` passed to ``add``
    colour single cells ({"target": [(r, c)], "start": [...], "path": [...]}).
    """

    def __init__(self, shape, free=None, frame_ms=80):
        self.shape = tuple(shape)
        self.reduce, self.scale = image_geometry(self.shape)
        self.frame_ms = int(frame_ms)
        self.frames = []
        self.palette = _palette()
        self.font = ImageFont.load_default(size=11)
        self.outline = None if free is None else self._outline(np.asarray(free, bool))
        self.times = []  # each frame's time (s)
        self._keys = []  # each frame's picture without its time label, digested
        self.still = 0  # frames left out by ``drop_still`` at the end

    def _fit(self, a):
        """Block-mean reduce then repeat-upscale a (rows, cols) array to the image grid."""
        r = self.reduce
        if r > 1:
            h, w = a.shape
            pad = np.pad(a.astype(float), ((0, -h % r), (0, -w % r)), mode="edge")
            a = pad.reshape(pad.shape[0] // r, r, pad.shape[1] // r, r).mean(axis=(1, 3))
        return np.repeat(np.repeat(a, self.scale, axis=0), self.scale, axis=1)

    def _outline(self, free):
        """Pixels on the blocked side of every free/blocked boundary (and the array edge)."""
        f = self._fit(free.astype(float)) >= 0.5
        p = np.pad(f, 1, constant_values=False)
        near_free = p[:-2, 1:-1] | p[2:, 1:-1] | p[1:-1, :-2] | p[1:-1, 2:]
        near_blocked = ~(p[:-2, 1:-1] & p[2:, 1:-1] & p[1:-1, :-2] & p[1:-1, 2:])
        return (~f & near_free) | (f & near_blocked & self._edge_mask(f.shape))

    @staticmethod
    def _edge_mask(shape):
        m = np.zeros(shape, bool)
        m[0, :] = m[-1, :] = m[:, 0] = m[:, -1] = True
        return m

    def add(self, t, volts, marks=None, note=""):
        """Append one frame: ``volts`` (rows, cols) in V at time ``t`` (s)."""
        v = np.nan_to_num(np.asarray(volts, float), nan=0.0)
        if v.shape != self.shape:
            raise CnnpathError(f"frame is {v.shape}, expected {self.shape}")
        idx = np.clip(v / V_MAX * (GREYS - 1), 0, GREYS - 1).round().astype(np.uint8)
        pix = self._fit(idx).astype(np.uint8)
        if self.outline is not None:
            pix[self.outline] = INDEX["outline"]
        for name, cells in (marks or {}).items():
            for r, c in cells:
                rr, cc = r // self.reduce * self.scale, c // self.reduce * self.scale
                pix[rr:rr + self.scale, cc:cc + self.scale] = INDEX[name]
        self.times.append(float(t))
        self._keys.append(hashlib.blake2b(pix.tobytes() + note.encode(), digest_size=16).digest())
        img = Image.new("P", (pix.shape[1], pix.shape[0] + BAR), INDEX["bar"])
        img.putpalette(self.palette)
        img.paste(Image.fromarray(pix, mode="P"), (0, BAR))
        ImageDraw.Draw(img).text((3, 2), (time_label(t) + "  " + note).strip(),
                                 fill=INDEX["text"], font=self.font)
        self.frames.append(img)

    def drop_still(self):
        """Leave out the frames at the end that repeat the picture before them (a settled
        wave), keeping its first; return how many were left out (also ``still``)."""
        n = 0
        while len(self._keys) > 1 and self._keys[-1] == self._keys[-2]:
            for seq in (self.frames, self.times, self._keys):
                seq.pop()
            n += 1
        self.still += n
        return n

    def still_note(self):
        """``"; N unchanged frames after t = T left out"`` when ``drop_still`` dropped any."""
        if not self.still:
            return ""
        return (f"; {self.still} unchanged frame{'s' if self.still != 1 else ''} after "
                f"{time_label(self.times[-1])} left out")

    def gif(self):
        """All frames as the bytes of a looping GIF (the last frame held ``HOLD_MS``)."""
        if not self.frames:
            raise CnnpathError("no frames to write")
        buf = io.BytesIO()
        durations = [self.frame_ms] * (len(self.frames) - 1) + [max(self.frame_ms, HOLD_MS)]
        self.frames[0].save(buf, format="GIF", save_all=True, append_images=self.frames[1:],
                            duration=durations, loop=0, optimize=False, disposal=1)
        return buf.getvalue()

    def write(self, path):
        """Write all frames as a looping GIF to ``path`` (atomically); return its bytes."""
        if not self.frames:
            raise CnnpathError("no frames to write", file=str(path))
        data = self.gif()
        try:
            write_bytes_atomic(path, data)
        except OSError as e:
            raise CnnpathError(f"cannot write animation: {e.strerror or e}",
                               file=str(path)) from None
        return data


def raw_wave(raw, times, gif, progress=None):
    """Add a frame of ``raw`` (a grid.CellGrid) at each of ``times`` to ``gif``."""
    for k, t in enumerate(times):
        gif.add(t, raw.frame_at(t))
        if progress is not None:
            progress(k + 1)


def grid_gif(raw, free=None, every=None, frame_ms=80, progress=None):
    """``GifFrames`` of a run's cell grid (a grid.CellGrid) from t = 0, one frame every
    ``every`` s (default: the run in ``FRAMES`` frames), ending once the picture stops
    changing (``GifFrames.drop_still``); ``free`` draws the outline.
    ``progress(done, total)`` after each frame."""
    if every is not None and not every > 0:
        raise CnnpathError("the time between frames must be positive")
    if free is not None and np.shape(free) != raw.shape:
        raise CnnpathError(f"map is {np.shape(free)[0]}x{np.shape(free)[1]}, the run's array "
                           f"{raw.shape[0]}x{raw.shape[1]}", file=raw.path)
    step = every or raw.tstop / FRAMES
    times = np.arange(0.0, raw.tstop + step * 1e-6, step)
    gif = GifFrames(raw.shape, free, frame_ms)
    raw_wave(raw, times, gif, None if progress is None else
             (lambda k: progress(k, len(times))))
    gif.drop_still()
    return gif


class CrossingGrid:
    """A crossings array (``cnnpath simulate --crossings``) read as a ``grid.CellGrid``: the
    frame at time t shows the cells switched by then (crossed at or before t) white, the
    others black; the span ends at the last crossing."""

    def __init__(self, cross, path="<crossings>"):
        self.cross = np.asarray(cross, dtype=float)
        self.shape = self.cross.shape
        self.path = str(path)
        done = self.cross[np.isfinite(self.cross)]
        if not done.size or done.max() <= 0.0:
            raise CnnpathError("no cell crosses after t = 0: nothing to animate", file=self.path)
        self.tstop = float(done.max())

    def frame_at(self, t):
        """Switched cells at time ``t`` as V_MAX, the others 0 (a (rows, cols) array)."""
        return np.where(self.cross <= t, V_MAX, 0.0)


class FrameSampler:
    """An ``on_point`` callback: renders a frame at every multiple of ``every`` (interpolated
    linearly between the two accepted points around it), holding only the last point."""

    def __init__(self, gif, cells, every, t0=0.0, marks=None, note=""):
        self.gif, self.cells, self.every = gif, cells, float(every)
        self.next = t0 + self.every
        self.last = None
        self.marks, self.note = marks, note

    def __call__(self, t, x):
        v = x[self.cells]
        if self.last is None:
            self.gif.add(t, v, self.marks, self.note)
        else:
            t0, v0 = self.last
            while self.next <= t:
                w = (self.next - t0) / (t - t0) if t > t0 else 1.0
                self.gif.add(self.next, (1 - w) * v0 + w * v, self.marks, self.note)
                self.next += self.every
        self.last = (t, v)

    def finish(self):
        """Add the last accepted point as a closing frame (if not just drawn)."""
        if self.last is not None and self.next - self.every < self.last[0]:
            self.gif.add(self.last[0], self.last[1], self.marks, self.note)


def cell_indices(sim, shape):
    """(rows, cols) array of the engine's node index of each cell ``n<r>_<c>``."""
    h, w = shape
    return np.array([[sim.node_index(f"n{r}_{c}") for c in range(w)] for r in range(h)])


def engine_wave(mapdata, target, gif, every, params=None, ib=None, tstop=None,
                progress=None):
    """Simulate one wave from ``target`` on ``mapdata``'s array and add frames to ``gif``.

    The run stops once every cell reachable from the target is above V_W (or at TSTOP).
    Returns (crossings (rows, cols) of V_W in s, nan where never, stopped_at or None).
    """
    from cnnpath.mna import Simulator
    from cnnpath.netlist.compile_map import compile_map
    from cnnpath.netlist.couplings import bfs_distances

    circuit = compile_map(mapdata, target, params, ib=ib, tstop=tstop)
    sim = Simulator(circuit)
    cells = cell_indices(sim, mapdata.shape)
    reach = cells[bfs_distances(mapdata.free, target) >= 0]
    vw = _vw(params)
    sampler = FrameSampler(gif, cells, every,
                           marks={"target": [tuple(target)]})
    tr = circuit.tran
    res = sim.tran(tr.tstep, tr.tstop, uic=tr.uic, record=False, on_point=sampler,
                   crossing_level=vw, stop=lambda t, v: bool(v[reach].min() > vw),
                   progress=(lambda t, ts: progress(t)) if progress else None)
    sampler.finish()
    return np.asarray(res.crossings)[cells], res.stopped_at


def _vw(params):
    from cnnpath.devices.cell import CellParams, load_params

    p = params if isinstance(params, CellParams) else load_params(params)
    return p.vw


def raw_crossings(raw, level, block=512):
    """First upward crossing time of ``level`` per cell of a GridRaw, reading it in blocks.

    nan where the cell never crosses; 0 where it starts above.
    """
    out = np.full(raw.shape, np.nan)
    prev_t, prev_v = None, None
    n = len(raw.time)
    for a in range(0, n, block):
        b = min(n, a + block)
        vs = raw.block(a, b)
        ts = raw.time[a:b]
        if prev_v is not None:
            vs = np.concatenate([prev_v[None], vs])
            ts = np.concatenate([[prev_t], ts])
        elif a == 0:
            out[vs[0] >= level] = 0.0
        above = vs >= level
        first = np.argmax(above, axis=0)
        hit = np.isnan(out) & above.any(axis=0) & (first > 0)
        k = first[hit]
        r, c = np.nonzero(hit)
        v0, v1 = vs[k - 1, r, c], vs[k, r, c]
        out[r, c] = ts[k - 1] + (level - v0) / (v1 - v0) * (ts[k] - ts[k - 1])
        prev_t, prev_v = ts[-1], vs[-1]
    return out


def completion_summary(cross, free=None):
    """One line: how many (free) cells the wave reached and when the last one crossed V_W."""
    c = cross if free is None else cross[np.asarray(free, bool)]
    hit = np.isfinite(c)
    total = c.size
    if not hit.any():
        return f"front: reached 0 of {total} cells"
    return (f"front: reached {int(hit.sum())} of {total} {'free ' if free is not None else ''}"
            f"cells; the last crossed V_W at {np.nanmax(c) * 1e9:.1f} ns")


def solve_animation(mapdata, start, target, gif, every, params=None, ib=None,
                    max_iterations=None, progress=None):
    """Run the hardware-mode algorithm (Fig. 3) on ``mapdata`` and draw every phase into ``gif``.

    Each iteration arms the array, runs the wave from ``target`` until the winner among the
    robot's neighbours is detected, marks the winner and resets the array (physical bias
    gating, all simulated); frames follow the chip's time across phases (every ``every`` s
    during waves, ``SLOW_PHASE`` times sparser while arming and resetting). Returns
    (path, reached).
    """
    from .controller import Chip
    from .solve import check_cell

    start, target = tuple(start), tuple(target)
    check_cell(mapdata, start, "start")
    check_cell(mapdata, target, "target")
    chip = Chip(mapdata, [target], params, ib, reset="physical")
    marks = {"path": [], "start": [start], "winner": [], "target": [target]}
    sampler = FrameSampler(gif, chip.nodes, every, marks=marks)
    _trace_phases(chip.sim, sampler)
    limit = mapdata.shape[0] * mapdata.shape[1] if max_iterations is None else max_iterations
    rc, path = start, [start]
    while rc != target and len(path) - 1 < limit:
        k = len(path)
        sampler.note, sampler.every = f"iteration {k}: arming", every * SLOW_PHASE
        chip.arm()
        sampler.note, sampler.every = f"iteration {k}: wave", every
        w = chip.wave(target, rc)
        if w.winner is None:
            break
        path.append(w.winner)
        marks["winner"] = [w.winner]
        sampler.note = f"iteration {k}: winner {w.winner[0]},{w.winner[1]}; reset"
        sampler.every = every * SLOW_PHASE
        chip.reset()
        marks["path"], marks["winner"] = path[1:], []
        rc = w.winner
        if progress is not None:
            progress(len(path) - 1)
    sampler.note = "target reached" if rc == target else "no path"
    sampler.finish()
    return path, rc == target


def _trace_phases(sim, sampler):
    """Route every run of ``sim`` through ``sampler`` on one clock that spans all runs."""
    run = sim.tran
    clock = {"t0": 0.0, "t": 0.0}

    def tran(*args, **kw):
        user = kw.pop("on_point", None)

        def point(t, x):
            clock["t"] = clock["t0"] + t
            sampler(clock["t"], x)
            if user is not None:
                user(t, x)

        try:
            return run(*args, on_point=point, **kw)
        finally:
            clock["t0"] = clock["t"]

    sim.tran = tran
