"""Obstacle maps: load images, arrays, Moving AI ``.map`` files and ASCII grids into one form.

Every loader returns a ``MapData``: ``intensity`` (float64 in [0, 1], 1 = white = free;
an 8-bit grey value g reads as g / 255), ``free`` (``intensity >= 0.5``) and ``source`` (the
file name, for messages and headers). Row 0 is the top of the image; cell (r, c) is
``intensity[r, c]``.

Grey maps (``resolve``, applied by ``load_map``): the chip's pass gates see every intensity
difference (``R = R_on + k |dI|``, netlist/couplings.py), BFS sees only ``free``. So a map
with other levels than 0 and 1 is binarised unless the caller chooses: ``threshold=T``
binarises at T (free where intensity >= T); ``k=K`` alone keeps the grey levels for the
coupling law; neither binarises at 0.5, with a ``GreyMapWarning`` when the map has more than
two levels.

Formats, chosen by file extension:

* any image format Pillow opens (``.png .jpg .gif .tif .bmp .pgm .webp`` ...): colour is
  converted to luminance (ITU-R 601-2, Pillow's ``L``), alpha is ignored, a multi-frame file
  gives its first frame; 8-bit g reads as g / 255, 16-bit as g / 65535, 32-bit integer
  and float images are scaled by their maximum when it exceeds 1.
* ``.npy``: a 2-D array; bool means True = free, numbers are intensities by the pixel rule
  (``pixel_values``: uint8 as g / 255 and uint16 as g / 65535, as images of that depth;
  other numbers scaled by the maximum when it exceeds 1; negative or non-finite values are
  errors).
* ``.map``: Moving AI benchmark maps (header ``type``, ``height H``, ``width W``, ``map``);
  ``. G S`` are passable (``S`` swamp, passable terrain: read as free), ``@ O T W`` blocked
  (``T`` trees, ``W`` water), anything else is an error. A ``.map`` file without that header
  is read as an ASCII grid.
* ``.txt .asc .ascii``: ASCII grids, ``.`` free, ``# @ T`` blocked.
"""

import tokenize
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import CnnpathWarning, MapError
from .limits import check_memory, image_bytes

TEXT_EXTS = (".map", ".txt", ".asc", ".ascii")
FREE_LEVEL = 0.5

ASCII_FREE = "."
ASCII_BLOCKED = "#@T"
MOVINGAI_FREE = ".GS"
MOVINGAI_BLOCKED = "@OTW"


@dataclass(frozen=True, eq=False)
class MapData:
    """A loaded obstacle map (arrays are read-only)."""

    intensity: np.ndarray
    free: np.ndarray
    source: str = "<array>"
    threshold: float | None = None  # set when binarised from grey levels
    levels: int | None = None  # the grey levels before binarising

    @property
    def shape(self):
        """(rows, columns)."""
        return self.intensity.shape

    @property
    def binary(self):
        """True when every pixel is exactly 0 or 1."""
        return bool(np.all((self.intensity == 0.0) | (self.intensity == 1.0)))


PIXEL_DEPTHS = {np.dtype(np.uint8): 255.0, np.dtype(np.uint16): 65535.0}
"""Unsigned 8- and 16-bit pixels: read over their full range, as images of that depth are."""


def pixel_values(a):
    """The one rule for pixels, from an image file, a ``.npy`` file or an array alike: 8-bit
    g reads as g / 255 and 16-bit g as g / 65535 (so a uint8 array and the same pixels saved
    as an 8-bit PNG load the same); other numbers (float, bool, wider integers) as stored,
    ``_intensity_map`` then scaling them by their maximum when it exceeds 1. float64."""
    a = np.asarray(a)
    depth = PIXEL_DEPTHS.get(a.dtype)
    out = np.array(a, dtype=np.float64)
    return out / depth if depth else out


def from_intensity(intensity, source="<array>"):
    """Build a MapData from an intensity array (``pixel_values``: uint8 as g / 255); check
    shape, range and free space."""
    return _require_free(_intensity_map(pixel_values(intensity), source))


def _require_free(mapdata):
    if not mapdata.free.any():
        h, w = mapdata.shape
        raise MapError(f"map has no free cell ({h}x{w})", file=mapdata.source)
    return mapdata


def _intensity_map(intensity, source):
    """MapData from an intensity array, shape and range checked (free space not)."""
    a = np.array(intensity, dtype=np.float64)
    if a.ndim != 2:
        raise MapError(f"a map must be 2-D, got {a.ndim}-D", file=source)
    if a.size == 0:
        raise MapError("empty map (no pixels)", file=source)
    if not np.all(np.isfinite(a)):
        raise MapError("map has non-finite values", file=source)
    if a.min() < 0.0:
        raise MapError("map has negative intensities", file=source)
    top = a.max()
    if top > 1.0:
        a /= top
    free = a >= FREE_LEVEL
    a.flags.writeable = False
    free.flags.writeable = False
    return MapData(a, free, source)


class GreyMapWarning(CnnpathWarning):
    """A grey map was binarised at the default level because no threshold or k was given."""


def grey_levels(mapdata):
    """Number of distinct intensities of the map."""
    return int(np.unique(mapdata.intensity).size)


def binarise(mapdata, threshold=FREE_LEVEL):
    """The map with intensity 1 where ``intensity >= threshold`` and 0 elsewhere."""
    t = check_threshold(threshold)
    free = mapdata.intensity >= t
    a = free.astype(np.float64)
    a.flags.writeable = False
    free.flags.writeable = False
    return MapData(a, free, mapdata.source, t, grey_levels(mapdata))


def check_threshold(threshold):
    """``threshold`` as a float; MapError unless 0 < threshold <= 1 (intensity units)."""
    t = float(threshold)
    if not 0.0 < t <= 1.0:
        raise MapError(f"threshold must lie in (0, 1] (intensity, 1 = white), got {t:g}")
    return t


def resolve(mapdata, threshold=None, k=None):
    """The map the chip and BFS both use, as the module docstring describes.

    ``threshold`` given: binarised there. ``k`` given alone: unchanged (grey couplings).
    Neither: a map that is not already 0/1 is binarised at 0.5, with a ``GreyMapWarning``
    when it has more than two levels. Raise MapError when no cell is free.
    """
    if threshold is not None:
        check_threshold(threshold)
        return _require_free(mapdata if mapdata.binary else binarise(mapdata, threshold))
    if k is not None or mapdata.binary:
        return _require_free(mapdata)
    out = _require_free(binarise(mapdata, FREE_LEVEL))
    if out.levels > 2:
        warnings.warn(GreyMapWarning(
            f"{mapdata.source}: map has {out.levels} grey levels; binarised at "
            f"{FREE_LEVEL:g} (give --threshold or --k to choose)"), stacklevel=2)
    return out


def from_free(free, source="<array>"):
    """Build a binary MapData from a boolean array (True = free)."""
    return from_intensity(np.asarray(free, dtype=bool).astype(np.float64), source)


def from_ascii(text, source="<text>", first_line=1):
    """Parse an ASCII grid (``.`` free, ``# @ T`` blocked); blank lines at the ends are skipped."""
    return _grid(text.splitlines(), ASCII_FREE, ASCII_BLOCKED, source, first_line)


def from_movingai(text, source="<text>"):
    """Parse a Moving AI ``.map`` file (``type``, ``height``, ``width``, ``map`` header)."""
    lines = text.splitlines()
    head = {}
    for k, line in enumerate(lines[:4]):
        words = line.split()
        if len(words) == 1 and words[0].lower() == "map" and k == 3:
            break
        if len(words) != 2:
            raise MapError(f"bad Moving AI header line {line.strip()!r}", file=source, line=k + 1)
        head[words[0].lower()] = words[1]
    else:
        raise MapError("Moving AI header must end with a 'map' line", file=source, line=4)
    try:
        h, w = int(head["height"]), int(head["width"])
    except KeyError as e:
        raise MapError(f"Moving AI header lacks {e.args[0]!r}", file=source) from None
    except ValueError:
        raise MapError("Moving AI height/width are not integers", file=source) from None
    body = lines[4:]
    while body and not body[-1].strip():
        body.pop()
    data = _grid(body, MOVINGAI_FREE, MOVINGAI_BLOCKED, source, 5, keep_blank=True)
    if data.shape != (h, w):
        raise MapError(f"Moving AI header says {h}x{w}, grid is "
                       f"{data.shape[0]}x{data.shape[1]}", file=source)
    return data


def _grid(lines, free_chars, blocked_chars, source, first_line, keep_blank=False):
    """Turn rows of characters into a binary MapData, naming the first bad character."""
    rows = [ln.rstrip("\r\n").rstrip() for ln in lines]
    lo = 0
    if not keep_blank:
        while lo < len(rows) and not rows[lo]:
            lo += 1
        while rows and not rows[-1]:
            rows.pop()
    rows = rows[lo:]
    if not rows:
        raise MapError("empty map (no rows)", file=source)
    width = len(rows[0])
    buf = np.frombuffer("".join(rows).encode("utf-32-le"), dtype=np.uint32)
    lengths = np.fromiter((len(r) for r in rows), dtype=np.int64, count=len(rows))
    bad_len = np.flatnonzero(lengths != width)
    if bad_len.size:
        k = int(bad_len[0])
        raise MapError(f"row has {lengths[k]} cells, expected {width}", file=source,
                       line=first_line + lo + k)
    grid = buf.reshape(len(rows), width)
    free = np.isin(grid, [ord(ch) for ch in free_chars])
    known = free | np.isin(grid, [ord(ch) for ch in blocked_chars])
    if not known.all():
        r, c = np.argwhere(~known)[0]
        raise MapError(f"unknown map character {chr(grid[r, c])!r} at column {c + 1} "
                       f"(free {free_chars!r}, blocked {blocked_chars!r})",
                       file=source, line=first_line + lo + int(r))
    return from_free(free, source)


def _load_image(path):
    return _intensity_map(_image_array(path), str(path))


def _image_array(path):
    """An image's grey values as float64 (8-bit g as g / 255, 16-bit as g / 65535, float
    images as stored)."""
    from PIL import Image, UnidentifiedImageError

    try:
        with warnings.catch_warnings():
            # sizes are checked against the memory limit below, not by Pillow's bomb warning
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            im = Image.open(path)
        with im:
            w, h = im.size
            check_memory(image_bytes((h, w)), f"the {w}x{h} image", file=str(path),
                         error=MapError)
            im.load()
            if im.mode in ("I", "I;16", "I;16B", "I;16L", "F"):
                a = np.asarray(im)
                a = pixel_values(a.astype(np.uint16) if im.mode.startswith("I;16") else a)
            else:
                a = pixel_values(np.asarray(im.convert("L"), dtype=np.uint8))
    except UnidentifiedImageError:
        raise MapError("not a readable image (corrupt or unknown format)", file=str(path)) from None
    except Image.DecompressionBombError as e:
        raise MapError(f"image too large: {e}", file=str(path)) from None
    except (OSError, SyntaxError, ValueError) as e:
        raise MapError(f"cannot read image: {e}", file=str(path)) from None
    return a


def _load_npy(path):
    return _intensity_map(_npy_array(path), str(path))


def _npy_array(path):
    """A .npy file's numbers as float64 (bool: 1.0 = True), shape and size checked."""
    # memory-mapped first: the header's shape is checked against the file size and the
    # memory limit before any pixel is read (a mutated header once asked for 894 GiB)
    try:
        with warnings.catch_warnings():  # e.g. a Python 2 header: no second stderr line
            warnings.simplefilter("ignore")
            a = np.load(path, mmap_mode="r", allow_pickle=False)
    except (OSError, ValueError, EOFError, SyntaxError, tokenize.TokenError) as e:
        raise MapError(f"cannot read .npy array: {e}", file=str(path)) from None
    if not isinstance(a, np.ndarray) or a.dtype.kind not in "biuf":
        raise MapError(f"a .npy map must hold bool or numbers, not {a.dtype}", file=str(path))
    if a.ndim == 2:
        check_memory(image_bytes(a.shape), f"the {a.shape[0]}x{a.shape[1]} array",
                     file=str(path), error=MapError)
    return pixel_values(a)


def _load_text(path):
    try:
        text = Path(path).read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise MapError("not a text map (bytes that are not UTF-8)", file=str(path)) from None
    if text.lstrip().lower().startswith("type"):
        return from_movingai(text, str(path))
    return from_ascii(text, str(path))


def image_exts():
    """File extensions of the image formats Pillow can open here (``.png``, ``.jpg``, ...)."""
    from PIL import Image

    Image.init()
    return frozenset(ext for ext, fmt in Image.registered_extensions().items()
                     if fmt in Image.OPEN)


def load_map(path, threshold=None, k=None):
    """Read an obstacle map file in any supported format; raise MapError on bad input.

    ``threshold`` and ``k`` choose how grey levels are treated (``resolve``).
    """
    path = Path(path)
    ext = path.suffix.lower()
    if ext not in TEXT_EXTS + (".npy",) and ext not in image_exts():
        raise MapError(f"unknown map format {ext or '(no extension)'!r} (expected an image "
                       f"Pillow reads, e.g. .png .jpg .gif .tif .bmp .pgm; .npy; "
                       f"{' '.join(TEXT_EXTS)})", file=str(path))
    _check_file(path, "map")
    if threshold is not None:
        check_threshold(threshold)
    return resolve(_read(path, ext), threshold, k)


def read_values(path):
    """The raw numbers of an image or ``.npy`` file as a float64 array (not scaled, not
    checked for range): for data that lives on a map's grid, such as a cost map."""
    path = Path(path)
    ext = path.suffix.lower()
    if ext != ".npy" and ext not in image_exts():
        raise MapError(f"unknown format {ext or '(no extension)'!r} (expected an image "
                       "Pillow reads or .npy)", file=str(path))
    _check_file(path, "file")
    return _read(path, ext, raw=True)


def _check_file(path, what):
    if not path.is_file():
        why = "no such file" if not path.exists() else "not a regular file"
        raise MapError(f"cannot read {what}: {why}", file=str(path))


def _read(path, ext, raw=False):
    try:
        if raw:
            return _npy_array(path) if ext == ".npy" else _image_array(path)
        if ext == ".npy":
            return _load_npy(path)
        if ext in TEXT_EXTS:
            return _load_text(path)
        return _load_image(path)
    except PermissionError:
        raise MapError("cannot read map: permission denied", file=str(path)) from None
    except OSError as e:
        raise MapError(f"cannot read map: {e.strerror or e}", file=str(path)) from None
