"""DC operating point: Newton, then gmin stepping, then source stepping (as ngspice's CKTop)."""

import numpy as np

from cnnpath.netlist.errors import SimulationError

from .linsolve import LinearSolver
from .newton import NewtonFailure, Tolerances, newton

IC_HOLD = 1e10  # conductance that holds a .ic node during the operating point (ngspice)


def operating_point(system, options, ic=None, x0=None):
    """Solve the DC operating point; ``ic`` maps node index -> held voltage (.ic without uic)."""
    tol = Tolerances(system, options.reltol, options.vntol, options.abstol)
    solver = LinearSolver(system)
    n = system.n
    hold = np.zeros(n)
    hold_rhs = np.zeros(n)
    for k, v in (ic or {}).items():
        hold[k] = IC_HOLD
        hold_rhs[k] = IC_HOLD * v
    x = np.zeros(n) if x0 is None else np.asarray(x0, float).copy()
    stats = {"newton_iterations": 0}

    def attempt(x_start, extra, scale, init=None):
        b = system.source_vector(None, scale) + hold_rhs
        diag = hold + extra
        return newton(system, solver, tol, x_start, 0.0, np.zeros(n), b,
                      max_iter=options.itl1, extra_diag=diag, stats=stats, dc=True,
                      init=init)[0]

    try:  # MOSFETs start from their junction guess (ngspice's MODEINITJCT)
        return attempt(x, 0.0, 1.0, ("jct",))
    except NewtonFailure as e:
        culprit = e.culprit
    # gmin stepping: a large conductance to ground on every unknown, reduced decade by decade
    try:
        xg = x
        g = 1e-2
        while g > options.gmin:
            xg = attempt(xg, np.where(system.is_voltage, g, 0.0), 1.0)
            g /= 10.0
        return attempt(xg, 0.0, 1.0)
    except NewtonFailure:
        pass
    # source stepping: ramp every independent source from 0 to its value
    try:
        xs = np.zeros(n)
        step, s = 0.1, 0.0
        while s < 1.0:
            nxt = min(1.0, s + step)
            try:
                xs = attempt(xs, 0.0, nxt)
                s = nxt
                step = min(step * 2.0, 0.5)
            except NewtonFailure:
                step /= 4.0
                if step < 1e-4:
                    raise
        return xs
    except NewtonFailure as e:
        culprit = culprit or e.culprit  # the first is at the full sources
        where = culprit or f"trouble node {system.unknown_name(e.worst)}"
        raise SimulationError(
            f"no convergence in the DC operating point (gmin and source stepping failed); "
            f"{where}") from None
