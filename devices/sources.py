"""Independent sources as one group: DC levels in an array, PULSE/PWL waves evaluated per source.

Waveform semantics follow ngspice: PULSE with TR or TF = 0 uses TSTEP, PW or PER = 0 uses
TSTOP; PWL holds its first value before the first time and its last value after the end.
Every wave corner is a breakpoint for the step control.
"""

import math

import numpy as np

from cnnpath.netlist.model import Pulse, Pwl


def pulse_value(p, t, tstep, tstop):
    """Value of ``PULSE`` p at time t."""
    tr = p.tr if p.tr != 0.0 else tstep
    tf = p.tf if p.tf != 0.0 else tstep
    pw = p.pw if p.pw != 0.0 else tstop
    per = p.per if p.per != 0.0 else tstop
    time = t - p.td
    if time > per:
        k = math.floor(time / per)
        if p.np is not None and k >= p.np:
            return p.v1
        time -= per * k
    if time <= 0 or time >= tr + pw + tf:
        return p.v1
    if tr <= time <= tr + pw:
        return p.v2
    if time < tr:
        return p.v1 + (p.v2 - p.v1) * time / tr
    return p.v2 + (p.v1 - p.v2) * (time - tr - pw) / tf


def pwl_value(w, t):
    """Value of ``PWL`` w at time t (held beyond the ends)."""
    pts = w.points
    if t <= pts[0][0]:
        return pts[0][1]
    if t >= pts[-1][0]:
        return pts[-1][1]
    lo, hi = 0, len(pts) - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if pts[mid][0] <= t:
            lo = mid
        else:
            hi = mid
    (t0, v0), (t1, v1) = pts[lo], pts[hi]
    return v0 + (v1 - v0) * (t - t0) / (t1 - t0)


def wave_breakpoints(wave, tstep, tstop, limit=1_000_000):
    """Corner times of a wave in (0, tstop]."""
    if isinstance(wave, Pwl):
        return [t for t, _ in wave.points if 0.0 < t <= tstop]
    if isinstance(wave, Pulse):
        tr = wave.tr if wave.tr != 0.0 else tstep
        tf = wave.tf if wave.tf != 0.0 else tstep
        pw = wave.pw if wave.pw != 0.0 else tstop
        per = wave.per if wave.per != 0.0 else tstop
        out = []
        k = 0
        while len(out) < limit:
            if wave.np is not None and k >= wave.np:
                break
            base = wave.td + k * per
            if base > tstop:
                break
            for c in (base, base + tr, base + tr + pw, base + tr + pw + tf):
                if 0.0 < c <= tstop:
                    out.append(c)
            k += 1
        return out
    return []


class SourceGroup:
    """Independent I or V sources: ``dc`` array plus optional waves (index -> wave)."""

    def __init__(self, names, pos, neg, dc, waves):
        self.names = list(names)
        self.pos = np.asarray(pos, dtype=np.int64)
        self.neg = np.asarray(neg, dtype=np.int64)
        self.dc = np.asarray(dc, dtype=float)
        self.waves = {i: w for i, w in enumerate(waves) if w is not None}
        self.index = {n: i for i, n in enumerate(self.names)}
        self.tstep = 0.0
        self.tstop = 0.0

    def __len__(self):
        return len(self.names)

    def configure(self, tstep, tstop):
        """Set TSTEP/TSTOP, which PULSE defaults depend on."""
        self.tstep, self.tstop = tstep, tstop

    def values(self, t, scale=1.0):
        """Source values at time t (``t=None``: DC operating point, waves at t=0)."""
        v = self.dc.copy()
        tt = 0.0 if t is None else t
        for i, w in self.waves.items():
            if isinstance(w, Pulse):
                v[i] = pulse_value(w, tt, self.tstep, self.tstop)
            else:
                v[i] = pwl_value(w, tt)
        return v * scale if scale != 1.0 else v

    def wave_values(self, t):
        """Values at time t of the sources that have waves, in ``self.waves`` order."""
        tt = 0.0 if t is None else t
        out = []
        for i in self.waves:
            w = self.waves[i]
            out.append(pulse_value(w, tt, self.tstep, self.tstop) if isinstance(w, Pulse)
                       else pwl_value(w, tt))
        return out

    def breakpoints(self):
        out = []
        for w in self.waves.values():
            out.extend(wave_breakpoints(w, self.tstep, self.tstop))
        return out
