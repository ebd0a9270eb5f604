"""Independent sources as one group: DC levels in an array, PULSE/PWL/SIN/EXP waves per source.

Values and breakpoints follow ngspice 39 (vsrcload.c, isrcload.c, vsrcacct.c, isrcacct.c), in
its default compatibility mode, operation for operation:

* PULSE: TR or TF = 0 means TSTEP, PW or PER = 0 means TSTOP; an 8th value NP > 0 ends the
  train after NP periods (V1 from then on).
* PWL holds its first value before the first time and its last value after the end.
* SIN(VO VA FREQ TD THETA PHASE): FREQ = 0 means 1/TSTOP; VO + VA sin(PHASE) until TD.
* EXP(V1 V2 TD1 TAU1 TD2 TAU2): TD1, TAU1, TAU2 = 0 mean TSTEP, TD2 = 0 means TD1 + TSTEP.

Breakpoints are not a list made up front: ngspice's accept routine, called at every accepted
time, asks for the next PULSE or PWL corner only when the step was cut to land on a breakpoint
(``SourceGroup.accept``; docs/engine.md). SIN and EXP ask for none.
"""

import bisect
import math
import struct
import numpy as np

from cnnpath.netlist.blocks import NameIndex, as_names

from cnnpath.netlist.model import Exp, Pulse, Pwl, Sin

SAMETIME = 1e-7
"""ngspice's TIMETOL: PULSE times within SAMETIME * PW of a corner count as that corner."""


def almost_equal_ulps(a, b, max_ulps):
    """ngspice's AlmostEqualUlps: a and b at most ``max_ulps`` doubles apart."""
    if a == b:
        return True
    ia, ib = struct.unpack("<2q", struct.pack("<2d", a, b))
    if ia < 0:
        ia = -(1 << 63) - ia
    if ib < 0:
        ib = -(1 << 63) - ib
    return abs(ia - ib) <= max_ulps


def pulse_times(p, tstep, tstop):
    """(TD, TR, TF, PW, PER) of PULSE p with ngspice's defaults for the zeros."""
    return (p.td, p.tr if p.tr != 0.0 else tstep, p.tf if p.tf != 0.0 else tstep,
            p.pw if p.pw != 0.0 else tstop, p.per if p.per != 0.0 else tstop)


def pulse_value(p, t, tstep, tstop):
    """Value of ``PULSE`` p at time t."""
    td, tr, tf, pw, per = pulse_times(p, tstep, tstop)
    time = t - td
    if p.np is not None and p.np > 0.0 and time > p.np * per:
        return p.v1
    if time > per:
        time -= per * math.floor(time / per)
    if time <= 0 or time >= tr + pw + tf:
        return p.v1
    if tr <= time <= tr + pw:
        return p.v2
    if time < tr:
        return p.v1 + (p.v2 - p.v1) * time / tr
    return p.v2 + (p.v1 - p.v2) * (time - (tr + pw)) / tf


def pulse_break(p, t, tstep, tstop):
    """The corner ngspice's accept routine asks for at time t (reached by a breakpoint
    step), or None: it recognises the corner t is on, within SAMETIME * PW."""
    td, tr, tf, pw, per = pulse_times(p, tstep, tstop)
    time = t - td
    if p.np is not None and p.np > 0.0 and time > p.np * per:
        return None
    base = 0.0
    if time >= per:
        base = per * math.floor(time / per)
        time -= base
    tol = SAMETIME * pw
    if time <= 0.0 or time >= tr + pw + tf:
        if abs(time) <= tol:
            return base + tr + td
        if abs(tr + pw + tf - time) <= tol:
            return base + per + td
        if time == -td:
            return base + td
        if abs(per - time) <= tol:
            return base + td + tr + per
    elif tr <= time <= tr + pw:
        if abs(time - tr) <= tol:
            return base + td + tr + pw
        if abs(tr + pw - time) <= tol:
            return base + td + tr + pw + tf
    elif 0 < time < tr:
        if abs(time) <= tol:
            return base + td + tr
        if abs(time - tr) <= tol:
            return base + td + tr + pw
    else:
        if abs(time - (tr + pw)) <= tol:
            return base + td + tr + pw + tf
        if abs(time - (tr + pw + tf)) <= tol:
            return base + td + per
    return None


def pwl_value(w, t, ulps=0):
    """Value of ``PWL`` w at time t (held beyond the ends). A time within ``ulps`` doubles
    of the corner before it takes that corner's value (ngspice: 3 for V sources, exactly
    equal for I sources); one just below a corner is interpolated, as in ngspice."""
    pts = w.points
    if t < pts[0][0]:
        return pts[0][1]
    k = bisect.bisect_right(w.times, t) - 1  # the last corner at or before t
    if k >= len(pts) - 1:
        return pts[-1][1]
    (t0, v0), (t1, v1) = pts[k], pts[k + 1]
    if almost_equal_ulps(t0, t, ulps):
        return v0
    return v0 + ((t - t0) / (t1 - t0)) * (v1 - v0)


def pwl_break(w, t):
    """The corner ngspice's accept routine asks for at time t (reached by a breakpoint
    step): the first corner while t is before it, else the one after the corner t is on
    (within 3 doubles); None otherwise."""
    times = w.times
    if t < times[0]:
        return times[0]
    k = bisect.bisect_left(times, t)
    for i in (k - 1, k, k + 1):
        if 0 <= i < len(times) - 1 and almost_equal_ulps(times[i], t, 3):
            return times[i + 1]
    return None


def sin_value(s, t, tstop):
    """Value of ``SIN`` s at time t."""
    phase = s.phase * math.pi / 180.0
    time = t - s.td
    if time <= 0:
        return s.vo + s.va * math.sin(phase)
    freq = s.freq if s.freq != 0.0 else 1 / tstop
    return s.vo + s.va * math.sin(freq * time * 2.0 * math.pi + phase) * math.exp(-time * s.theta)


def exp_value(e, t, tstep):
    """Value of ``EXP`` e at time t."""
    td1 = e.td1 if e.td1 != 0.0 else tstep
    tau1 = e.tau1 if e.tau1 != 0.0 else tstep
    td2 = e.td2 if e.td2 != 0.0 else td1 + tstep
    tau2 = e.tau2 if e.tau2 != 0.0 else tstep
    if t <= td1:
        return e.v1
    rise = e.v1 + (e.v2 - e.v1) * (1 - math.exp(-(t - td1) / tau1))
    if t <= td2:
        return rise
    return rise + (e.v1 - e.v2) * (1 - math.exp(-(t - td2) / tau2))


def wave_value(w, t, tstep, tstop, pwl_ulps=0):
    """Value of any wave at time t."""
    if isinstance(w, Pulse):
        return pulse_value(w, t, tstep, tstop)
    if isinstance(w, Pwl):
        return pwl_value(w, t, pwl_ulps)
    if isinstance(w, Sin):
        return sin_value(w, t, tstop)
    return exp_value(w, t, tstep)


def wave_break(w, t, tstep, tstop):
    """The breakpoint a wave asks for at an accepted time t reached by a breakpoint step."""
    if isinstance(w, Pulse):
        return pulse_break(w, t, tstep, tstop)
    if isinstance(w, Pwl):
        return pwl_break(w, t)
    return None


class SourceGroup:
    """Independent I or V sources: ``dc`` array plus optional waves (index -> wave; given
    as a list with None for none, or as that dict).

    ``kind`` "V" or "I": ngspice matches a PWL corner within 3 doubles for V sources and
    exactly for I sources.
    """

    def __init__(self, names, pos, neg, dc, waves, kind="V"):
        self.names = as_names(names)
        self.pos = np.asarray(pos, dtype=np.int64)
        self.neg = np.asarray(neg, dtype=np.int64)
        self.dc = np.asarray(dc, dtype=float)
        self.version = 0  # raised by every change of ``dc`` (``Simulator.set_source``, ``set_dc``)
        self.waves = (dict(waves) if isinstance(waves, dict)
                      else {i: w for i, w in enumerate(waves) if w is not None})
        self.index = NameIndex(self.names)
        self.pwl_ulps = 3 if kind == "V" else 0
        self.tstep = 0.0
        self.tstop = 0.0

    def __len__(self):
        return len(self.names)

    def configure(self, tstep, tstop):
        """Set TSTEP/TSTOP, which the wave defaults depend on."""
        self.tstep, self.tstop = tstep, tstop

    def values(self, t, scale=1.0):
        """Source values at time t (``t=None``: DC operating point, waves at t=0)."""
        v = self.dc.copy()
        if self.waves:
            v[list(self.waves)] = self.wave_values(t)
        return v * scale if scale != 1.0 else v

    def wave_values(self, t):
        """Values at time t of the sources that have waves, in ``self.waves`` order."""
        tt = 0.0 if t is None else t
        a, b, u = self.tstep, self.tstop, self.pwl_ulps
        return [wave_value(w, tt, a, b, u) for w in self.waves.values()]

    def accept(self, t):
        """Breakpoints the sources ask for at an accepted time t that a step cut to a
        breakpoint reached (or t = 0), in ngspice's order (newest instance first)."""
        out = []
        for i in sorted(self.waves, reverse=True):
            x = wave_break(self.waves[i], t, self.tstep, self.tstop)
            if x is not None:
                out.append(x)
        return out
