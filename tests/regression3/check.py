"""The pass criterion of the third round, on two ``waveforms.Waves`` (ngspice's, cnnpath's).

Every vector ngspice writes is there; each waveform within 0.5 % of its swing (``SWING``);
each crossing of a vector's mid-swing level within max(0.3 % of its time, 1e-4 TSTOP). A
vector whose ngspice swing is below ``FLOOR`` (1 uV, 1 nA: ngspice's own vntol and far
above its abstol) is held to 0.5 % of the floor, and has no crossings to compare.
"""

import numpy as np

SWING, CROSS_REL, CROSS_TSTOP = 5e-3, 3e-3, 1e-4
REPORT = []
"""Rows (case, waveform figure, crossing figure, note) the test session prints at its end;
a figure is the worst deviation over the allowed one (1: at the limit)."""
FLOOR = {"v": 1e-6, "i": 1e-9}


def vectors(w):
    """name -> samples of every vector of ``w`` (``v(node)``, ``i(source)``)."""
    out = {f"v({n})": w.voltages[:, k] for k, n in enumerate(w.nodes)}
    out.update({f"i({b})": v for b, v in w.currents.items()})
    return out


def crossings(t, v, level):
    """Times at which ``v`` crosses ``level`` (linear inside the step), both directions."""
    d = v - level
    k = np.flatnonzero((d[:-1] < 0) != (d[1:] < 0))
    return t[k] + (-d[k]) / (d[k + 1] - d[k]) * (t[k + 1] - t[k])


def figures(ref, got, tstop):
    """Worst figures of ``got`` against ``ref`` over every vector ngspice wrote: a dict of
    missing vectors, ``swing`` (worst deviation / allowed), ``cross`` (worst crossing shift /
    allowed), ``count`` (vectors whose number of crossings differs), and where each is."""
    rv, gv = vectors(ref), vectors(got)
    out = {"missing": [n for n in rv if n not in gv], "swing": 0.0, "cross": 0.0, "count": [],
           "where": {}, "vectors": len(rv)}
    for name, a in rv.items():
        if name not in gv:
            continue
        b = np.interp(ref.time, got.time, gv[name])
        span = float(np.ptp(a))
        floor = FLOOR[name[0]]
        r = float(np.abs(b - a).max()) / (SWING * max(span, floor))
        if r > out["swing"]:
            out["swing"], out["where"]["swing"] = r, name
        if span < 100 * floor:
            continue
        level = 0.5 * (a.max() + a.min())
        ca, cb = crossings(ref.time, a, level), crossings(got.time, gv[name], level)
        if len(ca) != len(cb):
            out["count"].append(name)
            continue
        if len(ca):
            allowed = np.maximum(CROSS_REL * ca, CROSS_TSTOP * tstop)
            r = float((np.abs(cb - ca) / allowed).max())
            if r > out["cross"]:
                out["cross"], out["where"]["cross"] = r, name
    return out


def failures(f):
    """The criterion's failures in figures ``f`` (empty: the case passes)."""
    bad = []
    if f["missing"]:
        bad.append(f"{len(f['missing'])} vectors missing, e.g. {f['missing'][:3]}")
    if f["swing"] > 1:
        bad.append(f"{f['where']['swing']} off by {f['swing']:.3g} x 0.5 % of its swing")
    if f["count"]:
        bad.append(f"crossings counted differently on {f['count'][:3]}")
    if f["cross"] > 1:
        bad.append(f"{f['where']['cross']} crosses {f['cross']:.3g} x its tolerance away")
    return bad
