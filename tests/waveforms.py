"""Waveform helpers shared by the engine tests, the reference regeneration and the benchmark.

Crossing times are interpolated linearly inside the step, as the engine's ``crossing_level``
does; ngspice output is compared with cnnpath's by vector name (node voltages and branch
currents), under per-case tolerances set from the deviations achieved (``ACHIEVED``).
"""

import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cnnpath.mna import read_raw

#: Winner threshold the project's crossing tolerance is stated for (V).
LEVEL = 1.2


def crossing_times(t, v, level=LEVEL):
    """First upward crossing of ``level`` per column of ``v`` (P, N) (nan: never; 0: starts above)."""
    v = np.asarray(v, dtype=float)
    if v.ndim == 1:
        v = v[:, None]
    above = v >= level
    first = np.argmax(above, axis=0)
    hit = above[first, np.arange(v.shape[1])]
    out = np.full(v.shape[1], np.nan)
    k = first[hit]
    cols = np.flatnonzero(hit)
    inside = k > 0
    out[cols[~inside]] = t[0]
    k, cols = k[inside], cols[inside]
    a, b = v[k - 1, cols], v[k, cols]
    out[cols] = t[k - 1] + (level - a) / (b - a) * (t[k] - t[k - 1])
    return out


def crossing_tolerance(t_cross):
    """The project's tolerance on a crossing time: max(0.5 ns, 0.3 % of the time)."""
    return np.maximum(0.5e-9, 3e-3 * np.asarray(t_cross))


def swing_deviation(t_ref, v_ref, t, v):
    """Largest |v - v_ref| over the reference points, as a fraction of the reference swing.

    ``v`` is interpolated linearly onto ``t_ref``; both are (P,) or (P, N). A column whose
    reference is constant is measured against a zero swing: any deviation there is infinite.
    """
    v_ref = np.asarray(v_ref, dtype=float).reshape(len(t_ref), -1)
    v = np.asarray(v, dtype=float).reshape(len(t), -1)
    worst = 0.0
    for j in range(v_ref.shape[1]):
        dev = np.abs(np.interp(t_ref, t, v[:, j]) - v_ref[:, j]).max()
        swing = np.ptp(v_ref[:, j])
        if dev > 0:
            worst = max(worst, float(dev / swing) if swing > 0 else np.inf)
    return worst


class Waves:
    """Time vector, node voltages by node name and branch currents by source name.

    Names are lower case without ``v(...)`` / ``i(...)``; ``vectors`` lists them as ngspice
    writes them.
    """

    def __init__(self, time, nodes, voltages, currents=None):
        self.time = np.asarray(time)
        self.nodes = list(nodes)
        self.voltages = np.asarray(voltages).reshape(len(self.time), len(self.nodes))
        self.currents = {k.lower(): np.asarray(v) for k, v in (currents or {}).items()}
        self._col = {n: k for k, n in enumerate(self.nodes)}

    @property
    def vectors(self):
        return [f"v({n})" for n in self.nodes] + [f"i({b})" for b in self.currents]

    def v(self, node):
        return self.voltages[:, self._col[node]]

    def select(self, nodes):
        """(P, len(nodes)) voltages of the named nodes."""
        return self.voltages[:, [self._col[n] for n in nodes]]

    @classmethod
    def from_raw(cls, path):
        names, data, _ = read_raw(path)
        cols = [k for k, n in enumerate(names) if n.lower().startswith("v(")]
        nodes = [names[k][2:-1].lower() for k in cols]
        currents = {}
        for k, n in enumerate(names):
            n = n.lower()
            if n.startswith("i(") and n.endswith(")"):
                currents[n[2:-1]] = data[:, k]
            elif n.endswith("#branch"):
                currents[n[:-len("#branch")]] = data[:, k]
            elif k > 0 and not n.startswith("v("):
                raise ValueError(f"{path}: vector {n!r} is neither a voltage nor a current")
        return cls(data[:, 0], nodes, data[:, cols], currents)

    @classmethod
    def from_result(cls, sim, res):
        return cls(res.time, sim.nodes, res.voltages,
                   {b: res.i(b) for b in sim.system.branch_names})


def time_deviation(t_ref, t):
    """Largest |t - t_ref| / |t_ref| point by point (0 at t_ref = t = 0); inf if counts differ."""
    t_ref, t = np.asarray(t_ref, dtype=float), np.asarray(t, dtype=float)
    if t_ref.shape != t.shape:
        return np.inf
    dev = np.abs(t - t_ref)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(dev == 0, 0.0, dev / np.abs(t_ref))
    return float(rel.max()) if rel.size else 0.0


def compare(ref, got, level=LEVEL):
    """Figures of ``got`` against ``ref`` (both Waves), every vector ``ref`` holds.

    Returns a dict: ``points`` (ref, got); ``missing`` (vectors of ref absent from got);
    ``time`` (``time_deviation``); ``swing`` and ``current`` (worst voltage and current
    deviation, fraction of each vector's swing, over the vectors both hold); ``branches``
    (currents compared); ``crossed``
    (nodes crossing ``level`` in ref); ``mismatch`` (nodes crossing in one only);
    ``worst_cross`` (s); ``worst_ratio`` (worst crossing / the project's crossing tolerance).
    """
    missing = [f"v({n})" for n in ref.nodes if n not in got._col]
    missing += [f"i({b})" for b in ref.currents if b not in got.currents]
    nodes = [n for n in ref.nodes if n in got._col]
    branches = [b for b in ref.currents if b in got.currents]
    cr = crossing_times(ref.time, ref.select(nodes), level)
    cg = crossing_times(got.time, got.select(nodes), level)
    both = np.isfinite(cr) & np.isfinite(cg)
    dev = np.abs(cr - cg)[both]
    ratio = dev / crossing_tolerance(cr[both])

    def stack(w):
        return np.column_stack([w.currents[b] for b in branches]) if branches else None

    return {
        "points": (len(ref.time), len(got.time)),
        "missing": missing,
        "time": time_deviation(ref.time, got.time),
        "swing": swing_deviation(ref.time, ref.select(nodes), got.time, got.select(nodes)),
        "current": (swing_deviation(ref.time, stack(ref), got.time, stack(got))
                    if branches else 0.0),
        "branches": len(branches),
        "crossed": int(np.isfinite(cr).sum()),
        "mismatch": [n for n, a, b in zip(nodes, np.isfinite(cr), np.isfinite(cg)) if a != b],
        "worst_cross": float(dev.max()) if dev.size else 0.0,
        "worst_ratio": float(ratio.max()) if ratio.size else 0.0,
    }


def run_ngspice(exe, netlist, raw, timeout=600):
    """Run ``exe -b -r raw netlist``; return the completed process (raises on failure)."""
    netlist, raw = Path(netlist), Path(raw)
    p = subprocess.run([str(exe), "-b", "-r", str(raw.resolve()), str(netlist.resolve())],
                       capture_output=True, text=True, timeout=timeout, cwd=netlist.parent)
    if p.returncode != 0 or not raw.exists():
        raise RuntimeError(f"ngspice failed on {netlist} (exit {p.returncode}):\n"
                           + p.stdout[-1500:] + p.stderr[-1500:])
    return p


@dataclass(frozen=True)
class Achieved:
    """Worst deviations of the engine from the stored ngspice 39 output of one case.

    ``time``: relative, point by point (``time_deviation``); ``swing``, ``current``: fraction
    of each vector's swing; ``cross``: seconds (cells only). Printed by the test session's
    summary (``pytest tests/mna/test_reference.py``); re-measure there after an engine change.
    """

    time: float
    swing: float
    current: float = 0.0
    cross: float = 0.0


#: Measured on the stored cases, rounded up to two digits (Python 3.11.7, numpy, scipy SuperLU).
ACHIEVED = {
    "rc_pulse_be": Achieved(time=2.9e-11, swing=9.8e-14, current=4.6e-14),
    "rc_pulse_trap": Achieved(time=0.0, swing=3.7e-15, current=1.8e-15),
    "rc_ladder_be": Achieved(time=4.0e-10, swing=3.3e-12, current=1.9e-12),
    "rc_ladder_trap": Achieved(time=1.4e-16, swing=1.1e-14, current=1.2e-15),
    "chain40_be": Achieved(time=3.2e-12, swing=1.5e-09, cross=2.5e-17),
    "chain40_trap": Achieved(time=0.0, swing=8.1e-10, cross=1.4e-17),
    "grid9_be": Achieved(time=4.4e-12, swing=3.0e-10, cross=4.0e-18),
    "grid9_trap": Achieved(time=0.0, swing=2.8e-10, cross=3.9e-18),
    "diode_jump": Achieved(time=0.0, swing=5.9e-14, current=1.2e-13),
    "pwl_corners": Achieved(time=0.0, swing=4.6e-15, current=6.2e-16),
    "sin_exp": Achieved(time=0.0, swing=1.1e-14, current=3.0e-15),
    "osc_be": Achieved(time=1.9e-14, swing=2.0e-11, current=1.5e-11),
    "power_law_trap": Achieved(time=0.0, swing=2.1e-15, current=2.2e-15),
    "reader_forms": Achieved(time=2.9e-16, swing=1.1e-15, current=5.0e-16),
    "osc_trap": Achieved(time=0.0, swing=6.2e-10, current=4.7e-10),
    "mos_ring_trap": Achieved(time=6.6e-16, swing=8.9e-14, current=1.3e-13),
}
#: Each tolerance is MARGIN times the achieved deviation ...
MARGIN = 10.0
#: ... but never tighter than these floors: EXACT_TIME (relative) is what "the same time
#: points" means; the others are a few units in the last place of the quantity.
EXACT_TIME, FLOOR_SWING, FLOOR_CROSS = 1e-12, 1e-15, 1e-18


def tolerances(name):
    """Tolerances of case ``name``: an Achieved of the limits ``check_faithful`` applies."""
    a = ACHIEVED[name]
    return Achieved(time=max(MARGIN * a.time, EXACT_TIME),
                    swing=max(MARGIN * a.swing, FLOOR_SWING),
                    current=max(MARGIN * a.current, FLOOR_SWING),
                    cross=max(MARGIN * a.cross, FLOOR_CROSS))


def check_faithful(name, kind, ref, got):
    """Assert ``got`` reproduces ngspice's ``ref`` for reference case ``name``; return figures.

    Every vector ngspice wrote must be in ``got``; the accepted points must be as many, each
    time within ``tolerances(name).time`` relative; every node voltage and every branch
    current within its tolerance of its own swing. ``kind`` "cells" adds: every node crossing
    1.2 V in one run crosses in the other, within ``tolerances(name).cross`` seconds.
    """
    tol = tolerances(name)
    r = compare(ref, got)
    assert not r["missing"], f"vectors ngspice wrote are missing: {r['missing'][:5]}"
    n_ref, n_got = r["points"]
    assert n_got == n_ref, f"accepted points {n_got} vs ngspice {n_ref}"
    assert r["time"] <= tol.time, f"time points off by {r['time']:.3g} relative (> {tol.time:.1g})"
    assert r["swing"] <= tol.swing, (
        f"voltages off by {r['swing']:.3g} of the swing (> {tol.swing:.1g})")
    assert r["current"] <= tol.current, (
        f"currents off by {r['current']:.3g} of the swing (> {tol.current:.1g})")
    if kind == "cells":
        assert not r["mismatch"], f"crossing in one run only: {r['mismatch'][:5]}"
        assert r["crossed"] > 0, "no cell crossed 1.2 V in the reference"
        assert r["worst_cross"] <= tol.cross, (
            f"worst crossing off by {r['worst_cross']:.3g} s (> {tol.cross:.1g} s)")
    return r
