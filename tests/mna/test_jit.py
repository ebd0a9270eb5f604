"""The compiled kernels (mna/jit.py) against the NumPy code they stand in for.

The kernels add in the NumPy code's order without fastmath, so both paths give the same
accepted points bit for bit (then the crossings are equal too); the tests assert that, and
the crossings within 1e-3 of the crossing tolerance, as the project states its criterion.
"""

import importlib.util
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import cnnpath
from cnnpath.flows.solve import solve_one_wave
from cnnpath.mna import jit
from cnnpath.mna.dominant import DominantJacobian
from cnnpath.netlist.maps import from_free
from waveforms import crossing_times, crossing_tolerance

ROOT = Path(__file__).resolve().parents[2]
ROOM = ROOT / "examples" / "room.png"


def numba_usable():
    """numba can be imported and CNNPATH_JIT is not 0: found without importing numba, since
    a ``jit.kernels()`` call at collection would load the kernels for the whole session."""
    return jit.enabled() and importlib.util.find_spec("numba") is not None


needs_numba = pytest.mark.skipif(not numba_usable(),
                                 reason="numba is not installed or CNNPATH_JIT=0")


def both_paths(monkeypatch, run):
    """``run()`` with the NumPy code, then with the kernels (objects built inside ``run``)."""
    monkeypatch.setattr(jit, "MIN_SIZE", 0)  # the kernels on the small arrays too
    monkeypatch.setattr(jit, "_KERNELS", None)  # loaded here, unloaded after the test
    kern = jit.kernels()
    monkeypatch.setattr(jit, "_KERNELS", False)
    ref = run()
    monkeypatch.setattr(jit, "_KERNELS", kern)
    return ref, run()


def grid_run(n, tstop=1e-6):
    m = np.ones((n, n), dtype=bool)
    return cnnpath.simulate(cnnpath.compile_map(m, (n // 2, n // 2), tstop=tstop))


def cell_columns(res):
    """The columns of the cells' state voltages v(n<row>_<column>)."""
    return [k for k, name in enumerate(res.names) if re.fullmatch(r"v\(n\d+_\d+\)", name)]


def assert_crossings_close(t, a, b):
    """Crossings of 1.2 V of the waves a, b (P, N) at times t: both or neither, within 1e-3
    of the tolerance max(0.5 ns, 0.3 %)."""
    ca, cb = crossing_times(t, a), crossing_times(t, b)
    assert np.array_equal(np.isnan(ca), np.isnan(cb))
    hit = ~np.isnan(ca)
    assert hit.any()
    assert (np.abs(ca[hit] - cb[hit]) <= 1e-3 * crossing_tolerance(ca[hit])).all()


POINT_KERNELS = ("law_residual", "newton_residual", "within_bound", "diagonal_margin",
                 "newton_step", "rb_solve_rhs", "row_ratios", "refill_rows", "lte_differences",
                 "lte_steps", "charges_currents")


def spy(monkeypatch, names):
    """Count the calls of the kernels ``names`` (wrapped in the kernels' module)."""
    from cnnpath.mna import jitkernels

    calls = dict.fromkeys(names, 0)
    for name in names:
        def counted(*args, _f=getattr(jitkernels, name), _name=name):
            calls[_name] += 1
            return _f(*args)
        monkeypatch.setattr(jitkernels, name, counted)
    return calls


@needs_numba
@pytest.mark.parametrize("n", [20, 40])
def test_grid_same_points(monkeypatch, n):
    calls = spy(monkeypatch, POINT_KERNELS)
    ref, got = both_paths(monkeypatch, lambda: grid_run(n))
    assert min(calls.values()) > 0  # the whole-array point's kernels ran
    assert ref.stats["accepted"] == got.stats["accepted"]
    assert ref.stats["jacobi_sweeps"] == got.stats["jacobi_sweeps"] > 0
    assert ref.names == got.names
    np.testing.assert_array_equal(got.data, ref.data)  # bit for bit
    cols = cell_columns(ref)
    assert len(cols) == n * n
    assert_crossings_close(ref.data[:, 0], ref.data[:, cols], got.data[:, cols])


@needs_numba
def test_warm_started_solves_same_points(monkeypatch):
    """Runs whose sweeps start from the last run's solutions (``warm_start``, as hardware
    mode's waves do): the compiled whole solve (``rb_solve``) gives the NumPy code's points
    and sweep counts bit for bit, on the cold first run and the warm second."""
    from cnnpath.mna import Simulator

    circuit = cnnpath.compile_map(np.ones((20, 20), dtype=bool), (10, 10), tstop=4e-7)

    def run():
        sim = Simulator(circuit)
        got = []
        for _ in range(2):
            res = sim.tran(1e-9, 4e-7, uic=True, warm_start="wave")
            got.append((res.states, res.stats["jacobi_sweeps"]))
        return got
    ref, got = both_paths(monkeypatch, run)
    assert got[1][1] < got[0][1]  # the warm run sweeps less
    for (a, sa), (b, sb) in zip(ref, got):
        assert sa == sb
        np.testing.assert_array_equal(b, a)


def counters(stats):
    """The engine's counters (every entry but the times: wall, compile, build)."""
    return {k: v for k, v in stats.items() if not k.endswith("_time")}


def count_front_solves(monkeypatch):
    """A list that gets one entry per front solve (``DominantJacobian._front_sweeps``)."""
    calls = []
    sweep = DominantJacobian._front_sweeps

    def counted(self, *args):
        calls.append(1)
        return sweep(self, *args)
    monkeypatch.setattr(DominantJacobian, "_front_sweeps", counted)
    return calls


@needs_numba
def test_front_grid_same_points(monkeypatch):
    """The front's sweeps (CNNPATH_FRONT=1): the kernels over the gathered rows give the
    NumPy code's accepted points bit for bit."""
    monkeypatch.setenv("CNNPATH_FRONT", "1")
    calls = count_front_solves(monkeypatch)

    def run():
        before = len(calls)
        return grid_run(40), len(calls) - before
    (ref, ref_front), (got, got_front) = both_paths(monkeypatch, run)
    assert ref_front == got_front > 0  # (40 measured)
    assert counters(ref.stats) == counters(got.stats)
    np.testing.assert_array_equal(got.data, ref.data)


@needs_numba
def test_front_one_wave_same_crossings(monkeypatch):
    """A one-wave solve on a 40 x 40 map with 10 % obstacles, front on: the same counters
    and crossings bit for bit, NumPy code or kernels."""
    monkeypatch.setenv("CNNPATH_FRONT", "1")
    rng = np.random.default_rng(3)
    free = rng.random((40, 40)) >= 0.1
    free[0, :] = free[:, 0] = free[-1, :] = free[:, -1] = True
    ref, got = both_paths(monkeypatch, lambda: solve_one_wave(
        from_free(free, "test"), [(0, 0)], (39, 39))[0])
    assert ref.reached and got.path == ref.path
    assert counters(got.engine) == counters(ref.engine) and ref.engine["front_solves"] > 0
    np.testing.assert_array_equal(got.crossings, ref.crossings)


@needs_numba
def test_room_one_wave_same_path(monkeypatch):
    ref, got = both_paths(monkeypatch, lambda: cnnpath.solve(
        str(ROOM), "2,40", "5,5", mode="one-wave"))
    assert ref.reached and got.reached
    assert got.path == ref.path
    for key in ("accepted", "newton_iterations", "jacobi_sweeps"):
        assert got.engine[key] == ref.engine[key]
    np.testing.assert_array_equal(got.crossings, ref.crossings)


SCRIPT = """
import json, sys
{hide}
import numpy as np
import cnnpath
from cnnpath.mna import jit
m = np.ones((12, 12), dtype=bool)
res = cnnpath.simulate(cnnpath.compile_map(m, (6, 6), tstop=3e-7))
imported = "numba" in sys.modules
kern = jit.kernels() if imported else None
stats = {{}}
if kern is not None:
    for f in (kern.rb_solve_rhs, kern.pwl_keep, kern.front_solve, kern.newton_residual,
              kern.within_bound, kern.newton_step, kern.diagonal_margin):
        s = f.stats
        stats[f.__name__] = [sum(s.cache_hits.values()), sum(s.cache_misses.values())]
print(json.dumps({{"kernels": kern is not None, "numba": imported,
                  "accepted": res.stats["accepted"], "last": res.data[-1].tolist(),
                  "stats": stats}}))
"""


def child(env_extra, hide=False):
    """The SCRIPT's 12 x 12 grid (below ``jit.MIN_SIZE``) in a fresh process."""
    env = {k: v for k, v in os.environ.items() if k != "CNNPATH_JIT"}
    env.update(PYTHONPATH=str(ROOT), **env_extra)
    code = SCRIPT.format(hide="sys.modules['numba'] = None" if hide else "")
    p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                       timeout=600)
    assert p.returncode == 0, p.stderr[-2000:]
    return json.loads(p.stdout.splitlines()[-1])


def test_numpy_path_without_numba():
    """CNNPATH_JIT=0 and a missing numba both run the NumPy code, with the same numbers."""
    off = child({"CNNPATH_JIT": "0"})
    hidden = child({"CNNPATH_JIT": "1"}, hide=True)
    assert not off["kernels"] and not off["numba"]
    assert not hidden["kernels"]
    assert off["accepted"] == hidden["accepted"] > 0
    assert off["last"] == hidden["last"]


def test_small_array_does_not_import_numba():
    """Below jit.MIN_SIZE (CNNPATH_JIT unset) the NumPy code runs and numba's start-up is not
    paid; CNNPATH_JIT=1 forces the kernels there (the other tests)."""
    got = child({})
    assert not got["numba"] and not got["stats"]


@needs_numba
def test_cache_second_process_compiles_nothing(tmp_path):
    """A fresh cache: the first process compiles each kernel, the second loads them all
    (the front on: its kernels run too)."""
    env = {"NUMBA_CACHE_DIR": str(tmp_path), "CNNPATH_JIT": "1", "CNNPATH_FRONT": "1"}
    first, second = child(env), child(env)
    assert first["kernels"] and second["kernels"]
    assert first["last"] == second["last"]
    assert len(first["stats"]) == 7
    for name, (hits, misses) in first["stats"].items():
        assert misses >= 1, name
    for name, (hits, misses) in second["stats"].items():
        assert (hits, misses) == (1, 0), name
    assert list(tmp_path.rglob("*.nbc"))


@needs_numba
def test_kernels_load_once_the_numpy_code_has_done_start_work(monkeypatch):
    """Unforced, a large array gets the kernels only after START_WORK element-passes."""
    monkeypatch.delenv("CNNPATH_JIT", raising=False)
    monkeypatch.setattr(jit, "_KERNELS", None)
    monkeypatch.setattr(jit, "_work", 0.0)
    monkeypatch.setattr(jit, "START_WORK", 1000.0)
    monkeypatch.setattr(jit, "START_WORK_IMPORTED", 1000.0)  # numba may be imported here
    big = jit.MIN_SIZE
    assert jit.kernels(big, work=600) is None
    assert jit.kernels(big - 1, work=600) is None  # a small array's work does not count
    assert jit.kernels(big, work=600) is not None
    assert jit.kernels(big) is not None
    assert jit.kernels(big - 1) is None


@needs_numba
def test_kernels_wait_less_once_numba_is_imported(monkeypatch):
    """With numba imported already (the compiled MOS load's), only START_WORK_IMPORTED
    element-passes are waited for; without it, START_WORK."""
    import sys

    import numba  # noqa: F401
    monkeypatch.delenv("CNNPATH_JIT", raising=False)
    monkeypatch.setattr(jit, "_KERNELS", None)
    monkeypatch.setattr(jit, "_work", 0.0)
    monkeypatch.setattr(jit, "START_WORK", 1e6)
    monkeypatch.setattr(jit, "START_WORK_IMPORTED", 1000.0)
    big = jit.MIN_SIZE
    with monkeypatch.context() as m:
        m.delitem(sys.modules, "numba")  # as in a process that has not imported it
        assert jit.kernels(big, work=1200) is None and jit._KERNELS is None
    assert jit.kernels(big) is not None


@needs_numba
def test_switch_to_kernels_mid_run_same_points(monkeypatch):
    """Kernels loaded part way through a run (START_WORK reached) change no number."""
    monkeypatch.delenv("CNNPATH_JIT", raising=False)
    monkeypatch.setattr(jit, "MIN_SIZE", 0)
    monkeypatch.setattr(jit, "_KERNELS", False)
    ref = grid_run(20)
    monkeypatch.setattr(jit, "_KERNELS", None)
    monkeypatch.setattr(jit, "_work", 0.0)
    for name in ("START_WORK", "START_WORK_IMPORTED"):  # numba may be imported here
        monkeypatch.setattr(jit, name, 0.3 * ref.stats["jacobi_sweeps"] * 400)
    got = grid_run(20)
    assert jit._KERNELS  # loaded during the run
    np.testing.assert_array_equal(got.data, ref.data)


def diagonal_grid(side, rng):
    """(matrix stored by diagonals, its CSC pattern) of a side x side 5-point Jacobian whose
    row sums are 0.1 to 0.3 of its diagonal (``test_front.grid_jacobian``)."""
    from cnnpath.mna.kernels import DiagonalLayout, DiagonalMatrix
    from test_front import _Pattern, grid_jacobian

    m, d = grid_jacobian(side, rng, ratio=rng.uniform(0.1, 0.3))
    pat = _Pattern(m)
    cols = np.repeat(np.arange(pat.n), np.diff(pat.indptr))
    layout = DiagonalLayout.of(pat.indices, cols, (pat.n, pat.n))
    return DiagonalMatrix(layout, pat.data), pat, d


def bits(a):
    """The bit patterns of a float array (tells -0.0 from 0.0)."""
    return np.asarray(a, np.float64).view(np.int64)


@needs_numba
@pytest.mark.parametrize("seed", range(3))
def test_point_kernels_give_the_numpy_bits(seed):
    """The whole-array point's kernels against the NumPy code they replace, on random
    states with signed zeros, at and across the tolerances: residual, |x|, its extremes,
    Newton's test, Varah's bound (``DominantJacobian.within``) and its diagonal statistics,
    the trial's charges and currents, the scaled right-hand side."""
    from cnnpath.mna.kernels import add_matvec
    from cnnpath.mna.newton import QUIET, Tolerances, TolVec

    kern = jit.kernels()
    rng = np.random.default_rng(seed)
    jl, pat, d = diagonal_grid(30, rng)
    n = pat.n
    x = rng.uniform(0.0, 1.75, n)
    x[rng.integers(0, n, 20)] = -0.0
    f0, fnl = rng.normal(0, 1e-4, n), rng.normal(0, 1e-4, n)
    fnl[:50] = -f0[:50]  # sums of +-0
    F, abs_x = np.empty(n), np.empty(n)
    lo, hi = kern.newton_residual(f0, fnl, jl.offsets, jl.data, x, F, abs_x)
    ref = f0 + fnl
    add_matvec(jl, x, ref)
    assert (bits(F) == bits(ref)).all() and (bits(abs_x) == bits(np.abs(x))).all()
    assert (lo, hi) == (np.abs(x).min(), np.abs(x).max())
    y = x.copy()
    y[7] = np.nan
    assert all(np.isnan(kern.newton_residual(f0, fnl, jl.offsets, jl.data, y, np.empty(n),
                                             np.empty(n))))

    tol = Tolerances(type("S", (), {"is_voltage": rng.random(n) < 0.9})())
    full = tol.tolerance(x, np.abs(x))
    quick = tol.reltol * lo + tol.atol_min
    seen = set()
    for spread in (0.5, 0.999, 1.0, 1.001, 3.0):
        x_new = x + full * spread * rng.choice([-1.0, 1.0], n) * (rng.random(n) < 0.3)
        x_new[3] = x[3] + full[3] if spread == 1.0 else x_new[3]  # exactly at the tolerance
        want = tol.converged(x_new, x, abs_x, lo)
        assert kern.converged(x_new, x, abs_x, tol.reltol, tol.atol, quick) == want
        seen.add(want)
    assert seen == {True, False}

    dom = DominantJacobian(pat)
    assert dom.setup(pat.data, d, None, "k", False) is not None
    kernels_of = {False: None, True: kern}
    seen = set()
    for scale in (1.0, QUIET):
        tv = TolVec(tol, abs_x, scale, lo, hi)
        for level in 10.0 ** np.arange(-20.0, -3.0, 0.25):
            rhs = rng.normal(0.0, level, n)
            rhs[rng.integers(0, n)] = 20 * level
            got = {}
            for on in (False, True):
                dom._jit = kernels_of[on]
                got[on] = dom.within(rhs, d, tv)
            assert got[True] == got[False]
            seen.add(got[True])
    assert seen == {True, False}
    rhs = np.full(n, 1e-30)
    rhs[n // 2] = np.nan  # max |F| is then NaN: no bound holds
    for on in (False, True):
        dom._jit = kernels_of[on]
        assert not dom.within(rhs, d, TolVec(tol, abs_x, 1.0, lo, hi))
    for case in range(3):  # within's diagonal statistics: |d|, min(|d| - r), max |d|
        dd = d * rng.choice([-1.0, 1.0], n)
        dd[:3] = -0.0
        if case == 1:
            dd[5] = dom.offsum[5]  # a margin of +0.0
        if case == 2:
            dd[n // 2] = np.nan
        ad = np.empty(n)
        margin, ad_max = kern.diagonal_margin(dd, dom.offsum, ad)
        ref = np.abs(dd)
        assert (bits(ad) == bits(ref)).all()
        want = (float((ref - dom.offsum).min()), float(ref.max()))
        assert bits([margin, ad_max]).tolist() == bits(want).tolist() if case < 2 else \
            np.isnan([margin, ad_max]).all()
    caps = rng.permutation(n)[: n // 2]  # the trial's charges and currents
    cval = rng.uniform(1e-15, 1e-13, len(caps))
    hist = rng.normal(0.0, 1e-6, len(caps))
    hist[:4] = -0.0
    for ag0 in (0.0, -0.0, 1e9, 3.7e9):
        q0, ccap0 = np.empty(len(caps)), np.empty(len(caps))
        kern.charges_currents(cval, caps, x, ag0, hist, q0, ccap0)
        q_ref = cval * x[caps]
        assert (bits(q0) == bits(q_ref)).all()
        assert (bits(ccap0) == bits(ag0 * q_ref + hist)).all()
    a = np.abs(rng.normal(0.0, 1.0, n))  # the front's count of sources above tau
    a[rng.integers(0, n, 9)] = np.nan
    for tau in (0.0, 0.5, 2.0, np.inf):
        above = int((a > tau).sum())
        for limit in (0, above - 1, above, above + 0.5, float(n)):
            got = kern.count_above(a, tau, limit)
            assert got == (above if above <= limit else int(np.floor(limit)) + 1)
    c, ac = np.empty(n), np.empty(n)
    rhs = rng.normal(0.0, 1e-6, n)
    rhs[:5] = -0.0
    assert kern.scaled_rhs(rhs, dom.perm, dom.inv_d, c, ac)
    c_ref = np.take(rhs, dom.perm) * dom.inv_d
    assert (bits(c) == bits(c_ref)).all() and (bits(ac) == bits(np.abs(c_ref))).all()
    rhs[9] = np.inf
    assert not kern.scaled_rhs(rhs, dom.perm, dom.inv_d, c, ac)


@needs_numba
@pytest.mark.parametrize("seed", range(3))
def test_fused_solve_and_update_give_the_numpy_bits(seed):
    """The fused kernels of a whole-array Newton iteration against the NumPy code on random
    states: ``rb_solve_rhs`` (the scaled right-hand side, the front's count and the
    red-black solve in one call) gives ``DominantJacobian.solve``'s solutions, sweeps and
    front solves bit for bit, on the front and off it, and the separate kernels' results;
    ``newton_step`` gives x - y, its finiteness and Newton's test (both outcomes)."""
    from cnnpath.mna.dominant import EPS, MAX_SWEEPS
    from cnnpath.mna.newton import Tolerances

    kern = jit.kernels()
    rng = np.random.default_rng(seed)
    _, pat, d = diagonal_grid(52, rng)  # above front.MIN_SIZE: the front is kept
    n = pat.n
    doms = {}
    for on in (False, True):
        dom = doms[on] = DominantJacobian(pat)
        assert dom.setup(pat.data, d, None, "k", False) is not None
        dom._jit = kern if on else None
    assert doms[True]._reach is not None
    kinds = set()
    for level in (1e-9, 1e-6, 1e-3):  # |c| about 1e3 |rhs| here
        # a few sources (the front), many (the full sweeps after the count or its set)
        for sources, budget in ((3, 1e4), (3, 1e3), (40, 1e4), (40, 0.0), (n, 1e-4), (n, 0.0)):
            rhs = np.zeros(n)
            at = rng.choice(n, sources, replace=False)
            rhs[at] = rng.normal(0.0, level, sources)
            before = {on: dom.front_solves for on, dom in doms.items()}
            got = {on: dom.solve(rhs, 1.75, budget * level) for on, dom in doms.items()}
            assert (bits(got[True]) == bits(got[False])).all()
            assert doms[True].sweeps == doms[False].sweeps
            assert doms[True].front_solves == doms[False].front_solves
            kinds.add(doms[True].front_solves > before[True])
    assert kinds == {True, False}

    dom = doms[True]  # the kernel against the separate passes it fuses
    m, nr = len(dom.perm), dom.n_red
    br, bb = dom._blocks
    rhs = rng.normal(0.0, 1e-6, n)
    rhs[:5] = -0.0
    c_ref, ac_ref = np.empty(m), np.empty(m)
    assert kern.scaled_rhs(rhs, dom.perm, dom.inv_d, c_ref, ac_ref)
    tau = float(np.sort(ac_ref)[-30])
    above = kern.count_above(ac_ref, tau, float(m))
    for limit, front in ((float(above), True), (above - 1.0, True), (float(m), False)):
        outs = []
        for fused in (True, False):
            c, ac = np.empty(m), np.empty(m)
            y_old, y, red, out = np.zeros(m - nr), np.empty(m - nr), np.empty(nr), np.empty(n)
            args = (br.offsets, br._data, bb.offsets, bb._data, y_old, y, red, 1.75,
                    dom.gamma, EPS, MAX_SWEEPS, dom._red, dom._black, out)
            if fused:
                res = kern.rb_solve_rhs(rhs, dom.perm, dom.inv_d, c, ac, front, tau, limit,
                                        nr, *args)
                assert (bits(c) == bits(c_ref)).all() and (bits(ac) == bits(ac_ref)).all()
                if limit >= above and front:
                    assert res == (0, -3)
                    break
            else:
                res = kern.rb_solve(c_ref[:nr], c_ref[nr:], *args)
            outs.append((res, bits(out)))
        if len(outs) == 2:
            assert outs[0][0] == outs[1][0] and outs[0][0][1] >= 0
            assert (outs[0][1] == outs[1][1]).all()

    x = rng.uniform(0.0, 1.75, n)  # Newton's update and test
    x[rng.integers(0, n, 20)] = -0.0
    abs_x = np.abs(x)
    lo = float(abs_x.min())
    tol = Tolerances(type("S", (), {"is_voltage": rng.random(n) < 0.9})())
    full = tol.tolerance(x, abs_x)
    quick = tol.reltol * lo + tol.atol_min
    seen = set()
    for spread in (0.0, 0.5, 0.999, 1.0, 1.001, 3.0):
        y = full * spread * rng.choice([-1.0, 1.0], n) * (rng.random(n) < 0.3)
        y[3] = -full[3] if spread == 1.0 else y[3]  # exactly at the tolerance
        y[4] = -0.0
        ref = x - y
        for check in (False, True):
            x_new = np.empty(n)
            got = kern.newton_step(x, y, x_new, check, abs_x, tol.reltol, tol.atol, quick)
            assert (bits(x_new) == bits(ref)).all()
            want = int(check and tol.converged(ref, x, abs_x, lo))
            assert got == want
            seen.add(got)
    assert seen == {0, 1}
    for bad in (np.nan, np.inf, -np.inf):
        y = np.zeros(n)
        y[n // 3] = bad
        assert kern.newton_step(x, y, np.empty(n), True, abs_x, tol.reltol, tol.atol,
                                quick) == -1

    a = rng.normal(0.0, 1.0, 50)  # the memos' comparison (``jit.same``): np.array_equal's
    seen = set()
    for b in (a.copy(), a[:49], np.where(a > 0, a, -a)):
        for case, at in (("same", 0), ("zeros", 7), ("nan", 7), ("nan", 49), ("other", 0),
                         ("other", 49)):  # at the first, an inner and the last entry
            u, w = a.copy(), b.copy()
            if at < len(w) and case == "zeros":  # +0.0 against -0.0: equal
                u[at], w[at] = 0.0, -0.0
            elif at < len(w) and case == "nan":  # a NaN equals nothing, itself neither
                u[at] = w[at] = np.nan
            elif at < len(w) and case == "other":
                w[at] = u[at] + 2.5
            want = bool(np.array_equal(u, w))
            assert kern.equal(u, w) == jit.same(u, w) == want
            seen.add(want)
    assert seen == {True, False}


@needs_numba
def test_compiled_nonlinear_diagonal_gives_the_numpy_bits(monkeypatch):
    """A cell array's B-source diagonal and its finiteness (``NlJacobian.finite`` by
    ``plus_zero``): the NumPy code's diagonal bit for bit (-0.0 made +0.0) and its verdict
    on NaN and infinite derivatives."""
    from cnnpath.mna import Simulator
    from cnnpath.mna.kernels import finite

    system = Simulator(cnnpath.compile_map(np.ones((6, 6), dtype=bool), (3, 3),
                                           tstop=1e-7)).system
    assert system.nl_diag_plain and not system.nl_offdiag
    rng = np.random.default_rng(3)
    _, ders = system.nonlinear(rng.uniform(0.0, 1.75, system.n))
    kern = jit.kernels()
    for bad in (None, -0.0, np.nan, np.inf):
        der = ders[0].copy()
        if bad is not None:
            der[5] = bad
        ref = system.jacobian_nl_diag([der])
        with monkeypatch.context() as m:
            m.setattr(jit, "_KERNELS", False)
            want = system.nl_jacobian([der]).finite()
        jnl = system.nl_jacobian([der])
        got = jnl.finite()
        assert got == want == finite(ref) == (bad is None or bad == 0.0)
        assert (bits(jnl.diag) == bits(ref)).all()
        if bad is not None and bad == 0.0:
            assert bits(jnl.diag)[5] == 0  # +0.0
    assert jit._KERNELS is kern


@needs_numba
def test_fused_law_and_residual_give_the_numpy_bits(monkeypatch):
    """A whole-array iteration's B sources and residual in one call (``System.law_residual``)
    against the NumPy law (``System.nonlinear`` without kernels) and residual, state after
    state: the same F, |x| and its extremes, derivative arrays (the same object while no cell
    leaves its segment), Jacobian diagonal and its finiteness, and the evaluation's memo (a
    repeat of the same array takes the remembered result), with signed zeros and a NaN."""
    from cnnpath.mna import Simulator
    from cnnpath.mna.kernels import add_matvec
    from cnnpath.mna.linsolve import LinearSolver

    monkeypatch.setattr(jit, "MIN_SIZE", 0)
    kern = jit.kernels()
    calls = spy(monkeypatch, ("law_residual",))
    circuit = cnnpath.compile_map(np.ones((8, 8), dtype=bool), (4, 4), tstop=1e-7)
    fused, ref = Simulator(circuit).system, Simulator(circuit).system
    for g in ref.bgroups:
        g.use_kernels(None)  # the NumPy law
    n = fused.n
    jl = LinearSolver(fused).linear_part(1e-6)[1]
    rng = np.random.default_rng(5)
    f0 = rng.normal(0.0, 1e-4, n)
    x = rng.uniform(0.0, 1.75, n)
    states = [x, x, x + 1e-9, x + 1e-9]  # the first two set the law's kept segments up
    moved = rng.uniform(0.0, 1.75, n)
    moved[:7] = -0.0
    states += [moved, moved, moved.copy(), moved + 0.3]
    nan = moved + 0.3
    nan[9] = np.nan
    w = moved + 0.45

    def bumped():  # the last array again, changed in place: no repeat
        w[3] += 0.5
        return w
    # a strided array takes the NumPy code, whose new slopes have no diagonal formed yet
    states += [nan, w, bumped, np.repeat(moved + 0.6, 2)[::2], moved + 0.1]
    numpy_law = {0, 2, 11}  # the law's first call, the one that hands it the kernels
    last, new_ders = None, 0
    for k, x in enumerate(states):
        x = x() if callable(x) else x
        F, abs_x = np.empty(n), np.empty(n)
        got = fused.law_residual(x, kern, f0, jl, F, abs_x)
        assert (got is None) == (k in numpy_law)
        if got is None:
            fnl, ders = fused.nonlinear(x)
            lo, hi = kern.newton_residual(f0, fnl, jl.offsets, jl.data, x, F, abs_x)
        else:
            ders, lo, hi = got
        fnl_r, ders_r = ref.nonlinear(x)
        F_r = f0 + fnl_r
        add_matvec(jl, x, F_r)
        assert (bits(F) == bits(F_r)).all() and (bits(abs_x) == bits(np.abs(x))).all()
        if np.isnan(x).any():
            assert np.isnan(lo) and np.isnan(hi)
        else:
            assert (lo, hi) == (np.abs(x).min(), np.abs(x).max())
        assert len(ders) == 1 and (bits(ders[0]) == bits(ders_r[0])).all()
        if last is not None:  # a new derivative array exactly where the NumPy law made one
            assert (ders[0] is last[0][0]) == (ders_r[0] is last[1][0])
            new_ders += got is not None and ders[0] is not last[0][0]
        last = ders, ders_r
        jnl, jnl_r = fused.nl_jacobian(ders), ref.nl_jacobian(ders_r)
        with monkeypatch.context() as m:
            m.setattr(jit, "_KERNELS", False)
            fin_r = jnl_r.finite()
        assert jnl.finite() == fin_r
        assert (bits(jnl.diag) == bits(jnl_r.diag)).all()
    # the law ran compiled at every new array past those (a repeat of the very array is
    # the memo's), and cells left their segments there
    assert calls["law_residual"] == 8 and new_ders >= 2
    # a slope that is not finite (a segment steeper than floating point holds): status 2
    from cnnpath.devices.pwl import PwlEvaluator

    with np.errstate(all="ignore"):
        law = PwlEvaluator([0.0, 1e-300, 1.0], [0.0, 1e300, 1e300])
    x = np.resize([0.5, 0.5e-300, 2.0, -1.0], n)
    slope, icpt = np.zeros(n), np.zeros(n)
    lo, hi = np.full(n, 0.4), np.full(n, 0.6)  # the x of 0.5 stay inside their kept segment
    val, new, diag, x_copy, F, abs_x = (np.empty(n) for _ in range(6))
    status, _, _ = kern.law_residual(x, slope, icpt, lo, hi, *law.tables, val, new, diag,
                                     x_copy, f0, jl.offsets, jl.data, F, abs_x)
    want = law.seg_slope[np.searchsorted(law.xs, x, side="right")]
    want[x == 0.5] = 0.0
    assert status == 2 and not np.isfinite(want).all()
    assert (bits(new) == bits(want)).all() and (bits(diag) == bits(0.0 + want)).all()
    assert (bits(x_copy) == bits(x)).all()


def _numpy_and_compiled_solvers(rng):
    """(pattern, diagonal, {False: solver on the NumPy code, True: on the kernels}) of a
    30 x 30 ``diagonal_grid``, both set up."""
    _, pat, d = diagonal_grid(30, rng)
    doms = {}
    for on in (False, True):
        dom = doms[on] = DominantJacobian(pat)
        assert dom.setup(pat.data, d, None, "k", False) is not None
        dom._jit = jit.kernels() if on else None
    return pat, d, doms


@needs_numba
def test_compiled_row_update_gives_the_numpy_blocks():
    """A diagonal that changed at a few rows (``DominantJacobian.setup``'s partial update):
    the compiled update gives the NumPy code's ratios, contraction, 1/d, block values and
    refilled rows bit for bit, and refuses a row that is no longer dominant alike."""
    rng = np.random.default_rng(5)
    pat, d, doms = _numpy_and_compiled_solvers(rng)
    for step in range(4):
        d2 = d.copy()
        rows = rng.choice(pat.n, 60, replace=False)
        d2[rows] *= rng.uniform(0.9, 1.3, len(rows))
        if step == 3:
            d2[rows[0]] = 1e-9  # no longer dominant
        before = [blk.version for blk in doms[False]._blocks]
        got = {on: dom.setup(pat.data, d2, None, "k", False) is not None
               for on, dom in doms.items()}
        assert got[True] == got[False] == (step != 3)
        a, b = doms[False], doms[True]
        assert (a.gamma, a.rho) == (b.gamma, b.rho)
        for u, v in ((a._ratio, b._ratio), (a.inv_d, b.inv_d)):
            assert (bits(u) == bits(v)).all()
        for ba, bb, v in zip(a._blocks, b._blocks, before):
            assert (bits(ba.flat) == bits(bb.flat)).all()
            assert ba.version == bb.version
            if step != 3:
                assert len(ba.refilled(v)) and np.array_equal(ba.refilled(v), bb.refilled(v))
        d = d2 if step != 3 else d


@needs_numba
def test_compiled_bounded_row_update_gives_the_numpy_blocks():
    """A diagonal that changed at a few rows taken up by bounds (``update_rows``, the latent
    points' slopes): the compiled update gives the NumPy code's raised maxima, contraction,
    ratios, 1/d, block values and refilled rows bit for bit, a row whose ratio fell keeping
    the old maxima, and refuses a row that is no longer dominant alike."""
    rng = np.random.default_rng(8)
    pat, d, doms = _numpy_and_compiled_solvers(rng)
    for step in range(6):
        rows = np.unique(rng.choice(pat.n, 40, replace=False))
        d = d.copy()
        d[rows] *= rng.uniform(0.8, 1.2, len(rows))  # some ratios raised, some lowered
        if step == 5:
            d[rows[0]] = 1e-9  # no longer dominant
        before = [blk.version for blk in doms[False]._blocks]
        got = {on: dom.update_rows(d, rows) for on, dom in doms.items()}
        assert got[True] == got[False] == (step != 5)
        if step == 5:
            break
        a, b = doms[False], doms[True]
        assert (a.gamma, a.rho, a._rho_rb) == (b.gamma, b.rho, b._rho_rb)
        for u, v in ((a._ratio, b._ratio), (a.inv_d, b.inv_d)):
            assert (bits(u) == bits(v)).all()
        for ba, bb, v in zip(a._blocks, b._blocks, before):
            assert (bits(ba.flat) == bits(bb.flat)).all()
            assert ba.version == bb.version
            assert np.array_equal(ba.refilled(v), bb.refilled(v))
    assert doms[True].rho >= doms[True]._ratio.max()  # the maxima are bounds


@needs_numba
@pytest.mark.parametrize("order", [1, 2])
def test_compiled_truncation_step_gives_the_numpy_step(monkeypatch, order):
    """``integration.truncation_step`` at orders 1 and 2 by the kernels: the same step and
    capacitor as the NumPy code on random charges (ties, a NaN), with and without the cap
    whose bound may decide without the per-capacitor quotients (both outcomes met)."""
    from cnnpath.mna.integration import truncation_step

    kern = jit.kernels()
    monkeypatch.setattr(jit, "MIN_SIZE", 0)
    calls = spy(monkeypatch, ("lte_steps",))
    rng = np.random.default_rng(9)
    n = 500
    tols = (1e-3, 1e-12, 1e-14, 7.0)  # reltol, abstol, chgtol, trtol
    decided = set()
    for case in range(40):
        q1 = rng.uniform(0, 2e-14, n)
        qs = [q1 + rng.normal(0, 10.0 ** -rng.uniform(15, 21), n), q1,
              q1 - rng.normal(0, 10.0 ** -rng.uniform(15, 21), n),
              q1 - rng.normal(0, 10.0 ** -rng.uniform(15, 21), n)]
        if case % 10 == 9:
            qs[0][rng.integers(0, n)] = np.nan
        if case % 10 == 8:
            qs[0][:] = qs[1] = qs[2] = qs[3] = q1  # every difference 0: the first capacitor
        i0, i1 = rng.normal(0, 1e-6, n), rng.normal(0, 1e-6, n)
        deltas = list(1e-9 * rng.uniform(0.2, 2, 3))
        for cap in (None, 1e-12, 1e-9, 1e-6):
            got = {}
            for on in (False, True):
                monkeypatch.setattr(jit, "_KERNELS", kern if on else False)
                got[on] = truncation_step("gear", order, qs, i0, i1, deltas, *tols, cap=cap)
            a, b = got[False], got[True]
            assert a[1] == b[1] and bits([a[0]]) == bits([b[0]])
            if cap is not None:
                decided.add(b[1] == -1)
    assert decided == {True, False} and calls["lte_steps"] > 0


def same_bits(a, b):
    """The same float bits entry by entry, a NaN for a NaN (its sign and payload depend on
    which operand of an addition the processor takes it from, which the compiler may swap)."""
    return bool(((bits(a) == bits(b)) | (np.isnan(a) & np.isnan(b))).all())


@needs_numba
@pytest.mark.parametrize("seed", range(4))
def test_diagonal_product_gives_scipys_bits(seed):
    """``dia_rows`` (out = c + A x by diagonals; on 5 diagonals row after row) against
    SciPy's ``dia_matvec`` on random blocks: square and not, taller and wider than the
    offsets reach (rows whose columns leave the block at either end), 3 to 6 diagonals,
    with signed zeros, infinities and a NaN in x and c; ``c`` given as ``out`` too; and the
    whole-array residual (``newton_residual``) on the square ones."""
    from cnnpath.mna.kernels import DiagonalLayout

    kern = jit.kernels()
    rng = np.random.default_rng(seed)
    for case in range(60):
        nr, nc = int(rng.integers(1, 90)), int(rng.integers(1, 90))
        if case % 3 == 0:
            nc = nr
        nd = int(rng.integers(3, 7)) if case % 2 else 5
        reach = int(rng.integers(3, max(4, min(nr, nc) + 5)))
        offsets = np.sort(rng.choice(np.arange(-reach, reach + 1), nd, replace=False))
        rows = np.repeat(np.arange(nr), nd)
        cols = rows + np.tile(offsets, nr)
        keep = (cols >= 0) & (cols < nc)
        layout = DiagonalLayout.of(rows[keep], cols[keep], (nr, nc))
        if layout is None:  # too few entries on the diagonals to store them so
            continue
        data = layout.zeros()
        data.reshape(-1)[layout.pos] = rng.normal(0.0, 1.0, keep.sum())
        data.reshape(-1)[layout.pos[rng.random(keep.sum()) < 0.1]] = -0.0
        x = rng.normal(0.0, 1.0, nc)
        x[rng.random(nc) < 0.2] = -0.0
        c = rng.normal(0.0, 1.0, nr)
        c[rng.random(nr) < 0.3] = -0.0
        if case % 7 == 3:
            x[rng.integers(0, nc)] = np.inf
            c[rng.integers(0, nr)] = np.nan
        want = c.copy()
        layout.adder(data)(x, want)
        off = layout.offsets.astype(np.int64) if case % 2 else layout.offsets
        out = np.full(nr, 7.0)
        kern.dia_rows(c, off, data, x, out)
        assert same_bits(out, want)
        both = c.copy()
        kern.dia_rows(both, off, data, x, both)  # c is out
        assert same_bits(both, want)
        if nr == nc:  # the residual's (f0 + fnl) + A x, f0 + fnl formed in the rows' loop
            f0, fnl = c * 0.5, rng.normal(0.0, 1.0, nr)
            fnl[: nr // 4] = -f0[: nr // 4]  # sums of +-0
            want = f0 + fnl
            layout.adder(data)(x, want)
            F, abs_x = np.empty(nr), np.empty(nr)
            kern.newton_residual(f0, fnl, off, data, x, F, abs_x)
            assert same_bits(F, want)
