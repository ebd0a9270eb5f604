"""The front's bound (mna/front.py) at its worst case: every unknown outside the spot just
below the source threshold tau, all of one sign, so that the left-out parts of J^-1 F add up
instead of cancelling. The update must still be within budget / 2 of J^-1 F (plus the sweeps'
own bound), with most unknowns left out."""

import numpy as np
import pytest
import scipy.sparse.linalg as sla

from cnnpath.mna import front
from cnnpath.mna.dominant import EPS, DominantJacobian
from test_front import _Pattern, grid_jacobian


@pytest.mark.parametrize("seed,sign", [(0, 1.0), (1, -1.0), (2, 1.0)])
def test_bound_with_every_cell_just_below_tau(monkeypatch, seed, sign):
    monkeypatch.setenv("CNNPATH_FRONT", "1")
    rng = np.random.default_rng(seed)
    m, d = grid_jacobian(60, rng, ratio=rng.uniform(0.1, 0.3), spread=1.2)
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
