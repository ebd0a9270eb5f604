"""Integration formulas as coefficient sets, and the charge-based truncation error (LTE).

Backward Euler (gear order 1 / trap order 1): ccap = (q - q1)/h.
Trapezoidal order 2: ccap = (2/h)(q - q1) - ccap1.
The LTE estimate follows ngspice's CKTterr: divided differences of the capacitor charges.
"""

import numpy as np

TRAP_COEFF = (0.5, 0.08333333333)
GEAR_COEFF = (0.5, 0.2222222222, 0.1363636364, 0.096, 0.07299270073, 0.05830903790)


def coefficients(method, order, h):
    """(ag0, ag1): ccap = ag0*(q - q1) + ag1*ccap1 ... see ``cap_current``."""
    if method == "trap" and order == 2:
        return 2.0 / h, 1.0
    return 1.0 / h, 0.0


def cap_current(method, order, ag0, ag1, q, q1, ccap1):
    """Capacitor currents for charges q given the previous charge and current."""
    if method == "trap" and order == 2:
        return ag0 * (q - q1) - ag1 * ccap1
    return ag0 * (q - q1)


def truncation_step(method, order, qs, ccap0, ccap1, deltas, reltol, abstol, chgtol, trtol):
    """Largest step the LTE of every capacitor allows (ngspice CKTterr, minimised).

    ``qs``: charges at the newest order+2 points, newest first; ``deltas``: the last
    order+1 step sizes, newest first.
    """
    volttol = abstol + reltol * np.maximum(np.abs(ccap0), np.abs(ccap1))
    chargetol = np.maximum(np.abs(qs[0]), np.abs(qs[1]))
    chargetol = reltol * np.maximum(chargetol, chgtol) / deltas[0]
    tol = np.maximum(volttol, chargetol)
    diff = [q for q in qs[: order + 2]]
    dt = list(deltas[: order + 1])
    j = order
    while True:
        for i in range(j + 1):
            diff[i] = (diff[i] - diff[i + 1]) / dt[i]
        j -= 1
        if j < 0:
            break
        for i in range(j + 1):
            dt[i] = dt[i + 1] + deltas[i]
    factor = TRAP_COEFF[order - 1] if method == "trap" else GEAR_COEFF[order - 1]
    dd = np.abs(diff[0])
    denom = np.maximum(abstol, factor * dd)
    dels = trtol * tol / denom
    if len(dels) == 0:
        return np.inf, -1
    k = int(np.argmin(dels))
    d = dels[k]
    if order == 2:
        d = np.sqrt(d)
    elif order > 2:
        d = np.exp(np.log(d) / order)
    return float(d), k
