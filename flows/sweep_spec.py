"""Sweep specifications (TOML): maps, start/target pairs, a parameter grid, Monte-Carlo chips.

    seed = 7
    samples = 20            # Monte-Carlo chips per grid point
    mode = "one-wave"       # or "hardware"
    batch = 8               # one-wave chips advanced together (the default; 1: one at a time)

    [[maps]]
    path = "room.png"       # relative paths are relative to the spec file
    pairs = [[41, 4, 5, 5]] # start row, col, target row, col
    # or: random = 20 and min_distance = 40 (pairs in one 4-connected region)

    [grid]                  # lists (or single values); the sweep takes their product
    ib = [20e-6, 21e-6]
    sigma_j = [0, 0.02]

    [[points]]              # optional: single grid points added to the product
    mode = "hardware"       # each with its own mode, samples and maps (default: the spec's)
    ib = 21e-6
    sigma_j = 0.02
    samples = 2
    maps = ["room.png"]

Every grid point gets ``samples`` cases per map pair. A case's chip seed comes from the spec
seed, the map and the sample index only: chip k is the same draw at every grid point (common
random numbers), so grid points differ by their parameters, not by their luck. Nothing here
depends on how many workers run the cases or in which order they finish.

``batch`` (default ``BATCH``) is how the cases run, not what they are: up to that many
consecutive one-wave cases of one map, pair and bias are solved as one system
(``flows.batch``); it is not part of a case.
"""

import hashlib
import itertools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cnnpath.netlist.couplings import bfs_distances, free_regions
from cnnpath.netlist.errors import CnnpathError
from cnnpath.netlist.mismatch import spread_slip

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10: the sweep extra installs tomli
    import tomli as tomllib

GRID_KEYS = ("ib", "sigma_j", "sigma_v", "sigma_g", "sigma_ib", "scan_period")
TOP_KEYS = ("seed", "samples", "mode", "batch", "maps", "grid", "points")
POINT_KEYS = (*GRID_KEYS, "mode", "samples", "maps")
MAP_KEYS = ("path", "pairs", "random", "min_distance")
MODES = ("one-wave", "hardware")
PAIR_TRIES = 1000  # random targets tried per wanted pair before giving up
BATCH = 8  # one-wave chips solved together by default (on the study's sample 1.2x less CPU
# time than one at a time, docs/scale.md, "Many chips at once"; 1: one at a time)


class SpecError(CnnpathError):
    """A sweep specification that cannot be run (the message names the key)."""


@dataclass(frozen=True)
class MapEntry:
    """One map of the spec: its name (as written), resolved path and (r, c, r, c) pairs."""

    name: str
    path: Path
    pairs: tuple


@dataclass(frozen=True)
class Spec:
    seed: int
    samples: int
    mode: str
    maps: tuple
    grid: dict  # key -> tuple of values, every GRID_KEYS key present
    text: str  # the spec file as read (its digest identifies a results database)
    extra: tuple = ()  # ``[[points]]``: (point dict, mode, samples, map names) each
    batch: int = BATCH  # one-wave cases of one map solved together (``flows.batch``)

    @property
    def digest(self):
        return hashlib.sha256(self.text.encode()).hexdigest()[:16]

    def points(self):
        """Grid points as dicts, in a fixed order."""
        keys = list(GRID_KEYS)
        return [dict(zip(keys, vals)) for vals in itertools.product(*(self.grid[k] for k in keys))]

    def cases(self):
        """Every case as a dict of the results table's parameter columns and its ``mode``:
        the grid's product, then the ``[[points]]``."""
        runs = [(p, self.mode, self.samples, None) for p in self.points()]
        runs += list(self.extra)
        out = []
        for m in self.maps:
            for (sr, sc, tr, tc) in m.pairs:
                for point, mode, samples, names in runs:
                    if names is not None and m.name not in names:
                        continue
                    for k in range(samples):
                        out.append(dict(map=m.name, start_row=sr, start_col=sc, target_row=tr,
                                        target_col=tc, **point, mode=mode, sample=k,
                                        seed=chip_seed(self.seed, m.name, k)))
        return out


def chip_seed(seed, map_name, sample):
    """The seed of Monte-Carlo chip ``sample`` on ``map_name`` (stable across runs/machines)."""
    digest = hashlib.sha256(f"{seed}\0{map_name}\0{sample}".encode()).digest()
    return int.from_bytes(digest[:7], "little")


# the columns that identify a case (every parameter column but the derived seed, and the mode)
KEY_COLUMNS = ("map", "start_row", "start_col", "target_row", "target_col", *GRID_KEYS, "mode",
               "sample")


def read_spec(path, load_map):
    """Parse and check the spec file at ``path``; ``load_map(path)`` loads a map (for pairs).

    Raise SpecError naming the key on unknown keys or bad values."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise SpecError(f"cannot read sweep spec: {e.strerror}", file=str(path)) from None
    try:
        d = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise SpecError(f"not valid TOML: {e}", file=str(path)) from None
    where = str(path)
    _unknown(d, TOP_KEYS, "", where)
    seed = _int(d.get("seed", 0), "seed", where, low=0)
    samples = _int(d.get("samples", 1), "samples", where, low=1)
    batch = _int(d.get("batch", BATCH), "batch", where, low=1)
    mode = d.get("mode", "one-wave")
    if mode not in MODES:
        raise SpecError(f"mode: {mode!r} is not one of {', '.join(MODES)}", file=where)
    grid = d.get("grid", {})
    if not isinstance(grid, dict):
        raise SpecError("grid must be a table ([grid])", file=where)
    _unknown(grid, GRID_KEYS, "grid.", where)
    values = {k: _values(grid.get(k), f"grid.{k}", where) or (default,)
              for k, default in defaults().items()}
    maps = d.get("maps")
    if not isinstance(maps, list) or not maps:
        raise SpecError("maps: give at least one [[maps]] table", file=where)
    entries = tuple(_map_entry(m, i, path.parent, seed, load_map, where)
                    for i, m in enumerate(maps))
    if len({e.name for e in entries}) != len(entries):
        raise SpecError("maps: the same map path is given twice", file=where)
    points = d.get("points", [])
    if not isinstance(points, list):
        raise SpecError("points must be a list of tables ([[points]])", file=where)
    base = {k: v[0] for k, v in values.items()}
    extra = tuple(_point(p, i, base, mode, samples, {e.name for e in entries}, where)
                  for i, p in enumerate(points))
    spec = Spec(seed, samples, mode, entries, values, text, extra, batch)
    keys = [tuple(c[k] for k in KEY_COLUMNS) for c in spec.cases()]
    if len(set(keys)) != len(keys):
        raise SpecError("points: a point repeats a case of the grid or of another point",
                        file=where)
    return spec


def _point(p, i, base, mode, samples, names, where):
    """One ``[[points]]`` table: (grid point, mode, samples, map names or None); a grid key
    it does not give takes the grid's first value."""
    key = f"points[{i}]"
    if not isinstance(p, dict):
        raise SpecError(f"{key} must be a table", file=where)
    _unknown(p, POINT_KEYS, f"{key}.", where)
    point = dict(base)
    for k in GRID_KEYS:
        if k in p:
            if isinstance(p[k], list):
                raise SpecError(f"{key}.{k}: one value (a point, not a grid)", file=where)
            point[k] = _values(p[k], f"grid.{k}", where)[0]
    m = p.get("mode", mode)
    if m not in MODES:
        raise SpecError(f"{key}.mode: {m!r} is not one of {', '.join(MODES)}", file=where)
    n = _int(p.get("samples", samples), f"{key}.samples", where, low=1)
    maps = p.get("maps")
    if maps is not None:
        if not isinstance(maps, list) or not maps or not all(x in names for x in maps):
            raise SpecError(f"{key}.maps: a list of the spec's map paths", file=where)
        maps = tuple(maps)
    return point, m, n, maps


def defaults():
    """Each grid key's value when the spec does not give it (the solve's defaults)."""
    from cnnpath.devices.cell import load_params

    from .controller import SCAN_PERIOD

    return dict(ib=load_params().ib, sigma_j=0.0, sigma_v=0.0, sigma_g=0.0, sigma_ib=0.0,
                scan_period=SCAN_PERIOD)


def _unknown(d, known, prefix, where):
    for k in d:
        if k not in known:
            raise SpecError(f"unknown key {prefix}{k} (known: {', '.join(known)})", file=where)


def _int(v, key, where, low):
    if isinstance(v, bool) or not isinstance(v, int) or v < low:
        raise SpecError(f"{key} must be an integer >= {low}, got {v!r}", file=where)
    return v


def _values(v, key, where):
    """A grid key's values (a number or a list of numbers); None when not given."""
    if v is None:
        return None
    vals = v if isinstance(v, list) else [v]
    if not vals:
        raise SpecError(f"{key} is an empty list", file=where)
    for x in vals:
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not np.isfinite(x) or x < 0:
            raise SpecError(f"{key}: {x!r} is not a non-negative number", file=where)
        if key in ("grid.ib", "grid.scan_period") and x <= 0:
            raise SpecError(f"{key}: {x!r} must be positive", file=where)
        slip = spread_slip(key[len("grid."):], x, percent=False)
        if slip:
            raise SpecError(f"grid.{slip}", file=where)
    if len(set(vals)) != len(vals):
        raise SpecError(f"{key} repeats a value", file=where)
    return tuple(float(x) for x in vals)


def _map_entry(m, i, base, seed, load_map, where):
    key = f"maps[{i}]"
    if not isinstance(m, dict):
        raise SpecError(f"{key} must be a table", file=where)
    _unknown(m, MAP_KEYS, f"{key}.", where)
    if not isinstance(m.get("path"), str):
        raise SpecError(f"{key}.path: give the map file", file=where)
    name = m["path"]
    mapdata = load_map(base / name)
    if ("pairs" in m) == ("random" in m):
        raise SpecError(f"{key}: give either pairs or random", file=where)
    if "pairs" in m:
        pairs = m["pairs"]
        if not isinstance(pairs, list) or not pairs or not all(
                isinstance(p, list) and len(p) == 4 and all(isinstance(x, int) for x in p)
                for p in pairs):
            raise SpecError(f"{key}.pairs: a list of [start row, col, target row, col]",
                            file=where)
        for p in pairs:
            for rc, what in ((p[:2], "start"), (p[2:], "target")):
                r, c = rc
                if not (0 <= r < mapdata.shape[0] and 0 <= c < mapdata.shape[1]) \
                        or not mapdata.free[r, c]:
                    raise SpecError(f"{key}.pairs: {what} {r},{c} is not a free cell of "
                                    f"{name}", file=where)
        return MapEntry(name, base / name, tuple(tuple(p) for p in pairs))
    count = _int(m["random"], f"{key}.random", where, low=1)
    dist = _int(m.get("min_distance", 1), f"{key}.min_distance", where, low=1)
    return MapEntry(name, base / name, random_pairs(mapdata, count, dist, seed, name,
                                                    f"{key}.min_distance", where))


def random_pairs(mapdata, count, min_distance, seed, name, key="min_distance", where=None):
    """``count`` (start, target) pairs in the largest 4-connected free region, at least
    ``min_distance`` BFS steps apart, drawn from the spec seed and the map's name."""
    digest = hashlib.sha256(f"pairs\0{seed}\0{name}".encode()).digest()
    rng = np.random.default_rng(int.from_bytes(digest[:8], "little"))
    n, labels = free_regions(mapdata.free)
    if n == 0:
        raise SpecError(f"{name} has no free cell", file=where)
    sizes = np.bincount(labels[labels >= 0])
    cells = np.argwhere(labels == int(np.argmax(sizes)))
    pairs = []
    for _ in range(count * PAIR_TRIES):
        if len(pairs) == count:
            break
        tr, tc = cells[rng.integers(len(cells))]
        d = bfs_distances(mapdata.free, (int(tr), int(tc)))
        far = np.argwhere(d >= min_distance)
        if len(far):
            sr, sc = far[rng.integers(len(far))]
            pairs.append((int(sr), int(sc), int(tr), int(tc)))
    if len(pairs) < count:
        raise SpecError(f"{key}: {name} has only {len(pairs)} of {count} pairs at least "
                        f"{min_distance} steps apart in its largest region", file=where)
    return tuple(pairs)
