"""The CNN cell: capacitor C_I, gated bias I_B and the N-shaped PWL sink current J(v).

Parameters live in one JSON file (``cell_params.json`` beside this module is the default);
every flow and the compiler take a ``CellParams`` from ``load_params``.
"""

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from netlist.errors import CnnpathError

from .pwl import PwlTable

DEFAULT_PARAMS = Path(__file__).with_name("cell_params.json")


@dataclass(frozen=True)
class CellParams:
    """Cell and coupling parameters in SI units; ``j_v``/``j_i`` are J's breakpoints."""

    j_v: tuple  # V
    j_i: tuple  # A
    c_i: float = 500e-15  # F
    g: float = 25e-6  # S, coupling conductance when coupled
    ib: float = 21e-6  # A, nominal bias
    vw: float = 1.2  # V, winner threshold
    provisional: bool = False
    note: str = ""

    @property
    def table(self):
        """J(v) as a PwlTable."""
        return PwlTable(tuple(self.j_v), tuple(self.j_i))

    def J(self, v):
        """Cell sink current at ``v`` (A)."""
        return self.table(v)

    @property
    def peak(self):
        """(v, J) of J's first local maximum J_P."""
        return _extremum(self, +1)

    @property
    def valley(self):
        """(v, J) of J's local minimum after the peak."""
        return _extremum(self, -1)

    def equilibria(self, ib=None):
        """Sorted voltages where J(v) = ib (V_L, unstable middle, V_H when bistable)."""
        ib = self.ib if ib is None else ib
        xs, ys = np.asarray(self.j_v), np.asarray(self.j_i) - ib
        roots = []
        for k in range(len(xs) - 1):
            y0, y1 = ys[k], ys[k + 1]
            if y0 == 0.0:
                roots.append(float(xs[k]))
            elif y0 * y1 < 0:
                roots.append(float(xs[k] - y0 * (xs[k + 1] - xs[k]) / (y1 - y0)))
        if ys[-1] == 0.0:
            roots.append(float(xs[-1]))
        return tuple(roots)

    def stable_states(self, ib=None):
        """(V_L, V_H) at bias ``ib``; raise CnnpathError when the cell is not bistable."""
        eq = self.equilibria(ib)
        if len(eq) != 3:
            raise CnnpathError(
                f"cell is not bistable at I_B = {ib if ib is not None else self.ib:g} A "
                f"({len(eq)} equilibria)")
        return eq[0], eq[2]

    def to_json(self):
        d = asdict(self)
        d["j_v"], d["j_i"] = list(self.j_v), list(self.j_i)
        d["units"] = {"j_v": "V", "j_i": "A", "c_i": "F", "g": "S", "ib": "A", "vw": "V"}
        return json.dumps(d, indent=2) + "\n"


def _extremum(p, sign):
    s = p.table.slopes
    for k in range(1, len(s)):
        if sign * s[k - 1] > 0 and sign * s[k] <= 0:
            return float(p.j_v[k]), float(p.j_i[k])
    raise CnnpathError("J(v) has no " + ("peak" if sign > 0 else "valley"))


def load_params(path=None):
    """Read a parameter file (default: the shipped calibrated one)."""
    path = Path(path) if path is not None else DEFAULT_PARAMS
    try:
        d = json.loads(path.read_text())
    except OSError as e:
        raise CnnpathError(f"cannot read cell parameters: {e.strerror}", file=str(path)) from None
    except json.JSONDecodeError as e:
        raise CnnpathError(f"not valid JSON: {e.msg}", file=str(path), line=e.lineno) from None
    d.pop("units", None)
    try:
        p = CellParams(**{**d, "j_v": tuple(d["j_v"]), "j_i": tuple(d["j_i"])})
        p.table  # validates the breakpoints
    except (KeyError, TypeError, ValueError) as e:
        raise CnnpathError(f"bad cell parameters: {e}", file=str(path)) from None
    return p
