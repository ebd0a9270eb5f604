"""SPICE numbers: engineering suffixes with optional trailing units (``10pF``, ``2.2K``, ``1meg``)."""

import math
import re

import numpy as np

_SCALE = {
    "t": 1e12, "g": 1e9, "meg": 1e6, "k": 1e3, "mil": 25.4e-6,
    "m": 1e-3, "u": 1e-6, "\u00b5": 1e-6, "n": 1e-9, "p": 1e-12, "f": 1e-15, "a": 1e-18,
}
_NUMBER = re.compile(r"^([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)([a-zA-Z\u00b5]*)$")


def parse_value(text):
    """Return the float a SPICE number denotes; raise ValueError when it is not one."""
    m = _NUMBER.match(text.strip())
    if not m:
        raise ValueError(f"malformed number {text!r}")
    value = float(m.group(1))
    if not math.isfinite(value):
        raise ValueError(f"number out of range {text!r}")
    suffix = m.group(2).lower()
    if suffix:
        for key in ("meg", "mil"):
            if suffix.startswith(key):
                return value * _SCALE[key]
        scale = _SCALE.get(suffix[0])
        if scale is not None:
            value *= scale
        # any other letters are units (V, A, s, F, Ohm, Hz) and carry no scale
    return value


def is_number(text):
    """True when ``text`` is a SPICE number."""
    return _NUMBER.match(text.strip()) is not None


def format_value(value):
    """Shortest text that reads back as exactly ``value`` (repr of the float)."""
    v = float(value)
    if v == int(v) and abs(v) < 1e15:
        return str(int(v))
    return repr(v)


def value_text(values):
    """Rows of SPICE text for a 2-D array of values; each distinct value formatted once."""
    uniq, inv = np.unique(values, return_inverse=True)
    text = np.array([format_value(u) for u in uniq], dtype=object)
    return text[inv.reshape(values.shape)] if values.size else values.astype(object)
