"""DC operating point in ngspice 39's order (CKTop): Newton, gmin stepping, source stepping,
then the transient operating point (optran); and the DC rest next to a given state by Newton
with relaxation sweeps only (``rest_point``)."""

import warnings
from dataclasses import replace

import numpy as np

from cnnpath.netlist.errors import CnnpathWarning, SimulationError

from . import accel
from .linsolve import LinearSolver
from .newton import NewtonFailure, Tolerances, newton

IC_HOLD = 1e10  # conductance that holds a .ic node during the operating point (ngspice)


class _Singular(NewtonFailure):
    """The Jacobian was singular (a node without a DC path, a loop of voltage sources)."""


def operating_point(system, options, ic=None, x0=None, optran=None):
    """Solve the DC operating point; ``ic`` maps node index -> held voltage (.ic without uic).

    ``options`` (``TranOptions``): ``noopiter`` skips the first Newton, ``gminsteps`` and
    ``srcsteps`` 0 skip gmin and source stepping. ``optran(gmin)``, given, is tried last and
    returns the state a transient at the sources' t = 0 values reaches, with ``gmin`` from
    every node to ground. Each failed stage and the first singular matrix give one warning
    line, as ngspice prints them, once a later stage succeeds; else one error."""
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
    singular = []  # the first singular matrix's message (warned once)
    notes = []  # warning lines, given when a later stage succeeds (a failure is one error)

    def done(x_op):
        for text in notes:
            warnings.warn(text, CnnpathWarning, stacklevel=3)
        return x_op

    def attempt(x_start, extra, scale, init=None, max_iter=None, counter=None):
        """Newton from ``x_start`` with ``extra`` on the diagonal and the sources times
        ``scale``; ``counter["iterations"]`` receives its iteration count."""
        b = system.source_vector(None, scale) + hold_rhs
        diag = hold + extra
        before = stats["newton_iterations"]
        try:
            with np.errstate(over="ignore", invalid="ignore"):  # a diverging try: its failure
                return newton(system, solver, tol, x_start, 0.0, np.zeros(n), b,
                              max_iter=max_iter or options.itl1, extra_diag=diag,
                              stats=stats, dc=True, init=init)[0]
        except SimulationError as e:
            if not str(e).startswith("singular matrix"):
                raise
            if not singular:
                singular.append(str(e))
                notes.append(str(e))
            raise _Singular(0) from None
        finally:
            if counter is not None:
                counter["iterations"] = stats["newton_iterations"] - before

    culprit = failure = None
    if not options.noopiter:
        try:  # MOSFETs start from their junction guess (ngspice's MODEINITJCT)
            return attempt(x, 0.0, 1.0, ("jct",))
        except NewtonFailure as e:
            culprit, failure = e.culprit, e
    if options.gminsteps >= 1:
        try:
            return done(_dynamic_gmin(attempt, system, options, n))
        except NewtonFailure as e:
            failure = failure or e
            notes.append("gmin stepping failed")
    if options.srcsteps >= 1:
        try:
            return done(_gillespie_src(attempt, system, options, n))
        except NewtonFailure as e:
            culprit, failure = culprit or e.culprit, failure or e  # the first: full sources
            notes.append("source stepping failed")
    if failure is None:
        where = "Newton, gmin and source stepping switched off"
    else:
        where = singular[0] if singular else \
            culprit or f"trouble node {system.unknown_name(failure.worst)}"
    stages = "gmin and source stepping"
    if optran is not None:
        notes.append("the operating point is the transient operating point (optran)")
        try:
            # ngspice 39's source stepping leaves gmin on every node for the transient op
            return done(optran(options.gmin if options.srcsteps >= 1 else 0.0))
        except SimulationError as e:
            stages = "gmin stepping, source stepping and transient op"
            where = where if str(e) == where else f"{where}; {e}"
    raise SimulationError(f"no convergence in the DC operating point ({stages} failed); "
                          f"{where}")


GMIN_FACTOR = 10.0  # ngspice's gminfactor
ITL2 = 50  # ngspice's itl2: the iteration limit of each gmin step


def _dynamic_gmin(attempt, system, options, n):
    """ngspice's dynamic gmin stepping: a conductance on every node from 1e-3 S down to
    ``gmin``, the factor widened after easy steps and narrowed after hard or failed ones,
    then a solve without it (NewtonFailure when stuck)."""
    nodes = np.asarray(system.is_voltage, bool)
    x = np.zeros(n)
    factor = GMIN_FACTOR
    old = 1e-2
    g = old / factor
    target = options.gmin
    init = ("jct",)  # the first step starts as the first Newton does (MODEINITJCT)
    counter = {}
    while True:
        try:
            x = attempt(x, np.where(nodes, g, 0.0), 1.0, init, ITL2, counter)
            init = None
        except NewtonFailure:
            if factor < 1.00005:
                break  # the last step failed: ngspice still tries the solve without gmin
            factor = np.sqrt(np.sqrt(factor))
            g = old / factor
            continue
        if g <= target:
            break
        if counter["iterations"] <= ITL2 // 4:
            factor = min(factor * np.sqrt(factor), GMIN_FACTOR)
        if counter["iterations"] > 3 * ITL2 // 4:
            factor = np.sqrt(factor)
        old = g
        if g < factor * target:
            factor = g / target
            g = target
        else:
            g /= factor
    return attempt(x, 0.0, 1.0)


def _gillespie_src(attempt, system, options, n):
    """ngspice's source stepping (``gillespie_src``): a solution with every source at 0 (by
    gmin steps from 1e10 gmin down to gmin if needed), then the sources raised from 0.1 %,
    the raise widened after easy steps, narrowed after hard ones and cut tenfold after a
    failed one, back from the last good solution (NewtonFailure when stuck)."""
    nodes = np.asarray(system.is_voltage, bool)
    init = ("jct",)
    counter = {}
    try:
        x = attempt(np.zeros(n), 0.0, 0.0, init, ITL2, counter)
    except NewtonFailure as e:
        x = e.x if e.x is not None and np.all(np.isfinite(e.x)) else np.zeros(n)
        g = options.gmin * 1e10
        for _ in range(11):  # a failed step ends the stepping (ngspice goes on from x)
            x = attempt(x, np.where(nodes, g, 0.0), 0.0, init, ITL2, counter)
            init = None
            g /= 10.0
    reached, rise = 0.0, 1e-3
    fact, good = rise, x
    while rise >= 1e-7 and reached < 1.0:
        try:
            x = attempt(good, 0.0, fact, init, ITL2, counter)
        except NewtonFailure:
            if fact - reached < 1e-8:
                break
            rise = min(rise / 10.0, 0.01)
            fact = reached
        else:
            reached, good = fact, x
            fact = reached + rise
            if counter["iterations"] <= ITL2 // 4:
                rise *= 1.5
            if counter["iterations"] > 3 * ITL2 // 4:
                rise *= 0.5
        init = None
        fact = min(fact, 1.0)
    if reached != 1.0:
        raise NewtonFailure(0, good)
    return good


# the DC Jacobian of a resting cell array is the coupling Laplacian plus each cell's own
# conductance (J's low segment): with 4 neighbours of 25 uS against 21.7 uS its row ratios
# reach 0.82, with 8 neighbours 0.87, past the transient's RHO_MAX (where an LU pays)
REST_RHO_MAX = 0.95


def rest_point(system, options, x0):
    """(x, stats) of the DC operating point by Newton from ``x0`` (ngspice's test at the
    tolerances of ``options``, ``TranOptions``; the sources at their DC values, capacitors
    open), every update solved to rounding by relaxation sweeps (``mna.dominant``, row
    ratios up to REST_RHO_MAX; the front and latent rows off): never an LU, so it scales
    with the unknowns. Newton's solution next to ``x0``: started at each cell's own rest,
    the coupled array's rest nearest it. ``stats``: ``newton_iterations``, ``sweeps``.
    Raises SimulationError when it does not converge (``NotDominant``: a Jacobian the
    sweeps cannot solve)."""
    n = system.n
    stats = {"newton_iterations": 0}
    with accel.using(replace(accel.current(), front=False, latent=False)):
        solver = LinearSolver(system, REST_RHO_MAX, factorise=False)
        tol = Tolerances(system, options.reltol, options.vntol, options.abstol)
        try:
            with np.errstate(over="ignore", invalid="ignore"):  # a diverging try: its failure
                x, _ = newton(system, solver, tol, np.asarray(x0, float), 0.0, np.zeros(n),
                              system.source_vector(None, 1.0), max_iter=options.itl1,
                              stats=stats, dc=True)
        except NewtonFailure as e:
            raise SimulationError(f"no convergence in the DC rest; trouble node "
                                  f"{system.unknown_name(e.worst)}") from None
    stats["sweeps"] = solver.dominant.sweeps
    return x, stats
