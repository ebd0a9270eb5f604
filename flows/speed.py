"""Trigger-wave speed with the circuit engine: t_p, c_p = 1/t_p, and the pinning coupling.

A straight front in the 2D array is a 1D chain (rows identical, lateral couplings idle), so the
measurement circuit is a chain of ``N_CELLS`` cells: C_I, the bias I_B and J(v) as a PWL
B-source per cell, 1/G resistors between neighbours, every cell starting at V_L (``uic``) and
cell 0 held high by a DC stimulus current. t_p is the mean interval between the V_W crossings
of cells ``FIRST``..``LAST``, far from the stimulus and the open end (the chain geometry and
stimulus are the reference integrator's, ``devices/chain.py``).

Step convergence: trapezoidal integration with TMAX = ``TSTEP`` (0.1 ns); halving it changes
t_p by far less than 0.5 % (measured in docs/cell-model.md).
"""

import numpy as np

from devices.chain import FIRST, LAST, N_CELLS, STIM
from netlist.errors import CnnpathError
from netlist.model import Circuit, Element

TSTEP = 0.1e-9  # s, TMAX of the measurement
METHODS = ("trap", "gear")  # gear = maxord 1: backward Euler
T_PER_CELL = 400e-9  # s, time allowed per cell before a wave counts as failed


def chain_circuit(params, ib, n_cells=N_CELLS, g=None, stim=STIM):
    """The measurement chain as a netlist.model.Circuit with ``.ic`` at V_L(ib)."""
    eq = params.equilibria(ib)
    if len(eq) != 3:
        raise CnnpathError(f"the cell is not bistable at I_B = {ib:g} A: no wave to measure")
    g = params.g if g is None else g
    points = tuple(zip(params.j_v, params.j_i))
    els = []
    for i in range(n_cells):
        n = f"n{i}"
        els += [Element(f"c{i}", "C", (n, "0"), params.c_i),
                Element(f"ib{i}", "I", ("0", n), ib),
                Element(f"bj{i}", "B", (n, "0"), expr=("pwl", ("v", n), points), btype="I")]
        if i + 1 < n_cells:
            els.append(Element(f"r{i}", "R", (n, f"n{i + 1}"), 1.0 / g))
    els.append(Element("istim", "I", ("0", "n0"), stim))
    return Circuit(title=f"trigger-wave chain, I_B = {ib:g} A", elements=tuple(els),
                   ic={f"n{i}": eq[0] for i in range(n_cells)})


def _front(params, ib, g=None, method="trap", tstep=TSTEP, n_cells=N_CELLS, last=LAST):
    """Crossing times of V_W per cell (nan: not reached), engine statistics."""
    from mna import Simulator

    if method not in METHODS:
        raise CnnpathError(f"unknown method {method!r} (choose from {', '.join(METHODS)})")
    sim = Simulator(chain_circuit(params, ib, n_cells, g))
    k_last = sim.node_index(f"n{last + 1}")
    vw = params.vw
    opts = {"method": method, "maxord": 2 if method == "trap" else 1}
    res = sim.tran(tstep, T_PER_CELL * n_cells, tmax=tstep, uic=True, options=opts,
                   record=False, crossing_level=vw, stop=lambda t, v: v[k_last] > vw)
    idx = [sim.node_index(f"n{i}") for i in range(n_cells)]
    return np.asarray(res.crossings)[idx], res.stats


def measure_tp(params, ib, g=None, method="trap", tstep=TSTEP):
    """t_p (s) at bias ``ib`` with the engine; nan when the wave does not reach the far cells."""
    cross, _ = _front(params, ib, g, method, tstep)
    return float((cross[LAST] - cross[FIRST]) / (LAST - FIRST))


def propagates(params, ib, g, n_cells=12):
    """True when a front launched at cell 0 reaches cell ``n_cells - 3`` with coupling ``g``."""
    cross, _ = _front(params, ib, g, tstep=1e-9, n_cells=n_cells, last=n_cells - 3)
    return bool(np.isfinite(cross[n_cells - 3]))


def pinning_coupling(params, ib, rtol=1e-3, progress=None):
    """Coupling conductance (S) below which the wave fails at ``ib`` (bisection on G).

    The bracket starts at [G/64, G]; raises CnnpathError if the wave fails even at G.
    """
    hi = params.g
    if not propagates(params, ib, hi):
        raise CnnpathError(f"the wave does not propagate at I_B = {ib:g} A even at G = {hi:g} S")
    lo = hi / 64
    if propagates(params, ib, lo):
        return lo
    steps = int(np.ceil(np.log2(np.log(hi / lo) / np.log1p(rtol))))
    for k in range(steps):
        mid = np.sqrt(lo * hi)
        if propagates(params, ib, mid):
            hi = mid
        else:
            lo = mid
        if progress is not None:
            progress(k + 1, steps)
    return float(hi)
