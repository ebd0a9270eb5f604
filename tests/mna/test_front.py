"""Work along the front (mna/front.py): sweeps over the active set only.

The bound: the update returned differs from J^-1 F by at most budget / 2 beyond the sweeps'
own accuracy (checked against a direct solve); whole runs with the front on and off take the
same time points and the same crossings within far less than the crossing tolerance.
"""

import importlib.util
import re
import tracemalloc

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as sla

import cnnpath
from cnnpath.flows.controller import Chip
from cnnpath.flows.solve import solve_one_wave
from cnnpath.mna import front, jit, latent
from cnnpath.mna.dominant import EPS, DominantJacobian
from cnnpath.netlist.maps import from_free
from waveforms import crossing_times


class _Pattern:
    """The three attributes of ``mna.system.System`` that ``DominantJacobian`` reads."""

    def __init__(self, m):
        m = sp.csc_matrix(m)
        m.sort_indices()
        self.n, self.indices, self.indptr, self.data = m.shape[0], m.indices, m.indptr, m.data


def grid_jacobian(side, rng, ratio, spread=1.5):
    """A side x side 5-point Jacobian: diagonal d, couplings -g with row sums ratio * d (d
    raised by a random factor up to ``spread``, so the row sums are at most that)."""
    n = side * side
    idx = np.arange(n).reshape(side, side)
    pairs = np.concatenate([np.stack((idx[:, :-1].ravel(), idx[:, 1:].ravel()), 1),
                            np.stack((idx[:-1, :].ravel(), idx[1:, :].ravel()), 1)])
    g = rng.uniform(0.5, 1.0, len(pairs)) * 1e-4
    rows = np.concatenate((pairs[:, 0], pairs[:, 1]))
    cols = np.concatenate((pairs[:, 1], pairs[:, 0]))
    off = sp.csr_matrix((-np.concatenate((g, g)), (rows, cols)), shape=(n, n))
    r = np.asarray(abs(off).sum(axis=1)).ravel()
    d = r / ratio * rng.uniform(1.0, spread, n)
    return (off + sp.diags(d)).tocsc(), d


@pytest.mark.parametrize("seed", range(6))
def test_update_within_half_the_budget(monkeypatch, seed):
    """A wave-like right-hand side (a spot of large residuals, rounding noise elsewhere):
    unknowns outside the active set are left at 0, and every entry of the update is within
    budget / 2 of the exact J^-1 F, plus the sweeps' bound."""
    monkeypatch.setenv("CNNPATH_FRONT", "1")
    rng = np.random.default_rng(seed)
    side = 80
    m, d = grid_jacobian(side, rng, ratio=rng.uniform(0.1, 0.3))
    pat = _Pattern(m)
    dom = DominantJacobian(pat)
    assert dom.setup(pat.data, d, None, ("key", seed), False) is not None
    x = np.full(pat.n, 0.97)
    budget = 1e-10 * (1e-3 * 0.97 + 1e-6)
    rhs = rng.normal(0.0, 1e-20, pat.n)  # residue of rounding, below the budget
    spot = rng.integers(0, pat.n, 2)
    rhs[spot] = rng.normal(0.0, 1e-8, 2)
    y = dom.solve(rhs, 1.75, budget)
    assert dom.front_solves == 1  # the front path was taken
    exact = sla.spsolve(m, rhs)
    left = y == 0.0
    assert 0 < left.sum() < pat.n
    err = np.abs(y - exact).max()
    assert err <= budget / 2 + EPS * 1.75
    # a budget of 0 sweeps every row: the full computation, within its own bound
    full = dom.solve(rhs, 1.75, 0.0)
    assert np.abs(full - exact).max() <= EPS * 1.75
    assert np.abs(x - y - (x - full)).max() <= budget / 2 + 2 * EPS * 1.75


def test_warm_started_front_solve_within_half_the_budget(monkeypatch):
    """A run of a warm-started family (hardware mode's waves) solves on the front too, from
    the last run's solution on the active rows: fewer sweeps, the same bound against a
    direct solve; a solve whose update was 0 (``skip``) keeps the later solves aligned."""
    monkeypatch.setenv("CNNPATH_FRONT", "1")
    rng = np.random.default_rng(11)
    m, d = grid_jacobian(80, rng, ratio=0.1)
    pat = _Pattern(m)
    dom = DominantJacobian(pat)
    assert dom.setup(pat.data, d, None, "key", False) is not None
    budget = 1e-10 * (1e-3 * 0.97 + 1e-6)
    rhs = rng.normal(0.0, 1e-20, pat.n)
    rhs[rng.integers(0, pat.n, 1)] = 1e-9
    sweeps = []
    for run in range(2):
        dom.starts.begin("wave")
        dom.starts.skip()  # a solve that needed none, at the same place in both runs
        before = dom.sweeps
        y = dom.solve(rhs * (1.0 + 1e-3 * run), 1.75, budget)
        sweeps.append(dom.sweeps - before)
        dom.starts.end()
        exact = sla.spsolve(m, rhs * (1.0 + 1e-3 * run))
        assert np.abs(y - exact).max() <= budget / 2 + EPS * 1.75
        assert 0 < (y == 0.0).sum() < pat.n  # the front: rows outside the set left at 0
    assert dom.front_solves == 2
    assert sweeps[1] < sweeps[0]  # the second run started from the first one's solution


def set_up_grid(seed):
    """(pattern, diagonal, solver set up) of a 60 x 60 ``grid_jacobian`` at ratio 0.2."""
    m, d = grid_jacobian(60, np.random.default_rng(seed), ratio=0.2)
    pat = _Pattern(m)
    dom = DominantJacobian(pat)
    dom.setup(pat.data, d, None, "k", False)
    return pat, d, dom


def test_non_finite_residual_sweeps_every_row(monkeypatch):
    """A NaN in F reaches the update (and Newton's failure test), as without the front."""
    monkeypatch.setenv("CNNPATH_FRONT", "1")
    pat, _, dom = set_up_grid(1)
    rhs = np.zeros(pat.n)
    rhs[5] = np.nan
    y = dom.solve(rhs, 1.0, 1e-13)
    assert dom.front_solves == 0 and (y is None or not np.isfinite(y).all())


def test_active_set_kept_while_it_covers_the_sources(monkeypatch):
    monkeypatch.setenv("CNNPATH_FRONT", "1")
    rng = np.random.default_rng(7)
    m, d = grid_jacobian(40, rng, ratio=0.2)
    reach = DominantJacobian(_Pattern(m))._reach
    n = m.shape[0]
    ac = np.full(n, 1e-30)
    ac[100] = 1e-3
    a1 = reach.active(ac, 0.2, 1e-13, n)
    assert 100 in a1 and len(a1) < n and reach.builds == 1
    ac[100] = 0.5e-3  # a smaller source: the same set serves
    assert reach.active(ac, 0.2, 1e-13, n) is a1 and reach.builds == 1
    ac[100] = 1e2  # reaching farther: a new, larger set
    a2 = reach.active(ac, 0.2, 1e-13, n)
    assert reach.builds == 2 and set(a1.tolist()) < set(a2.tolist())
    assert reach.active(ac * 1e6, 0.2, 1e-13, 10) is None  # too many: the full sweeps


@pytest.mark.parametrize("module, variable", [(front, "CNNPATH_FRONT"),
                                              (latent, "CNNPATH_LATENT")])
def test_switch(monkeypatch, module, variable):
    monkeypatch.delenv(variable, raising=False)
    assert not module.enabled(module.MIN_SIZE - 1) and module.enabled(module.MIN_SIZE)
    monkeypatch.setenv(variable, "0")
    assert not module.enabled(10 ** 6)
    monkeypatch.setenv(variable, "1")
    assert module.enabled(4)


def _obstacle_map(side, seed=3):
    rng = np.random.default_rng(seed)
    free = rng.random((side, side)) >= 0.1
    free[0, :] = free[:, 0] = True  # a free border joins the corners
    free[-1, :] = free[:, -1] = True
    return from_free(free, "test")


def _one_wave(monkeypatch, setting, side):
    monkeypatch.setenv("CNNPATH_FRONT", setting)
    monkeypatch.setenv("CNNPATH_LATENT", "0")  # the front alone (tests/mna/test_latent.py)
    return solve_one_wave(_obstacle_map(side), [(0, 0)], (side - 1, side - 1))[0]


def test_one_wave_on_and_off(monkeypatch):
    """A 40 x 40 map with 10 % obstacles, one wave: the same path and points; crossings apart
    by far less than the crossing tolerance (max(0.5 ns, 0.3 %))."""
    off = _one_wave(monkeypatch, "0", 40)
    on = _one_wave(monkeypatch, "1", 40)
    assert off.engine["front_solves"] == 0 < on.engine["front_solves"]
    assert on.engine["unknown_sweeps"] < off.engine["unknown_sweeps"]
    assert on.path == off.path and on.reached
    for key in ("accepted", "rejected", "newton_iterations", "solves", "jacobi_sweeps"):
        assert on.engine[key] == off.engine[key], key
    a, b = on.crossings, off.crossings
    assert np.array_equal(np.isnan(a), np.isnan(b))
    assert np.nanmax(np.abs(a - b)) <= 1e-18  # measured: 5e-22 s


def test_grid_rawfile_on_and_off(monkeypatch):
    """An open 40 x 40 grid, 1 us, backward Euler: the same number of points, times within
    1e-12 relative (the stored reference cases' criterion; measured 7.7e-14), waveforms within
    1e-12 V (measured 4.7e-14 V) and crossings within 1e-18 s (measured 3.7e-22 s)."""
    m = np.ones((40, 40), dtype=bool)
    netlist = cnnpath.compile_map(m, (20, 20), tstop=1e-6)
    monkeypatch.setenv("CNNPATH_LATENT", "0")  # the front alone (tests/mna/test_latent.py)
    monkeypatch.setenv("CNNPATH_FRONT", "0")
    off = cnnpath.simulate(netlist)
    monkeypatch.setenv("CNNPATH_FRONT", "1")
    on = cnnpath.simulate(netlist)
    assert on.stats["accepted"] == off.stats["accepted"]
    t = off.data[:, 0]
    np.testing.assert_allclose(on.data[:, 0], t, rtol=1e-12, atol=0.0)
    assert np.abs(on.data[:, 1:] - off.data[:, 1:]).max() <= 1e-12
    cols = [k for k, name in enumerate(on.names) if re.fullmatch(r"v\(n\d+_\d+\)", name)]
    assert len(cols) == 1600
    ca, cb = crossing_times(t, off.data[:, cols]), crossing_times(on.data[:, 0], on.data[:, cols])
    assert np.array_equal(np.isnan(ca), np.isnan(cb)) and not np.isnan(ca).all()
    assert np.nanmax(np.abs(ca - cb)) <= 1e-18


def test_one_wave_memory_does_not_grow_with_points(monkeypatch):
    """One-wave mode keeps O(cells): a wave run 4 times longer peaks at about the same
    memory (no history, no warm-start store)."""
    monkeypatch.setenv("CNNPATH_FRONT", "1")
    chip = Chip(_obstacle_map(30), [(29, 29)], reset="ideal")
    peaks = []
    for tlim in (1e-7, 4e-7):
        chip.arm()
        tracemalloc.start()
        res = chip._run((29, 29), lambda t, v, tlim=tlim: t > tlim, crossing_level=chip.vw)
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
        assert res.stats["accepted"] > 50
    assert chip.sim._solver.dominant.starts.idle()
    assert peaks[1] < 1.3 * peaks[0] + 2e5


def test_gathered_values_taken_again_only_after_a_change(monkeypatch):
    """The front's rows gather the blocks' values once, and again after ``setup`` changed
    them (a few diagonal entries: ``refill``): the solve then equals a fresh solver's."""
    monkeypatch.setenv("CNNPATH_FRONT", "1")
    pat, d, dom = set_up_grid(5)
    rhs = np.zeros(pat.n)
    rhs[30 * 60 + 30] = 1e-8
    budget = 1e-13
    y1 = dom.solve(rhs, 1.0, budget)
    gathered = dom._rows[3:]
    assert dom.front_solves == 1 and [g.takes for g in gathered] == [1, 1]
    y2 = dom.solve(rhs, 1.0, budget)
    assert dom._rows[3:] == gathered and [g.takes for g in gathered] == [1, 1]
    np.testing.assert_array_equal(y2, y1)
    # a larger diagonal at a few active unknowns off the spot (the same sources and rho)
    act = dom.perm[dom._rows[0]]
    near = act[(act != 30 * 60 + 30) & (dom._ratio[dom._pos[act]] < dom.rho)][:20]
    d2 = d.copy()
    d2[near] *= 1.25
    old = [g.vals.copy() for g in gathered]
    assert dom.setup(pat.data, d2, None, "k", False) is d2
    y3 = dom.solve(rhs, 1.0, budget)
    assert dom.front_solves == 3 and dom._rows[3:] == gathered
    assert [g.takes for g in gathered] == [2, 2]
    assert any(not np.array_equal(g.vals, v) for g, v in zip(gathered, old))
    fresh = DominantJacobian(pat)
    fresh.setup(pat.data, d2, None, "k", False)
    np.testing.assert_array_equal(y3, fresh.solve(rhs, 1.0, budget))
    assert fresh.front_solves == 1
    assert not np.array_equal(y3, y1)


NUMBA = pytest.mark.skipif(importlib.util.find_spec("numba") is None or not jit.enabled(),
                           reason="numba is not installed or CNNPATH_JIT=0")


@pytest.mark.parametrize("compiled", [False, pytest.param(True, marks=NUMBA)])
def test_gathered_values_after_refills_equal_a_fresh_gather(monkeypatch, compiled):
    """After refills (``update_rows``: a few rows' diagonals, some at the blocks' edges,
    whose spare column they rewrite), the front's kept rows read again equal a fresh gather
    of the blocks bit for bit, signs of zero included: only the rows changed when the blocks
    still name them (a few refills), every row after more refills than they keep; by the
    NumPy code and by the compiled refills and refresh (``jitkernels.gathered_refresh``)."""
    monkeypatch.setenv("CNNPATH_FRONT", "1")
    monkeypatch.setattr(jit, "_KERNELS", None)
    monkeypatch.setattr(jit, "_KERNELS", jit.kernels() if compiled else False)
    pat, d, dom = set_up_grid(5)
    rhs = np.zeros(pat.n)
    rhs[[61, pat.n - 62]] = 1e-8  # active sets at both ends of the blocks
    dom.solve(rhs, 1.0, 1e-13)
    gathered = dom._rows[3:]
    assert all(g._edge.size for g in gathered)
    act = dom.perm[dom._rows[0]]
    rng = np.random.default_rng(0)
    d = d.copy()
    keep = gathered[0].blk.LOG
    for refills in (1, 3, keep + 2):
        for _ in range(refills):
            rows = np.unique(np.concatenate((rng.choice(act, 5, replace=False),
                                             [0, 1, pat.n - 1], rng.integers(0, pat.n, 3))))
            d[rows] *= 1.01
            assert dom.update_rows(d, rows)
        assert [g.blk.refilled(g._version) is not None for g in gathered] == \
            [refills <= keep] * 2
        for g in gathered:
            g.take()
            fresh = np.take(g.blk.flat, g._at)
            assert np.array_equal(g.vals.view(np.int64), fresh.view(np.int64))
    assert dom._rows[3:] == gathered
    assert (dom._jit is not None) == compiled


@NUMBA
def test_compiled_kept_set_test_decides_as_numpy(monkeypatch):
    """The compiled test of a kept set (``jitkernels.within_reach``) decides as NumPy's
    all(log(|c| / tau) / log_q <= field + 1) wherever it decides, and leaves the sources
    whose value lies at the bound itself (ties) to that test."""
    monkeypatch.setattr(jit, "_KERNELS", None)
    kern = jit.kernels()
    rng = np.random.default_rng(3)
    n, tau, log_q = 500, 1e-20, 0.05
    field = rng.integers(-1, 40, n).astype(np.int64)
    decided = {0: 0, 1: 0}
    for trial in range(400):
        big = rng.choice(n, rng.integers(1, 30), replace=False).astype(np.int64)
        f = field[big] + 1.0
        need = f + rng.uniform(-3.0, 0.4 if trial % 2 else 0.0, big.size)
        ac = tau * np.exp(need * log_q) * (1.0 + 1e-12)
        ac = np.maximum(ac, np.nextafter(tau, 1.0))  # sources: |c| > tau
        want = bool(np.all(np.log(ac / tau) / log_q <= f))
        got = kern.within_reach(big, ac, tau, log_q, field, front.SLACK)
        assert got in (-1, 0, 1)
        if got >= 0:
            assert bool(got) == want
            decided[got] += 1
    assert min(decided.values()) > 50
    big = np.array([7], np.int64)
    at_bound = tau * np.exp((field[7] + 1.0) * log_q)  # need within rounding of the bound
    assert kern.within_reach(big, np.array([at_bound]), tau, log_q, field, front.SLACK) == -1


@NUMBA
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_compiled_build_same_sets(monkeypatch, seed):
    """The compiled active-set build (``jitkernels.reach_build``) gives the NumPy code's sets,
    reaches and refusals past the limit, on a grid graph with random sources and reaches."""
    monkeypatch.setattr(jit, "_KERNELS", None)
    kern = jit.kernels()
    side = 60
    g = sp.csr_matrix(sp.kron(sp.eye(side), sp.diags([1.0, 1.0], [-1, 1], (side, side))) +
                      sp.diags([1.0, 1.0], [-side, side], (side * side, side * side)))
    rows, cols = g.nonzero()
    rng = np.random.default_rng(seed)
    for limit in (1e9, 400.5):
        big = rng.choice(side * side, 12, replace=False).astype(np.int64)
        r = rng.integers(2, 9, big.size).astype(np.int64)
        got = []
        for k in (False, kern):
            monkeypatch.setattr(jit, "_KERNELS", k)
            reach = front.Reach(side * side, rows, cols)
            act = reach._build(big, r, limit)
            got.append((None if act is None else act.tolist(), reach._field.tolist()))
        assert got[0] == got[1]
        assert (got[0][0] is None) == (limit < 1000)


@pytest.mark.parametrize("compiled", [False, True])
def test_each_build_of_a_kept_reach_is_a_fresh_one(monkeypatch, compiled):
    """Active sets built one after another on one Reach equal those of a fresh Reach for the
    same sources: nothing of a build (its marks or reaches) is left for the next."""
    monkeypatch.setattr(jit, "_KERNELS", jit.kernels() if compiled else False)
    side = 40
    g = sp.csr_matrix(sp.kron(sp.eye(side), sp.diags([1.0, 1.0], [-1, 1], (side, side))) +
                      sp.diags([1.0, 1.0], [-side, side], (side * side, side * side)))
    rows, cols = g.nonzero()
    rng = np.random.default_rng(5)
    kept = front.Reach(side * side, rows, cols)
    for _ in range(6):
        big = np.sort(rng.choice(side * side, 8, replace=False)).astype(np.int64)
        r = rng.integers(1, 6, big.size).astype(np.int64)
        want = front.Reach(side * side, rows, cols)._build(big, r.copy(), 1e9)
        assert kept._build(big, r.copy(), 1e9).tolist() == want.tolist()
