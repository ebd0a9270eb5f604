"""The front (mna/front.py) with MOS pass gates: the budget over the swept rows only.

With MOS gates the program lines and their branch currents are pinned (solved outside the
sweeps); the budget is taken over the swept cell nodes' tolerances, not over the blocked line
at 0 V nor the branch currents' abstol. Stateful systems use the front only when
``CNNPATH_FRONT=1``; unset, their runs are the full computation bit for bit.
"""

import numpy as np
import pytest
import scipy.sparse.linalg as sla

from cnnpath.mna import Simulator, front
from cnnpath.mna.dominant import EPS, DominantJacobian
from cnnpath.mna.newton import Tolerances
from cnnpath.mna.system import System
from cnnpath.netlist.compile_map import compile_map
from cnnpath.netlist.maps import from_free
from test_mos_stamps import pinned_setup


def _mos_map(side, seed=5):
    rng = np.random.default_rng(seed)
    free = rng.random((side, side)) >= 0.1
    free[0, :] = free[:, 0] = True
    return from_free(free, "test")


def _set_up(side=30, seed=4):
    """(system, solver, x, Jacobian as CSC) of a MOS-gated array set up at random cell
    voltages near V_L (``test_mos_stamps.pinned_setup``); x: the cells at V_L."""
    system = System(compile_map(_mos_map(side), (0, 0), gates="mos"))
    rng = np.random.default_rng(seed)
    dom, data = pinned_setup(system, rng, 0.969, 0.971)
    x = np.full(system.n, 0.97)  # the cells at V_L, the blocked line and the currents at 0
    x[dom._pin.branches] = 0.0
    x[system.node_index["gon"]], x[system.node_index["goff"]] = 5.0, 0.0
    return system, dom, x, system.matrix(data).tocsc()


def test_budget_over_the_swept_rows_only(monkeypatch):
    """The budget is BUDGET (reltol min |x_R| + vntol) over the cell nodes R, set neither by
    the blocked line at 0 V nor by the branch currents' abstol; 0 unless the front is
    switched on at any size."""
    monkeypatch.setenv("CNNPATH_FRONT", "1")
    system, dom, x, _ = _set_up()
    tol = Tolerances(system)
    cells = dom.perm
    assert len(cells) == system.n - 4  # gon, goff and their branch currents are pinned
    got = dom.swept_budget(tol, np.abs(x))
    want = front.BUDGET * (1e-3 * 0.97 + 1e-6)
    assert got == want and got > 9e-14  # over every unknown it would be 1e-10 * 1e-12
    monkeypatch.delenv("CNNPATH_FRONT")
    assert DominantJacobian(system).swept_budget(tol, np.abs(x)) == 0.0


@pytest.mark.parametrize("seed", range(3))
def test_update_within_half_the_swept_budget(monkeypatch, seed):
    """A spot of large residuals on the cells, rounding noise elsewhere, and residuals on
    the program lines' rows: every entry of the update, the pinned nodes and the branch
    currents included, is within budget / 2 of a direct solve (plus the sweeps' bound)."""
    monkeypatch.setenv("CNNPATH_FRONT", "1")
    system, dom, x, jac = _set_up(40, seed)
    budget = dom.swept_budget(Tolerances(system), np.abs(x))
    rng = np.random.default_rng(seed)
    rhs = rng.normal(0.0, 1e-20, system.n)
    spot = rng.choice(dom.perm, 2)
    rhs[spot] = rng.normal(0.0, 1e-12, 2)
    for b in dom._pin.branches:  # the lines slightly off their sources' values: y_P != 0
        rhs[b] = rng.normal(0.0, 1e-12)
    y = dom.solve(rhs, 5.0, budget)
    assert dom.front_solves == 1
    exact = sla.spsolve(jac, rhs)
    left = y == 0.0
    assert left.sum() > 0.5 * system.n
    assert np.abs(y - exact).max() <= budget / 2 + EPS * 5.0
    pinned = np.concatenate((dom._pin.nodes, dom._pin.branches))
    np.testing.assert_allclose(y[pinned], exact[pinned], rtol=1e-12, atol=0.0)


def test_failed_build_keeps_the_set():
    """A Reach made to keep its set (pinned program lines) leaves it when a larger one
    fails: the next sources inside it are served at once; otherwise the set is gone."""
    n = 400
    idx = np.arange(n).reshape(20, 20)
    rows = np.concatenate((idx[:, :-1].ravel(), idx[:-1, :].ravel()))
    cols = np.concatenate((idx[:, 1:].ravel(), idx[1:, :].ravel()))
    ac = np.zeros(n)
    ac[210] = 1e-12
    wide = np.zeros(n)
    wide[idx[::6, ::6].ravel()] = 1e-6  # 16 sources whose reaches cover the grid
    for keep in (True, False):
        reach = front.Reach(n, rows, cols, keep=keep)
        small = reach.active(ac, 0.2, 1e-13, 0.3 * n)
        assert small is not None and 0 < len(small) < 0.3 * n and reach.builds == 1
        assert reach.active(wide, 0.2, 1e-13, 0.3 * n) is None and reach.builds == 2
        again = reach.active(ac, 0.2, 1e-13, 0.3 * n)
        assert reach.builds == 2
        assert again is small if keep else again is None


def _run(monkeypatch, setting, side=20, tstop=300e-9):
    if setting is None:
        monkeypatch.delenv("CNNPATH_FRONT", raising=False)
    else:
        monkeypatch.setenv("CNNPATH_FRONT", setting)
    c = compile_map(_mos_map(side), (side // 2, side // 2), tstop=tstop, gates="mos")
    sim = Simulator(c)
    res = sim.tran(c.tran.tstep, c.tran.tstop, uic=True, record=False, crossing_level=1.2)
    return sim.totals, res


def test_mos_array_front_on_and_off(monkeypatch):
    """A 20 x 20 MOS-gated map, 300 ns: with the front at any size, the same points,
    iterations and sweeps, fewer rows swept, crossings within far less than the crossing
    tolerance (0.5 ns)."""
    off, r_off = _run(monkeypatch, "0")
    on, r_on = _run(monkeypatch, "1")
    assert off["front_solves"] == 0 < on["front_solves"]
    assert on["unknown_sweeps"] < off["unknown_sweeps"]
    for key in ("accepted", "rejected", "newton_iterations", "solves", "jacobi_sweeps"):
        assert on[key] == off[key], key
    a, b = r_on.crossings, r_off.crossings
    assert np.array_equal(np.isnan(a), np.isnan(b)) and (~np.isnan(a)).sum() > 10
    assert np.nanmax(np.abs(a - b)) <= 1e-18


def test_unset_switch_leaves_mos_arrays_to_the_full_sweeps(monkeypatch):
    """Above ``front.MIN_SIZE`` unknowns, with the switch unset, a MOS-gated array sweeps
    every row: the run is the one with the front off, bit for bit."""
    side = 52
    assert side * side >= front.MIN_SIZE
    unset, r_unset = _run(monkeypatch, None, side, 20e-9)
    off, r_off = _run(monkeypatch, "0", side, 20e-9)
    assert unset["front_solves"] == 0
    assert {k: v for k, v in unset.items() if "time" not in k} == \
        {k: v for k, v in off.items() if "time" not in k}
    assert np.array_equal(r_unset.final, r_off.final)
