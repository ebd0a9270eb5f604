"""The CNN cell: capacitor C_I, gated bias I_B and the N-shaped PWL sink current J(v).

Parameters live in one JSON file (``cell_params.json`` beside this module is the default);
every flow and the compiler take a ``CellParams`` from ``load_params``.
"""

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from cnnpath.netlist.errors import CnnpathError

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
        """Sorted voltages where J(v) = ib, exact, including the linear tails beyond the ends.

        For an N-shaped law and J_valley < ib < J_P these are (V_L, unstable middle, V_H).
        """
        ib = self.ib if ib is None else ib
        xs, ys = np.asarray(self.j_v, float), np.asarray(self.j_i, float) - ib
        s = np.diff(ys) / np.diff(xs)
        roots = []
        if s[0] != 0 and ys[0] * s[0] > 0:  # root on the left tail
            roots.append(float(xs[0] - ys[0] / s[0]))
        for k in range(len(xs) - 1):
            y0, y1 = ys[k], ys[k + 1]
            if y0 == 0.0:
                roots.append(float(xs[k]))
            elif y0 * y1 < 0:
                roots.append(float(xs[k] - y0 / s[k]))
        if ys[-1] == 0.0:
            roots.append(float(xs[-1]))
        elif s[-1] != 0 and ys[-1] * s[-1] < 0:  # root on the right tail
            roots.append(float(xs[-1] - ys[-1] / s[-1]))
        return tuple(roots)

    def stable_states(self, ib=None):
        """(V_L, V_H) at bias ``ib``; raise CnnpathError when the cell is not bistable."""
        eq = self.equilibria(ib)
        if len(eq) != 3:
            raise CnnpathError(
                f"cell is not bistable at I_B = {ib if ib is not None else self.ib:g} A "
                f"({len(eq)} equilibria)")
        return eq[0], eq[2]

    def stable_states_of(self, ib, scale=1.0, shift=0.0):
        """(V_L, V_H) arrays of cells whose law is ``scale * J(v - shift)`` at bias ``ib``.

        Arrays broadcast; exact on J's rising branches (before the peak, after the valley).
        Raise CnnpathError naming the first cell that is not bistable."""
        y = np.asarray(ib, dtype=float) / np.asarray(scale, dtype=float)
        (vp, jp), (vv, jv) = self.peak, self.valley
        bad = np.flatnonzero(~((jv < y) & (y < jp)).ravel())
        if bad.size:
            k = int(bad[0])
            cell = np.unravel_index(k, np.shape(y)) if np.ndim(y) else ()
            raise CnnpathError(f"cell {','.join(map(str, cell)) or ''} is not bistable: its "
                               f"bias over its J scale is {y.ravel()[k]:.4g} A, outside "
                               f"({jv:.4g}, {jp:.4g}) A".replace("cell  is", "the cell is"))
        return self.rest_states_of(ib, scale, shift)

    def rest_states_of(self, ib, scale=1.0, shift=0.0):
        """(V_L, V_H) arrays as ``stable_states_of``, never refusing: nan where a cell has no
        such state (bias over J scale at or above J_P: no low state, the cell fires by
        itself; at or below the valley: no high state, it cannot hold a wave)."""
        y = np.asarray(ib, dtype=float) / np.asarray(scale, dtype=float)
        (vp, jp), (vv, jv) = self.peak, self.valley
        xs, ys = np.asarray(self.j_v, float), np.asarray(self.j_i, float)
        ip, iv = self.j_v.index(vp), self.j_v.index(vv)
        low = _inverse(xs[:ip + 1], ys[:ip + 1], y) + shift
        high = _inverse(xs[iv:], ys[iv:], y) + shift
        return np.where(y < jp, low, np.nan), np.where(y > jv, high, np.nan)

    def problems(self):
        """Physical-plausibility rules the law breaks (empty when plausible).

        J(0) = 0; J >= 0 on [0, last breakpoint]; N shape: rising pieces, then falling pieces,
        then rising pieces (monotone within each part); J_P above the nominal bias and the
        valley below it; positive C_I and G.
        """
        out = []
        if abs(float(self.J(0.0))) > 1e-15:
            out.append(f"J(0) = {float(self.J(0.0)):.3g} A, not 0")
        if any(j < 0 for v, j in zip(self.j_v, self.j_i) if v >= 0):  # PWL: breakpoints suffice
            out.append("J is negative somewhere in [0, last breakpoint]")
        sign = np.sign(self.table.slopes)
        runs = [int(x) for k, x in enumerate(sign) if k == 0 or x != sign[k - 1]]
        if runs != [1, -1, 1]:
            out.append("J is not N-shaped (rising, falling, rising pieces)")
        elif not self.valley[1] < self.ib < self.peak[1]:
            out.append(f"bias {self.ib:g} A is not between the valley and J_P")
        if self.c_i <= 0 or self.g <= 0:
            out.append("C_I and G must be positive")
        return out

    def validate(self, file=None):
        """Raise CnnpathError naming the first broken plausibility rule."""
        bad = self.problems()
        if bad:
            raise CnnpathError("implausible cell law: " + "; ".join(bad), file=file)
        return self

    def describe(self):
        """Readable multi-line summary: breakpoints, J_P, valley, stable states at ``ib``."""
        lines = ["   v (V)     J (uA)   slope to next (uS)"]
        slopes = list(self.table.slopes) + [None]
        for v, j, s in zip(self.j_v, self.j_i, slopes):
            tail = f"{s * 1e6:12.2f}" if s is not None else ""
            lines.append(f"{v:8.4f}  {j * 1e6:9.3f}  {tail}")
        (vp, jp), (vv, jv) = self.peak, self.valley
        vl, vm, vh = self.equilibria()
        lines += [f"J_P = {jp * 1e6:.3f} uA at {vp:.4f} V; valley {jv * 1e6:.3f} uA at {vv:.4f} V",
                  f"at I_B = {self.ib * 1e6:g} uA: V_L = {vl:.4f} V, middle {vm:.4f} V, "
                  f"V_H = {vh:.4f} V",
                  f"C_I = {self.c_i * 1e15:g} fF, G = {self.g * 1e6:g} uS, V_W = {self.vw:g} V"
                  + ("  (PROVISIONAL)" if self.provisional else "")]
        return "\n".join(lines)

    def to_json(self):
        d = asdict(self)
        d["j_v"], d["j_i"] = list(self.j_v), list(self.j_i)
        d["units"] = {"j_v": "V", "j_i": "A", "c_i": "F", "g": "S", "ib": "A", "vw": "V"}
        return json.dumps(d, indent=2) + "\n"


def _inverse(xs, ys, y):
    """x where the increasing PWL (xs, ys), extended linearly beyond its ends, equals y."""
    k = np.clip(np.searchsorted(ys, y), 1, len(xs) - 1)
    return xs[k - 1] + (y - ys[k - 1]) * (xs[k] - xs[k - 1]) / (ys[k] - ys[k - 1])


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
    return p.validate(file=str(path))
