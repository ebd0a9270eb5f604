"""The rules that make latent rows (mna/latent.py) safe, each checked on its own.

* At every solve, each resting row's kept residual is what the full residual gives at the
  current iterate, bit for bit (a row wakes when an unknown it reads moves; rows fed by a
  time-varying source never rest), no resting row is a source (|c| <= tau), and the update is
  within budget / 2 of J^-1 F (plus the sweeps' bound) of the full residual and Jacobian.
* A quiet row rests only with |c| <= SAFETY tau, and the kept bound covers every resting
  row's |c|, so a smaller tau wakes them.
* Trap and Gear order 2, NumPy and compiled, give the full computation's points and
  crossings (the compiled maps are Gear order 1; ``CNNPATH_LATENT=1`` reaches the others).
* Circuits the latent rows cannot serve are refused, one guard at a time.
"""

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as sla

import cnnpath
from cnnpath.mna import Simulator, front, jit, latent
from cnnpath.mna.dominant import EPS
from cnnpath.netlist.reader import read_text
from cnnpath.netlist.writer import write_text


def _array(side, extra=""):
    """The compiled circuit of a free side x side array (target at the centre), read back
    from its netlist with ``extra`` lines before its ``.tran`` card when they are given."""
    net = cnnpath.compile_map(np.ones((side, side), bool), (side // 2, side // 2),
                              tstop=2.5e-7)
    if not extra:
        return net
    text = write_text(net)
    at = text.index("\n.tran")
    return read_text(text[:at + 1] + extra + text[at + 1:])


def _run(monkeypatch, circuit, latent_setting="1", options=None, jit_setting="0"):
    monkeypatch.setenv("CNNPATH_FRONT", "1")
    monkeypatch.setenv("CNNPATH_LATENT", latent_setting)
    monkeypatch.setenv("CNNPATH_JIT", jit_setting)
    monkeypatch.setattr(jit, "_KERNELS", None)  # asked again under this setting
    monkeypatch.setattr(jit, "_work", 0.0)
    sim = Simulator(circuit)
    tran = sim.circuit.tran
    res = sim.tran(tran.tstep, tran.tstop, uic=True, record=False, crossing_level=1.2,
                   options=options)
    return res.stats, np.asarray(res.crossings)


_STATE = ("F", "fnl", "nld", "f0", "stamp", "_changed")


def _full_residual(lp, x):
    """(F, nld) of every row at x as the live rows form them, leaving ``lp`` unchanged."""
    saved = {a: getattr(lp, a).copy() for a in _STATE}
    work = (lp.row_work, lp._jit_work)
    every = np.arange(lp.n)
    lp._nonlinear(every, x)
    lp.stamp[:] = -1
    lp._form_f0(every)
    lp._residual(every, x)
    out = lp.F.copy(), lp.nld.copy()
    for a, v in saved.items():
        getattr(lp, a)[...] = v
    lp.row_work, lp._jit_work = work
    return out


def _checked_solve(seen):
    """``LatentPoints._solve`` with the rules checked at every call (counts in ``seen``)."""
    solve = latent.LatentPoints._solve

    def wrapped(self, live, x, hi, tau, log_q):
        got = solve(self, live, x, hi, tau, log_q)
        rest = np.flatnonzero(~self.live)
        F, nld = _full_residual(self, x)
        d = self.solver._jlin_diag + nld
        seen["solves"] += 1
        if rest.size:
            seen["resting"] = max(seen["resting"], rest.size)
            # a resting row's kept residual is the current one, bit for bit
            assert np.array_equal(self.F[rest], F[rest]), "a resting row's residual moved"
            # and none is a source
            c = np.abs(F[rest] / d[rest])
            assert c.max() <= tau
            assert c.max() <= self._rest_bound()
        if got is not None and tau > 0.0 and seen["solves"] % 8 == 1:  # (a direct solve)
            act, y = got
            s = self.s
            jac = sp.csc_matrix((self.solver.linear_data, s.indices, s.indptr),
                                shape=(s.n, s.n)) + sp.diags(nld)
            exact = sla.spsolve(jac.tocsc(), F)
            full = np.zeros(s.n)
            full[act] = y
            theta = self.dom.rho ** 0.1
            half_budget = tau / ((1.0 - theta) * (1.0 - self.dom.rho))
            err = float(np.abs(full - exact).max())
            assert err <= half_budget + 2 * EPS * max(hi, float(np.abs(exact).max()))
            seen["checked"] += 1
        return got

    return wrapped


def test_resting_rows_hold_their_residual(monkeypatch):
    """A 100 x 100 wave with a second stimulus far away, a SIN from 120 ns (no breakpoint
    there: the rows around it rest until then, but for the source's own): every rule holds at
    every solve, and the run is the full computation's."""
    extra = "iextra 0 n10_10 dc 0 sin(0 0.0004 2e6 1.2e-07)\n"
    net = _array(100, extra)
    seen = {"solves": 0, "resting": 0, "checked": 0}
    monkeypatch.setattr(latent, "LIVE_MAX", 1.01)  # latent points all the run
    monkeypatch.setattr(latent.LatentPoints, "_solve", _checked_solve(seen))
    on = _run(monkeypatch, net)
    assert on[0]["latent_points"] > 0.3 * on[0]["accepted"]
    assert seen["resting"] > 0.5 * 10000 and seen["checked"] > 50
    off = _run(monkeypatch, net, latent_setting="0")
    assert on[0]["accepted"] == off[0]["accepted"]
    assert np.array_equal(np.isnan(on[1]), np.isnan(off[1]))
    assert np.nanmax(np.abs(on[1] - off[1])) <= 1e-18
    # the second stimulus started a wave of its own
    assert np.isfinite(on[1][10 * 100 + 10])


def test_rest_needs_the_margin_below_tau(monkeypatch):
    """A quiet row rests only with |c| <= SAFETY tau; the kept bound covers the resting
    rows' |c|, so that a tau below it wakes them."""
    made = []
    accept = latent.LatentPoints.accept

    class Enough(Exception):
        pass

    def keep(self, x):  # stop the run at the first point with many rows at rest
        accept(self, x)
        if self.rest_n > 400:
            made.append(self)
            raise Enough()

    monkeypatch.setattr(latent.LatentPoints, "accept", keep)
    monkeypatch.setattr(latent, "LIVE_MAX", 1.01)
    with pytest.raises(Enough):
        _run(monkeypatch, _array(40))
    lp = made[0]
    assert lp.tau > 0.0 and lp._rest_bound() <= latent.SAFETY * lp.tau
    rows = lp._wake_all()  # rows that rested: quiet, not fed by a source
    assert rows.size > 100 and lp.rest_n == 0
    d = 1.0 / lp.dom.inv_d[lp.dom._pos]
    above, below = rows[0], rows[-1]
    tau = lp.tau
    lp.F[rows] = 0.0
    lp.F[above] = 0.9 * tau * d[above]  # below tau, above the margin
    lp.F[below] = -0.4 * tau * d[below]
    lp._settle(lp.x)
    assert lp.live[above], "a row with |c| above SAFETY tau came to rest"
    assert not lp.live[below]
    assert latent.SAFETY <= 0.5
    # the kept bound: a tau of 0.3 of this one is below it, and every row wakes
    assert lp._rest_bound() >= 0.4 * tau
    assert lp._rest_bound() > 0.3 * tau


@pytest.mark.parametrize("options", [{"method": "trap", "maxord": 2},
                                     {"method": "gear", "maxord": 2}],
                         ids=["trap", "gear2"])
@pytest.mark.parametrize("jit_setting", ["0", "1"], ids=["numpy", "compiled"])
def test_trap_and_gear2_as_the_full_computation(monkeypatch, options, jit_setting):
    """A 100 x 100 free wave for 0.25 us: with latent rows most of the points, the full
    computation's accepted and rejected points and crossings (within 1e-18 s)."""
    if jit_setting == "1" and not _numba():
        pytest.skip("numba is not installed")
    net = _array(100)
    on = _run(monkeypatch, net, "1", options, jit_setting)
    off = _run(monkeypatch, net, "0", options, jit_setting)
    assert on[0]["latent_points"] > 0.5 * on[0]["accepted"]
    for key in ("accepted", "rejected"):
        assert on[0][key] == off[0][key], key
    assert np.array_equal(np.isnan(on[1]), np.isnan(off[1]))
    assert np.isfinite(on[1]).sum() > 500
    assert np.nanmax(np.abs(on[1] - off[1])) <= 1e-18


def _numba():
    """Whether numba can be imported (without loading the kernels)."""
    import importlib.util
    return importlib.util.find_spec("numba") is not None


@pytest.mark.parametrize("extra", [
    "vx vx 0 dc 0.97\nrx vx n0_0 1meg\n",              # a voltage source
    "cf nz n0_0 1e-13\nrz nz 0 1meg\n",               # a capacitor off the ground
    "bx n0_0 0 i={1e-7*v(n0_1)}\n",                    # a B source reading another node
], ids=["vsource", "floating-cap", "b-reads-other"])
def test_refused_circuits(monkeypatch, extra):
    """Each circuit the latent rows cannot serve is refused on its own: the full
    computation runs it."""
    st, _ = _run(monkeypatch, _array(12, extra))
    assert "latent_points" not in st
    # and without the extra element the same array does use them
    assert "latent_points" in _run(monkeypatch, _array(12))[0]
    assert front.enabled(144) and latent.enabled(144)
