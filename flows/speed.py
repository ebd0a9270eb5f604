"""Trigger-wave speed with the circuit engine: t_p, c_p = 1/t_p, and the pinning coupling.

A straight front in the 2D array is a 1D chain (rows identical, lateral couplings idle), so the
measurement circuit is a chain (a one-row strip) of ``N_CELLS`` cells: C_I, the bias I_B and J(v) as a PWL
B-source per cell, 1/G resistors between neighbours, every cell starting at V_L (``uic``) and
cell 0 held high by a DC stimulus current. t_p is the mean interval between the V_W crossings
of cells ``FIRST``..``LAST``, far from the stimulus and the open end (the chain geometry and
stimulus are the reference integrator's, ``devices/chain.py``).

Step convergence: trapezoidal integration with TMAX = ``TSTEP`` (0.1 ns); halving it changes
t_p by far less than 0.5 % (measured in docs/cell-model.md).
"""

import numpy as np

from cnnpath.devices.chain import FIRST, LAST, N_CELLS, STIM
from cnnpath.netlist.errors import CnnpathError
from cnnpath.netlist.model import Circuit, Element
from cnnpath.netlist.terrain import table_key

TSTEP = 0.1e-9  # s, TMAX of the measurement
METHODS = ("trap", "gear")  # gear = maxord 1: backward Euler
T_PER_CELL = 400e-9  # s, time allowed per cell before a wave counts as failed


def strip_circuit(params, ib, rows=1, cols=N_CELLS, g=None, stim=STIM, gates=None):
    """A rows x cols strip of cells (nodes ``n<r>_<c>``) as a netlist.model.Circuit.

    Every cell has C_I, the bias and J(v) as a PWL B-source; 4-neighbours are joined by 1/G
    resistors, or with ``gates`` (a ``netlist.mos_gates.GateDesign``) by open NMOS pass gates
    sized for 1/G (``mh<r>_<c>``, ``mv<r>_<c>``); column 0 gets the DC stimulus ``stim`` in
    every row (a straight front; 0 for none); ``.ic`` puts every cell at V_L(ib).
    """
    eq = params.equilibria(ib)
    if len(eq) != 3:
        raise CnnpathError(f"the cell is not bistable at I_B = {ib:g} A: no wave to measure")
    r_c = 1.0 / (params.g if g is None else g)
    points = tuple(zip(params.j_v, params.j_i))
    els = []
    if gates is not None:
        from cnnpath.netlist.mos_gates import gate_element, line_sources

        length = float(gates.lengths(r_c))
        els += line_sources(gates.vgate)[:1]

    def coupling(name, a, b):
        if gates is None:
            return Element("r" + name, "R", (a, b), r_c)
        return gate_element("m" + name, a, b, length, gates.model)

    for r in range(rows):
        for c in range(cols):
            n = f"n{r}_{c}"
            els += [Element(f"c{r}_{c}", "C", (n, "0"), params.c_i),
                    Element(f"ib{r}_{c}", "I", ("0", n), ib),
                    Element(f"bj{r}_{c}", "B", (n, "0"), expr=("pwl", ("v", n), points))]
            if c + 1 < cols:
                els.append(coupling(f"h{r}_{c}", n, f"n{r}_{c + 1}"))
            if r + 1 < rows:
                els.append(coupling(f"v{r}_{c}", n, f"n{r + 1}_{c}"))
        if stim:
            els.append(Element(f"istim{r}", "I", ("0", f"n{r}_0"), stim))
    return Circuit(title=f"trigger-wave strip {rows}x{cols}, I_B = {ib:g} A",
                   elements=tuple(els),
                   ic={f"n{r}_{c}": eq[0] for r in range(rows) for c in range(cols)},
                   models={} if gates is None else {gates.model.name: gates.model})


def front(params, ib, g=None, method="trap", tstep=TSTEP, n_cells=N_CELLS, last=LAST, rows=1,
          gates=None):
    """V_W crossing times (s) along row 0 of a strip (nan: not reached), engine statistics.

    The run stops once cell ``last + 1`` is above V_W; ``gates`` as for ``strip_circuit``.
    """
    from cnnpath.mna import Simulator

    if method not in METHODS:
        raise CnnpathError(f"unknown method {method!r} (choose from {', '.join(METHODS)})")
    sim = Simulator(strip_circuit(params, ib, rows, n_cells, g, gates=gates))
    k_last = sim.node_index(f"n0_{last + 1}")
    vw = params.vw
    opts = {"method": method, "maxord": 2 if method == "trap" else 1}
    res = sim.tran(tstep, T_PER_CELL * n_cells, tmax=tstep, uic=True, options=opts,
                   record=False, crossing_level=vw, stop=lambda t, v: v[k_last] > vw)
    idx = [sim.node_index(f"n0_{c}") for c in range(n_cells)]
    return np.asarray(res.crossings)[idx], res.stats


def measure_tp(params, ib, g=None, method="trap", tstep=TSTEP, gates=None):
    """t_p (s) at bias ``ib`` with the engine; nan when the wave does not reach the far cells.
    ``gates``: MOS pass gates (``strip_circuit``) instead of resistors."""
    cross, _ = front(params, ib, g, method, tstep, gates=gates)
    return float((cross[LAST] - cross[FIRST]) / (LAST - FIRST))


def propagates(params, ib, g, n_cells=12):
    """True when a front launched at cell 0 reaches cell ``n_cells - 3`` with coupling ``g``."""
    cross, _ = front(params, ib, g, tstep=1e-9, n_cells=n_cells, last=n_cells - 3)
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


TABLE_POINTS = 40  # couplings per bias in the t_p(G) table
TABLE_TOP = 2.0  # the table spans G_min .. TABLE_TOP * G (G: the cell model's coupling)
TABLE_LOW = 1.01  # its weakest coupling, in G_min (t_p diverges at G_min itself)


def tp_table(params, ibs, progress=None):
    """The t_p(G) relation per bias, the document ``cnnpath speed --tp-table`` writes.

    For each bias: G_min by ``pinning_coupling`` (the engine, as ``--sweep-g``), then t_p at
    ``TABLE_POINTS`` couplings spaced geometrically from ``TABLE_TOP`` G down to
    ``TABLE_LOW`` G_min, by the reference integrator (all chains at once; it agrees with the
    engine to 1e-5, docs/cell-model.md); couplings where the wave does not reach the timed
    cells within ``T_PER_CELL`` per cell are left out. ``progress(done, total)`` per bias.
    """
    from cnnpath.devices.chain import N_CELLS, coupling_tp

    ibs = [float(ib) for ib in np.atleast_1d(ibs)]
    gmins = []
    for k, ib in enumerate(ibs):
        gmins.append(pinning_coupling(params, ib))
        if progress is not None:
            progress(k + 1, len(ibs) + 1)
    grid = np.array([np.geomspace(TABLE_TOP * params.g, TABLE_LOW * gm, TABLE_POINTS)
                     for gm in gmins])
    tps = coupling_tp(params, np.repeat(ibs, TABLE_POINTS), grid.ravel(),
                      t_max=T_PER_CELL * N_CELLS).reshape(grid.shape)
    if progress is not None:
        progress(len(ibs) + 1, len(ibs) + 1)
    tables = []
    for ib, gm, g, tp in zip(ibs, gmins, grid, tps):
        ok = np.isfinite(tp)
        tables.append({"ib": ib, "g_min": gm, "g": [float(x) for x in g[ok][::-1]],
                       "tp": [float(x) for x in tp[ok][::-1]]})
    return {"params": table_key(params), "g_nominal": float(params.g), "tables": tables}


def with_tp_tables(call, *args, **kw):
    """``call(*args, **kw)``, measuring (``tp_table``: one pinning bisection with the engine
    and one vectorised chain run, minutes) and keeping for the process any t_p(G) relation
    that the shipped table lacks (``terrain.MissingRelation``)."""
    from cnnpath.netlist import terrain

    measured = []
    while True:
        try:
            return call(*args, **kw)
        except terrain.MissingRelation as e:
            if (e.params, e.ib) in measured:
                raise
            measured.append((e.params, e.ib))
            terrain.keep_tables(tp_table(e.params, [e.ib]))


def speed_doc(ibs, params, method="trap", tstep=TSTEP, reference=False, sweep_g=False,
              progress=None, gates=None):
    """The ``cnnpath speed --json`` document for the biases ``ibs`` (A) and a CellParams.

    ``{"VL", "VH"}`` at the calibration bias, then ``points`` [{ib, tp, cp}] (t_p by the
    engine, or the reference integrator with ``reference``) or, with ``sweep_g``,
    ``pinning`` [{ib, g_min, r_max}]. ``progress(done, total)`` after each bias. Raises
    CnnpathError for an empty ``ibs``, a step that is not positive, a bias where the cell is
    not bistable, and a wave that fails. ``gates``: MOS pass gates (a ``GateDesign``) for the
    engine's chain instead of resistors.
    """
    from cnnpath.devices.calibrate import IB0
    from cnnpath.devices.chain import reference_tp

    ibs = [float(ib) for ib in np.atleast_1d(ibs)]
    if not ibs:
        raise CnnpathError("no bias current given")
    if not tstep > 0:
        raise CnnpathError(f"tstep must be positive, got {tstep:g}")
    for ib in ibs:
        if len(params.equilibria(ib)) != 3:
            raise CnnpathError(f"I_B {ib:g}: the cell is not bistable (J_P = "
                               f"{params.peak[1]:g} A, valley {params.valley[1]:g} A)")
    vl, vh = params.stable_states(IB0)
    doc = {"VL": vl, "VH": vh}
    if gates is not None:
        doc["gates"] = "mos"
    if sweep_g:
        rows = []
        for k, ib in enumerate(ibs):
            gmin = pinning_coupling(params, ib)
            rows.append({"ib": ib, "g_min": gmin, "r_max": 1.0 / gmin})
            if progress is not None:
                progress(k + 1, len(ibs))
        doc["pinning"] = rows
        return doc
    if reference:
        tps = [float(tp) for tp in reference_tp([params], ibs)[0]]
    else:
        tps = []
        for k, ib in enumerate(ibs):
            tps.append(measure_tp(params, ib, method=method, tstep=tstep, gates=gates))
            if progress is not None:
                progress(k + 1, len(ibs))
    doc["points"] = [{"ib": ib, "tp": tp, "cp": 1.0 / tp} for ib, tp in zip(ibs, tps)]
    failed = [ib for ib, tp in zip(ibs, tps) if not np.isfinite(tp)]
    if failed:
        raise CnnpathError("the wave failed to propagate at " +
                           ", ".join(f"{ib:g} A" for ib in failed))
    return doc
