"""Reference integrator of a straight trigger front: a 1D chain of identical coupled cells.

A front travelling along an axis of the 2D lattice is a 1D chain (every row is the same, the
lateral couplings carry no current), so the chain ODE

    C_I dv_i/dt = G (v_{i-1} - v_i) + G (v_{i+1} - v_i) + I_B - J(v_i) + I_stim[i == 0]

is the transition-time measurement. Many chains (one per bias and per parameter set) are
integrated together as one vectorised system with classical fixed-step RK4; the crossing time
of V_W is interpolated linearly inside the step. Used by the calibration (fast) and as the
cross-check of the circuit engine.
"""

from dataclasses import dataclass

import numpy as np

#: Default stimulus: a DC current into cell 0 that leaves it only the high state.
STIM = 40e-6
#: Default step of the reference integrator (s); halving it changes t_p by < 1e-6.
STEP = 0.2e-9
#: Chain geometry of the measurement: cells, first and last cell timed (far from both ends).
N_CELLS, FIRST, LAST = 30, 12, 24


@dataclass(frozen=True)
class AbsLaw:
    """J(v) = a + b v + sum_k c_k |v - x_k| for a batch of chains; arrays (n,), (n,), (n, K)."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    x: np.ndarray

    @classmethod
    def from_tables(cls, tables):
        """Stack PwlTables (padded with zero-weight kinks to a common count)."""
        sums = [t.abs_sum() for t in tables]
        k = max(len(s[2]) for s in sums)
        a = np.array([s[0] for s in sums])
        b = np.array([s[1] for s in sums])
        c, x = np.zeros((len(sums), k)), np.zeros((len(sums), k))
        for i, (_, _, terms) in enumerate(sums):
            for j, (ck, xk) in enumerate(terms):
                c[i, j], x[i, j] = ck, xk
        return cls(a, b, c, x)

    def __call__(self, v):
        """J for ``v`` of shape (n, cells)."""
        out = self.a[:, None] + self.b[:, None] * v
        for k in range(self.c.shape[1]):
            out += self.c[:, k, None] * np.abs(v - self.x[:, k, None])
        return out


def front_crossings(law, ib, v0, n_cells, g, c_i, vw, last, stim=STIM, h=STEP, t_max=None):
    """Crossing times of ``vw`` (s) of a chain front, one row per chain.

    ``law`` is an AbsLaw for n chains; ``ib``, ``v0`` (start voltage, usually V_L), ``g``
    broadcast to (n,). The run stops when cell ``last`` of every chain has crossed, or at
    ``t_max`` (default: 200 ns per cell); cells that never cross give nan.
    """
    n = law.a.shape[0]
    ib = np.broadcast_to(np.asarray(ib, float), (n,))[:, None]
    gc = np.broadcast_to(np.asarray(g, float), (n,))[:, None] / c_i
    v = np.repeat(np.broadcast_to(np.asarray(v0, float), (n,))[:, None], n_cells, axis=1).copy()
    drive = np.zeros((n, n_cells))
    drive[:, 0] = stim
    drive += ib
    drive /= c_i
    inv_c = 1.0 / c_i
    t_max = 200e-9 * n_cells if t_max is None else t_max

    def f(v):
        lap = np.empty_like(v)
        lap[:, 1:-1] = v[:, :-2] + v[:, 2:] - 2.0 * v[:, 1:-1]
        lap[:, 0] = v[:, 1] - v[:, 0]
        lap[:, -1] = v[:, -2] - v[:, -1]
        return gc * lap + drive - inv_c * law(v)

    cross = np.full((n, n_cells), np.nan)
    t = 0.0
    below = v < vw
    while t < t_max:
        k1 = f(v)
        k2 = f(v + 0.5 * h * k1)
        k3 = f(v + 0.5 * h * k2)
        k4 = f(v + h * k3)
        vn = v + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        up = below & (vn >= vw)
        if up.any():
            frac = (vw - v[up]) / (vn[up] - v[up])
            cross[up] = t + frac * h
            below &= ~up
        v, t = vn, t + h
        if not np.isnan(cross[:, last]).any():
            break
    return cross


def transition_time(cross, first, last):
    """Mean interval between crossings of cells ``first``..``last`` (nan where not reached)."""
    return (cross[:, last] - cross[:, first]) / (last - first)


def reference_tp(param_sets, ibs, n_cells=N_CELLS, first=FIRST, last=LAST, h=STEP, g=None):
    """t_p (s) for every CellParams in ``param_sets`` at every bias in ``ibs``: (sets, biases).

    All chains run together as one vectorised system; nan where the wave does not reach
    cell ``last`` (pinned) or the cell is not bistable. ``g`` overrides each set's coupling.
    """
    tabs, ib, v0, gs = [], [], [], []
    for p in param_sets:
        for i in ibs:
            eq = p.equilibria(i)
            tabs.append(p.table)
            ib.append(i)
            v0.append(eq[0] if len(eq) == 3 else np.nan)
            gs.append(p.g if g is None else g)
    ok = ~np.isnan(v0)
    tp = np.full(len(tabs), np.nan)
    if ok.any():
        law = AbsLaw.from_tables([t for t, k in zip(tabs, ok) if k])
        p0 = param_sets[0]
        cross = front_crossings(law, np.array(ib)[ok], np.array(v0)[ok], n_cells,
                                np.array(gs)[ok], p0.c_i, p0.vw, last, h=h)
        tp[ok] = transition_time(cross, first, last)
    return tp.reshape(len(param_sets), len(ibs))


def coupling_tp(params, ibs, gs, t_max=None):
    """t_p (s) of one CellParams for every pair (``ibs[k]``, ``gs[k]``) (broadcast together):
    chains of coupling G at bias I_B, all integrated as one system; nan where the wave does
    not reach cell ``LAST`` by ``t_max`` (default: 200 ns per cell) or the cell is not
    bistable."""
    ibs, gs = np.broadcast_arrays(np.asarray(ibs, float), np.asarray(gs, float))
    ibs, gs = ibs.ravel(), gs.ravel()
    v0 = np.array([(lambda eq: eq[0] if len(eq) == 3 else np.nan)(params.equilibria(i))
                   for i in ibs])
    ok = ~np.isnan(v0)
    tp = np.full(ibs.size, np.nan)
    if ok.any():
        law = AbsLaw.from_tables([params.table] * int(ok.sum()))
        cross = front_crossings(law, ibs[ok], v0[ok], N_CELLS, gs[ok], params.c_i, params.vw,
                                LAST, t_max=t_max)
        tp[ok] = transition_time(cross, FIRST, LAST)
    return tp
