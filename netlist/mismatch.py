"""Device mismatch: seeded per-cell and per-gate deviations from the nominal chip.

Four independent Gaussian draws, one per cell or per pass gate:

* ``sigma_j``: relative scale of the cell's sink current, J_i(v) = s_i J(v - d_i);
* ``sigma_v``: shift d_i of the cell's kink voltages (volts);
* ``sigma_ib``: relative deviation of the cell's bias, I_B,i = I_B (1 + sigma_ib z);
* ``sigma_g``: relative deviation of each pass gate's on-conductance, R_on,i = R_on / (1 + sigma_g z).

Relative factors are 1 + sigma z with z standard normal, redrawn (from the same stream) where
the factor would not be positive: a truncated Gaussian, so no value changes sign. Each
quantity has its own stream, derived from the seed and the quantity's name, so a draw does not
depend on the other sigmas. With every sigma 0 the chip is exactly the nominal one.
"""

from dataclasses import dataclass, fields

import numpy as np

from .errors import MapError
from .units import parse_value

KEYS = ("sigma_j", "sigma_v", "sigma_ib", "sigma_g")
_STREAM = {"sigma_j": 1, "sigma_v": 2, "sigma_ib": 3, "sigma_gh": 4, "sigma_gv": 5,
           "sigma_gd": 6, "sigma_ga": 7}


@dataclass(frozen=True)
class Mismatch:
    """The spread of each deviation (see the module docstring) and the seed of the draws."""

    sigma_j: float = 0.0
    sigma_v: float = 0.0
    sigma_ib: float = 0.0
    sigma_g: float = 0.0
    seed: int = 0

    def __post_init__(self):
        for f in fields(self)[:4]:
            v = getattr(self, f.name)
            if not (np.isfinite(v) and v >= 0):
                raise MapError(f"mismatch {f.name} must be a non-negative number, got {v!r}")

    @property
    def nominal(self):
        """True when every sigma is 0 (the draws change nothing)."""
        return not any(getattr(self, k) for k in KEYS)

    def draw(self, shape):
        """The chip's deviations for an (H, W) array: a ``Draws``."""
        h, w = shape
        return Draws(j_scale=_factors(self, "sigma_j", (h, w)),
                     v_shift=self.sigma_v * _normal(self, "sigma_v", (h, w)),
                     ib_scale=_factors(self, "sigma_ib", (h, w)),
                     gh_scale=_factors(self, "sigma_gh", (h, w - 1)),
                     gv_scale=_factors(self, "sigma_gv", (h - 1, w)))

    def draw_diagonal(self, shape):
        """On-conductance factors (rd, ra), each (H-1, W-1), of the diagonal gates (8
        neighbours); their own streams, so the axis gates' draws do not change."""
        h, w = shape
        return (_factors(self, "sigma_gd", (h - 1, w - 1)),
                _factors(self, "sigma_ga", (h - 1, w - 1)))


@dataclass(frozen=True, eq=False)
class Draws:
    """Per-cell (H, W) and per-gate ((H, W-1) horizontal, (H-1, W) vertical) deviations."""

    j_scale: np.ndarray
    v_shift: np.ndarray
    ib_scale: np.ndarray
    gh_scale: np.ndarray
    gv_scale: np.ndarray


def _rng(m, key):
    return np.random.default_rng([int(m.seed), _STREAM[key]])


def _normal(m, key, shape):
    return _rng(m, key).standard_normal(shape)


def _factors(m, key, shape):
    """1 + sigma z, z standard normal redrawn where the factor would not be positive."""
    sigma = getattr(m, "sigma_g" if key.startswith("sigma_g") else key)
    rng = _rng(m, key)
    z = rng.standard_normal(shape)
    f = 1.0 + sigma * z
    bad = f <= 0
    while bad.any():
        f[bad] = 1.0 + sigma * rng.standard_normal(int(bad.sum()))
        bad = f <= 0
    return f


RELATIVE = ("sigma_j", "sigma_ib", "sigma_g")
"""The relative spreads (fractions: 0.02 is 2 %); sigma_v is in volts."""


def spread_slip(key, value, percent=True):
    """The one-line complaint about a relative spread written as a bare number of 1 (100 %)
    or more, most likely a percentage (``sigma_j = 2`` meant 2 %), else None. A spread that
    large on purpose is written with ``%`` (``150%``) or given to ``Mismatch`` directly;
    ``percent``: the input takes ``%`` (the CLI's text does, a sweep spec does not)."""
    if key in RELATIVE and value >= 1:
        alt = f" (or {value:g}%)" if percent else ""
        return (f"{key} = {value:g} is a spread of {value * 100:g} %: give {value / 100:g}"
                f"{alt} for {value:g} %")
    return None


def parse_mismatch(text, seed=0):
    """A ``Mismatch`` from ``"sigma_j=0.02,sigma_v=5m,..."`` (SPICE suffixes allowed; the
    relative spreads also as percentages, ``sigma_j=2%``).

    Raise MapError naming the key on an unknown key or a bad value, and on a bare relative
    spread of 1 or more (``spread_slip``: ``sigma_j=2`` is refused, ``sigma_j=200%`` taken)."""
    vals = {}
    for item in filter(None, (s.strip() for s in (text or "").split(","))):
        key, eq, value = item.partition("=")
        key = key.strip().lower()
        if key not in KEYS:
            raise MapError(f"unknown mismatch key {key!r} (choose from {', '.join(KEYS)})")
        if not eq:
            raise MapError(f"mismatch {key} needs a value ({key}=...)")
        value = value.strip()
        percent = value.endswith("%") and key != "sigma_v"  # relative spreads: 2% = 0.02
        try:
            vals[key] = parse_value(value[:-1] if percent else value) / (100 if percent else 1)
        except ValueError:
            raise MapError(f"mismatch {key}: malformed number {value.strip()!r}") from None
        slip = None if percent else spread_slip(key, vals[key])
        if slip:
            raise MapError(f"mismatch {slip}")
    return Mismatch(seed=int(seed), **vals)
