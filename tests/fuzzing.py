"""Hypothesis strategies and targets shared by tests/netlist/test_fuzz.py and benchmarks/fuzz.py.

Targets take generated input and return normally or raise the one project error they may
raise (``check_*`` re-raise anything else, so hypothesis reports it as a failure):

* netlists -> ``netlist.reader.read_text`` then ``flatten``: only NetlistError, and its
  message starts with ``<file>:<line>: `` when the text has that many lines;
* map files (images, .npy, .map, ASCII) -> ``netlist.maps.load_map``: only MapError naming
  the file;
* rawfiles (binary and ASCII, mutated) -> ``mna.read_raw``: only CnnpathError.
"""

import io
import re
import tempfile
import warnings
from pathlib import Path

import numpy as np
from hypothesis import strategies as st
from PIL import Image

from cnnpath.netlist.errors import CnnpathError, MapError, NetlistError
from cnnpath.netlist.flatten import flatten
from cnnpath.netlist.maps import GreyMapWarning, load_map
from cnnpath.netlist.reader import read_text

HERE = Path(__file__).parent
SEEDS = [p.read_text() for p in sorted((HERE / "reference").glob("*.cir"))
         if p.stat().st_size < 4000] + [
    "sub\n.param r0=1k\n.subckt cell n params: r=2k\nr1 n 0 {r}\nc1 n 0 1p\n.ends cell\n"
    "x1 a cell r={r0*2}\nv1 a 0 pwl(0 0 1n 1 2n 0)\nb1 a 0 i=min(v(a),1)*1u+pwl(v(a),0,0,1,1u)\n"
    ".ic v(a)=0.5\n.options reltol=1e-4 method=gear maxord=1\n.tran 1n 10n 0 1n uic\n.end\n",
]
SOURCE = "fuzz.cir"

WORDS = ["r1", "c1", "v1", "i1", "g1", "b1", "x1", "q1", "a", "b", "0", "gnd", "n1_2", "cell",
         "1k", "2.2u", "1meg", "-3", "1e-9", ".5", "1kk", "nan", "inf", "1e999", "=", "{", "}",
         "(", ")", ",", "+", "-", "*", "/", "^", "v(a)", "v(a,b)", "i=", "v=", "{r*2}", "r",
         "pulse(0 1 1n 1n 1n 5n 10n)", "pwl(0 0 1n 1)", "pwl(", "abs(", "sqrt(-1)", "exp(1e9)",
         "min(", "max(1,2)", "foo(", "params:", "r=1k", "dc", ".param", ".subckt", ".ends",
         ".tran", ".ic", ".options", ".option", "method=trap", "method=x", "maxord=1.5", "uic",
         ".end", ".control", ".endc", ".print", ".include", ";", "$", "*", "\t", "\ufeff", "\r"]


def _line():
    return st.lists(st.sampled_from(WORDS), min_size=0, max_size=8).map(" ".join)


def token_netlists():
    """Netlists made of plausible SPICE tokens, one card per line after a title."""
    return st.lists(_line(), min_size=0, max_size=12).map(lambda ls: "\n".join(["t"] + ls))


@st.composite
def mutated_netlists(draw):
    """A seed netlist with a few lines replaced, dropped, duplicated, or characters changed."""
    lines = draw(st.sampled_from(SEEDS)).split("\n")
    for _ in range(draw(st.integers(1, 4))):
        k = draw(st.integers(0, max(len(lines) - 1, 0)))
        op = draw(st.sampled_from(["replace", "drop", "dup", "chars", "insert"]))
        if op == "replace":
            lines[k] = draw(_line())
        elif op == "drop" and lines:
            del lines[k]
        elif op == "dup" and lines:
            lines.insert(k, lines[k])
        elif op == "insert":
            lines.insert(k, draw(st.sampled_from(WORDS)) + " " + draw(_line()))
        elif lines and lines[k]:
            s = list(lines[k])
            i = draw(st.integers(0, len(s) - 1))
            s[i] = draw(st.characters(codec="latin-1"))
            lines[k] = "".join(s)
    return "\n".join(lines)


def any_netlists():
    """Token, mutated and arbitrary text netlists."""
    return st.one_of(token_netlists(), mutated_netlists(), st.text(max_size=300))


_PLACE = re.compile(rf"^{re.escape(SOURCE)}(:(\d+))?: ")


def check_netlist(text):
    """Read (and flatten) ``text``; NetlistError must name the file and a line of the text."""
    try:
        flat = flatten(read_text(text, source=SOURCE))
    except NetlistError as e:
        m = _PLACE.match(str(e))
        assert m, f"error without {SOURCE}:line: {e}"
        assert m.group(2) is not None, f"error without a line number: {e}"
        assert 1 <= int(m.group(2)) <= text.count("\n") + 1, f"line out of range: {e}"
        return
    numbers = [e.value for e in flat.elements if isinstance(e.value, float)]
    numbers += list(flat.ic.values()) + [v for v in flat.options.values() if type(v) is float]
    if flat.tran is not None:
        numbers += [v for v in vars(flat.tran).values() if type(v) is float]
    assert np.all(np.isfinite(numbers)), f"a non-finite value was accepted: {numbers}"


# ----------------------------------------------------------------------------- maps

def _image_bytes(fmt, size=(5, 4)):
    rng = np.random.default_rng(1)
    a = (rng.random(size[::-1]) > 0.3).astype(np.uint8) * 255
    buf = io.BytesIO()
    Image.fromarray(a, "L").save(buf, format=fmt)
    return buf.getvalue()


def _npy_bytes():
    buf = io.BytesIO()
    np.save(buf, np.array([[1.0, 0.0, 1.0], [0.5, 1.0, 0.2]]))
    return buf.getvalue()


IMAGES = {".png": _image_bytes("PNG"), ".bmp": _image_bytes("BMP"), ".pgm": _image_bytes("PPM"),
          ".npy": _npy_bytes()}
TEXTS = {".map": "type octile\nheight 3\nwidth 4\nmap\n..@.\n.GT.\nW...\n",
         ".txt": "....\n.##.\n.@T.\n"}


@st.composite
def mutated_bytes(draw, data):
    """``data`` with a few bytes flipped, cut, or inserted."""
    b = bytearray(data)
    for _ in range(draw(st.integers(1, 6))):
        op = draw(st.sampled_from(["flip", "cut", "insert", "truncate"]))
        i = draw(st.integers(0, max(len(b) - 1, 0)))
        if op == "flip" and b:
            b[i] = draw(st.integers(0, 255))
        elif op == "cut" and b:
            del b[i:i + draw(st.integers(1, 16))]
        elif op == "insert":
            b[i:i] = draw(st.binary(min_size=1, max_size=8))
        else:
            del b[i:]
    return bytes(b)


def map_files():
    """(extension, bytes): mutated images and .npy, mutated .map/ASCII text, or any grid."""
    grid = st.lists(st.text(alphabet=".#@TGOW x\t", max_size=8), max_size=6).map("\n".join)
    return st.one_of(
        st.sampled_from(sorted(IMAGES)).flatmap(
            lambda ext: mutated_bytes(IMAGES[ext]).map(lambda b: (ext, b))),
        st.sampled_from(sorted(TEXTS)).flatmap(
            lambda ext: mutated_bytes(TEXTS[ext].encode()).map(lambda b: (ext, b))),
        st.tuples(st.sampled_from([".txt", ".map", ".asc"]), grid.map(str.encode)),
    )


_MAP_DIR = tempfile.TemporaryDirectory(prefix="cnnpath-fuzz-")


def check_map(ext, data):
    """Write ``data`` as a map file with ``ext`` and load it; only MapError may escape."""
    path = Path(_MAP_DIR.name) / f"fuzz{ext}"
    path.write_bytes(data)
    with warnings.catch_warnings(record=True) as seen:  # a warning is a second stderr line
        warnings.simplefilter("always")
        try:
            m = load_map(path)
        except MapError as e:
            assert str(e).startswith(str(path)), f"error without the file name: {e}"
            m = None
    # the one intended warning: a grey map binarised by default (one stderr line in the CLI)
    grey = [w for w in seen if issubclass(w.category, GreyMapWarning)]
    assert all(str(w.message).startswith(f"{path}: map has ") for w in grey)
    seen = [w for w in seen if w not in grey]
    assert not seen, f"warnings while loading: {[str(w.message) for w in seen]}"
    if m is None:
        return
    assert m.intensity.ndim == 2 and m.free.any()
    assert np.all((m.intensity >= 0) & (m.intensity <= 1))


# ----------------------------------------------------------------------------- rawfiles

def _raw_bytes(ascii_):
    from cnnpath.mna import RawWriter

    path = Path(_MAP_DIR.name) / f"seed{int(ascii_)}.raw"
    w = RawWriter(path, "t", ["time", "v(a)", "i(v1)"], ["time", "voltage", "current"],
                  ascii=ascii_)
    w.add_block(np.array([[0.0, 1.0, 2e-3], [1e-9, 2.0, 3e-3], [2e-9, 3.0, 4e-3]]))
    w.close()
    return path.read_bytes()


def raw_files():
    """Mutated binary and ASCII rawfiles."""
    return st.sampled_from([False, True]).flatmap(lambda a: mutated_bytes(_raw_bytes(a)))


def check_raw(data):
    """Read ``data`` as a rawfile; only CnnpathError may escape."""
    from cnnpath.mna import read_raw

    path = Path(_MAP_DIR.name) / "fuzz.raw"
    path.write_bytes(data)
    try:
        names, values, _ = read_raw(path)
    except CnnpathError:
        return
    assert values.ndim == 2 and values.shape[1] == len(names)
