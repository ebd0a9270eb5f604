"""The front's bound (mna/front.py) at its worst case: every unknown outside the spot just
below the source threshold tau, all of one sign, so that the left-out parts of J^-1 F add up
instead of cancelling. The update must still be within budget / 2 of J^-1 F (plus the sweeps'
own bound), with most unknowns left out."""

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as sla

from cnnpath.mna import front
from cnnpath.mna.dominant import EPS, DominantJacobian


class _Pattern:
    """The attributes of ``mna.system.System`` that ``DominantJacobian`` reads."""

    def __init__(self, m):
        m = sp.csc_matrix(m)
        m.sort_indices()
        self.n, self.indices, self.indptr, self.data = m.shape[0], m.indices, m.indptr, m.data


def _grid(side, rng, ratio):
    """A side x side 5-point Jacobian: diagonal d, couplings -g, row sums about ratio * d."""
    n = side * side
    idx = np.arange(n).reshape(side, side)
    pairs = np.concatenate([np.stack((idx[:, :-1].ravel(), idx[:, 1:].ravel()), 1),
                            np.stack((idx[:-1, :].ravel(), idx[1:, :].ravel()), 1)])
    g = rng.uniform(0.5, 1.0, len(pairs)) * 1e-4
    rows = np.concatenate((pairs[:, 0], pairs[:, 1]))
    cols = np.concatenate((pairs[:, 1], pairs[:, 0]))
    off = sp.csr_matrix((-np.concatenate((g, g)), (rows, cols)), shape=(n, n))
    r = np.asarray(abs(off).sum(axis=1)).ravel()
    d = r / ratio * rng.uniform(1.0, 1.2, n)
    return (off + sp.diags(d)).tocsc(), d


@pytest.mark.parametrize("seed,sign", [(0, 1.0), (1, -1.0), (2, 1.0)])
def test_bound_with_every_cell_just_below_tau(monkeypatch, seed, sign):
    monkeypatch.setenv("CNNPATH_FRONT", "1")
    rng = np.random.default_rng(seed)
    m, d = _grid(60, rng, ratio=rng.uniform(0.1, 0.3))
    pat = _Pattern(m)
    dom = DominantJacobian(pat)
    assert dom.setup(pat.data, d, None, ("bound", seed), False) is not None
    scale = 1.0
    budget = front.BUDGET * (1e-3 * 0.5 + 1e-6)
    tau = front.threshold(dom.rho, budget)[0]
    rhs = sign * 0.99 * tau * d  # |c| = |F / d| = 0.99 tau everywhere: no source ...
    spot = rng.integers(0, pat.n, 2)
    rhs[spot] = sign * 1e-8 * d[spot]  # ... but the spot
    y = dom.solve(rhs, scale, budget)
    assert dom.front_solves == 1
    left = y == 0.0
    assert left.sum() > 0.5 * pat.n  # most of the array is left out
    exact = sla.spsolve(m, rhs)
    err = float(np.abs(y - exact).max())
    assert err <= budget / 2 + EPS * scale
    # the case is tight: the left-out unknowns' exact updates are a sizeable share of the bound
    assert float(np.abs(exact[left]).max()) > 0.1 * budget / 2
