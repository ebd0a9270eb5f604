"""Waveform helpers shared by the engine tests, the reference regeneration and the benchmark.

Crossing times are interpolated linearly inside the step, as the engine's ``crossing_level``
does; ngspice output is compared with cnnpath's by node name.
"""

import subprocess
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

    ``v`` is interpolated linearly onto ``t_ref``; both are (P,) or (P, N).
    """
    v_ref = np.asarray(v_ref, dtype=float).reshape(len(t_ref), -1)
    v = np.asarray(v, dtype=float).reshape(len(t), -1)
    worst = 0.0
    for j in range(v_ref.shape[1]):
        swing = np.ptp(v_ref[:, j])
        if swing == 0:
            continue
        dev = np.abs(np.interp(t_ref, t, v[:, j]) - v_ref[:, j]).max() / swing
        worst = max(worst, float(dev))
    return worst


class Waves:
    """Time vector and node voltages by node name (lower case, no ``v(...)``)."""

    def __init__(self, time, nodes, voltages):
        self.time = np.asarray(time)
        self.nodes = list(nodes)
        self.voltages = np.asarray(voltages)
        self._col = {n: k for k, n in enumerate(self.nodes)}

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
        return cls(data[:, 0], nodes, data[:, cols])

    @classmethod
    def from_result(cls, sim, res):
        return cls(res.time, sim.nodes, res.voltages)


def compare(ref, got, nodes=None, level=LEVEL):
    """Crossing and swing figures of ``got`` against ``ref`` (both Waves) on shared nodes.

    Returns a dict: ``points`` (ref, got), ``crossed`` (nodes crossing in ref),
    ``mismatch`` (nodes crossing in one only), ``worst_cross`` (s), ``worst_ratio``
    (deviation / tolerance, <= 1 passes), ``swing`` (fraction of swing).
    """
    nodes = [n for n in (nodes or ref.nodes) if n in got._col]
    cr = crossing_times(ref.time, ref.select(nodes), level)
    cg = crossing_times(got.time, got.select(nodes), level)
    both = np.isfinite(cr) & np.isfinite(cg)
    dev = np.abs(cr - cg)[both]
    ratio = dev / crossing_tolerance(cr[both])
    return {
        "points": (len(ref.time), len(got.time)),
        "crossed": int(np.isfinite(cr).sum()),
        "mismatch": [n for n, a, b in zip(nodes, np.isfinite(cr), np.isfinite(cg)) if a != b],
        "worst_cross": float(dev.max()) if dev.size else 0.0,
        "worst_ratio": float(ratio.max()) if ratio.size else 0.0,
        "swing": swing_deviation(ref.time, ref.select(nodes), got.time, got.select(nodes)),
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


#: Linear waveforms must agree within this fraction of their swing.
SWING_TOL = 5e-3
#: Accepted-point counts must agree within this fraction.
POINTS_TOL = 0.03


def check_faithful(kind, ref, got):
    """Assert the project's tolerances for a reference case; return the ``compare`` figures.

    ``kind`` "linear": every node within SWING_TOL of its swing. ``kind`` "cells": every
    cell that crosses 1.2 V in one crosses in the other, within ``crossing_tolerance``.
    Both: accepted-point counts within POINTS_TOL.
    """
    r = compare(ref, got)
    n_ref, n_got = r["points"]
    assert abs(n_got - n_ref) <= POINTS_TOL * n_ref, f"accepted points {n_got} vs {n_ref}"
    if kind == "linear":
        assert r["swing"] <= SWING_TOL, f"off by {r['swing']:.3%} of the swing"
    else:
        assert not r["mismatch"], f"crossing in one run only: {r['mismatch'][:5]}"
        assert r["crossed"] > 0, "no cell crossed 1.2 V in the reference"
        assert r["worst_ratio"] <= 1.0, (
            f"worst crossing off by {r['worst_cross']:.3g} s ({r['worst_ratio']:.2f} x tolerance)")
    return r
