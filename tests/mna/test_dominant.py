"""The factorisation-free paths of the engine: dominant-Jacobian sweeps, exact repeats of a
resting point, the background rawfile writer."""

from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as sla

import cnnpath.mna.dominant as dominant
import cnnpath.mna.integration as integration
import cnnpath.mna.kernels as kernels
import cnnpath.mna.linsolve as linsolve
from cnnpath.mna import Simulator
from cnnpath.mna.dominant import EPS, DominantJacobian, two_colouring
from cnnpath.mna.rawfile import RawWriter, read_raw
from cnnpath.netlist.reader import read_file, read_text

REF = Path(__file__).resolve().parents[1] / "reference"


class _Pattern:
    """The few System attributes DominantJacobian uses, for a given sparse matrix."""

    def __init__(self, m):
        m = sp.csc_matrix(m)
        m.sort_indices()
        self.n = m.shape[0]
        self.indices, self.indptr = m.indices, m.indptr
        rows = m.indices
        cols = np.repeat(np.arange(self.n), np.diff(m.indptr))
        self.diag_slots = np.flatnonzero(rows == cols)
        self.data = m.data

    def matrix(self, data):
        return sp.csc_matrix((data, self.indices, self.indptr), shape=(self.n, self.n))


class _NoNl:
    """A zero nonlinear Jacobian (``NlJacobian``'s data and diagonal) on a pattern."""

    def __init__(self, pat):
        self.data = np.zeros_like(pat.data)
        self.diag = self.data[pat.diag_slots]


def grid_matrix(n, g=2.5e-5, d=6e-4, seed=0):
    rng = np.random.default_rng(seed)
    lap = sp.diags([-np.ones(n - 1), -np.ones(n - 1)], [-1, 1])
    eye = sp.identity(n)
    off = (sp.kron(lap, eye) + sp.kron(eye, lap)) * g
    return (off + sp.diags(d + rng.uniform(-1e-4, 2e-4, n * n))).tocsc()


def test_two_colouring_of_a_grid_a_triangle_and_isolated_nodes():
    m = sp.coo_matrix(grid_matrix(5))
    off = m.row != m.col
    col = two_colouring(25, m.row[off], m.col[off])
    assert col is not None
    assert np.all(col[m.row[off]] != col[m.col[off]])
    tri = np.array([0, 1, 2]), np.array([1, 2, 0])
    assert two_colouring(3, *tri) is None
    col = two_colouring(4, np.array([0]), np.array([1]))  # nodes 2 and 3 have no edge
    assert col is not None and col[0] != col[1]


@pytest.mark.parametrize("bipartite", [True, False])
def test_sweeps_solve_to_half_an_ulp_of_the_largest_unknown(bipartite):
    m = grid_matrix(12).tolil()
    if not bipartite:  # a diagonal coupling makes odd cycles
        m[0, 13] = m[13, 0] = -2.5e-5
    m = m.tocsc()
    pat = _Pattern(m)
    dom = DominantJacobian(pat)
    assert dom.red_black is bipartite
    assert dom.setup(pat.data, pat.data[pat.diag_slots], _NoNl(pat), "key", False) is not None
    rng = np.random.default_rng(1)
    F = rng.standard_normal(pat.n) * 1e-6
    y = dom.solve(F, 1.75)
    exact = sla.spsolve(m, F)
    tol = EPS * max(1.75, np.max(np.abs(exact)))
    assert np.max(np.abs(y - exact)) <= 4 * tol  # spsolve itself rounds at this level
    # a repeated run of the family starts from the last solution: as accurate, fewer sweeps
    cold = dom.sweeps
    dom.starts.begin("family")
    dom.solve(F, 1.75)
    dom.starts.end()
    cold = dom.sweeps - cold
    dom.starts.begin("family")
    before = dom.sweeps
    y = dom.solve(F * 1.001, 1.75)
    dom.starts.end()
    assert dom.sweeps - before < cold
    exact = sla.spsolve(m, F * 1.001)
    assert np.max(np.abs(y - exact)) <= 4 * EPS * max(1.75, np.max(np.abs(exact)))


@pytest.mark.parametrize("diagonals", [True, False])
@pytest.mark.parametrize("changed", [3, 60])  # a few rows, and many
def test_a_setup_redoing_only_changed_rows_solves_as_a_fresh_setup(changed, diagonals,
                                                                   monkeypatch):
    if not diagonals:
        monkeypatch.setattr(kernels, "MAX_DIAGONALS", 0)
    m = grid_matrix(24)
    pat = _Pattern(m)
    d = pat.data[pat.diag_slots]
    inc = DominantJacobian(pat)
    assert all(isinstance(b, dominant._DiagonalBlock) == diagonals for b in inc._blocks)
    assert inc.setup(pat.data, d, _NoNl(pat), "key", False) is not None
    d2 = d.copy()
    rows = np.random.default_rng(3).choice(pat.n, changed, replace=False)
    d2[rows] *= 1.5
    assert inc.setup(pat.data, d2, _NoNl(pat), "key", False) is not None
    fresh = DominantJacobian(pat)
    assert fresh.setup(pat.data, d2, _NoNl(pat), "key", False) is not None
    F = np.random.default_rng(4).standard_normal(pat.n) * 1e-6
    assert np.array_equal(inc.solve(F, 1.0), fresh.solve(F, 1.0))
    assert inc.gamma == fresh.gamma


def test_blocks_stored_by_diagonals_solve_as_csr_blocks_bit_for_bit(monkeypatch):
    pat = _Pattern(grid_matrix(20, seed=5))
    F = np.random.default_rng(6).standard_normal(pat.n) * 1e-6
    out = []
    for most in (kernels.MAX_DIAGONALS, 0):
        monkeypatch.setattr(kernels, "MAX_DIAGONALS", most)
        dom = DominantJacobian(pat)
        assert dom.setup(pat.data, pat.data[pat.diag_slots], _NoNl(pat), "k", False) is not None
        out.append((dom.solve(F, 1.0), dom.sweeps, type(dom._blocks[0])))
    (y_dia, n_dia, t_dia), (y_csr, n_csr, t_csr) = out
    assert t_dia is dominant._DiagonalBlock and t_csr is dominant._Block
    assert np.array_equal(y_dia.view(np.int64), y_csr.view(np.int64)) and n_dia == n_csr


def test_not_dominant_enough_is_refused_and_solved_by_lu():
    m = grid_matrix(6, g=2.5e-5, d=1.2e-4, seed=2)  # rho about 0.8-1: no sweeps
    pat = _Pattern(m)
    dom = DominantJacobian(pat)
    assert dom.setup(pat.data, pat.data[pat.diag_slots], _NoNl(pat), "key", False) is None


def test_engine_uses_sweeps_at_small_steps_and_lu_at_large_ones():
    small = Simulator(read_file(REF / "grid9_be.cir"))
    small.tran(1e-9, 50e-9)
    assert small._solver.dominant.sweeps > 0
    assert small._solver.factorizations == 0
    # an RC ladder stepped at 50 ns: C/h is far below the coupling, LU is the only way
    ladder = read_text("ladder\nv1 1 0 pulse(0 1 0 1n 1n 1u)\n" +
                       "".join(f"r{k} {k} {k + 1} 1k\nc{k} {k + 1} 0 1p\n" for k in range(1, 8)) +
                       ".tran 50n 2u\n.end\n")
    sim = Simulator(ladder)
    sim.tran(50e-9, 2e-6)
    assert sim._solver.factorizations > 0


def _resting_grid_run(monkeypatch=None):
    """The 9x9 grid without its stimulus: every cell rests at V_L from t = 0."""
    c = read_file(REF / "grid9_be.cir")
    sim = Simulator(c)
    sim.set_source("istim", dc=0.0, wave=None)
    return sim.tran(1e-9, 300e-9)


def test_a_resting_point_is_repeated_exactly_not_recomputed(monkeypatch):
    reused = _resting_grid_run()
    assert reused.stats["newton_reused"] > 200
    # the same run with the repeat detection off (no state is ever the same): identical
    monkeypatch.setattr(linsolve.LinearSolver, "state_token", lambda self: None)
    monkeypatch.setattr(integration.TruncationMemo, "__call__",
                        lambda self, *a, **k: integration.truncation_step(*a, **k))
    full = _resting_grid_run()
    assert full.stats["newton_reused"] == 0
    assert np.array_equal(reused.time, full.time)
    assert np.array_equal(reused.states, full.states)


def test_the_excitation_is_shared_while_its_sources_repeat_their_bits():
    """``source_vector`` hands back its last (read-only) array while the sources give the same
    bits, so that a repeated point is recognised by identity; other values or another DC
    part give a new array."""
    sim = Simulator(read_file(REF / "grid9_be.cir"))
    s = sim.system
    s.configure(1e-9, 7e-7)
    b_rest = s.source_vector(0.0)
    assert not b_rest.flags.writeable
    with pytest.raises(ValueError):
        b_rest[0] = 1.0
    assert s.source_vector(0.0) is b_rest
    assert s.source_vector(5e-7) is b_rest  # after the pulse: the same bits
    b_on = s.source_vector(1e-7)  # inside the stimulus pulse
    assert b_on is not b_rest and not np.array_equal(b_on, b_rest)
    assert s.source_vector(1.5e-7) is b_on
    assert s.source_vector(0.0) is not b_on
    np.testing.assert_array_equal(s.source_vector(0.0), b_rest)
    sim.set_source("istim", dc=1e-6, wave=None)
    b_dc = s.source_vector(0.0)
    k = s.node_index["n4_4"]
    assert b_dc[k] == b_rest[k] + 1e-6 and b_dc is not b_rest


def test_a_stimulated_grid_gives_the_same_points_with_and_without_repeats(monkeypatch):
    c = read_file(REF / "grid9_be.cir")
    a = Simulator(c).tran(1e-9, 1e-6)
    monkeypatch.setattr(linsolve.LinearSolver, "state_token", lambda self: None)
    b = Simulator(c).tran(1e-9, 1e-6)
    assert a.stats["newton_reused"] > 0
    assert np.array_equal(a.time, b.time)
    assert np.array_equal(a.states, b.states)


def test_a_grid_gives_the_same_points_with_products_by_diagonals_and_by_csr(monkeypatch):
    c = read_file(REF / "grid9_be.cir")
    sim = Simulator(c)
    a = sim.tran(1e-9, 1e-6)
    assert isinstance(sim._solver.linear_part(1e9)[1], kernels.DiagonalMatrix)
    monkeypatch.setattr(kernels, "MAX_DIAGONALS", 0)
    b = Simulator(c).tran(1e-9, 1e-6)
    assert np.array_equal(a.time, b.time)
    assert np.array_equal(a.states.view(np.int64), b.states.view(np.int64))


def test_b_sources_are_evaluated_again_when_the_iterate_changed_in_place():
    s = Simulator(read_file(REF / "grid9_be.cir")).system
    x = np.full(s.n, 0.4)
    f1 = s.nonlinear(x)[0].copy()
    assert s.nonlinear(x)[0] is s.nonlinear(x)[0]  # unchanged: the same result, reused
    x[:] = 1.3
    assert not np.array_equal(s.nonlinear(x)[0], f1)
    assert np.array_equal(s.nonlinear(x)[0], s.nonlinear(x.copy())[0])


def test_a_warm_started_repeat_gives_the_same_wave_with_fewer_sweeps():
    c = read_file(REF / "grid9_be.cir")
    cold = Simulator(c).tran(1e-9, 400e-9, crossing_level=1.2)
    sim = Simulator(c)
    first = sim.tran(1e-9, 400e-9, crossing_level=1.2, warm_start="wave")
    before = sim._solver.dominant.sweeps
    again = sim.tran(1e-9, 400e-9, crossing_level=1.2, warm_start="wave")
    assert sim._solver.dominant.sweeps - before < 0.8 * first.stats["jacobi_sweeps"]
    for run in (first, again):  # the same points, to rounding (1e-23 s here)
        assert len(run.time) == len(cold.time)
        assert np.max(np.abs(run.time - cold.time)) < 1e-21
        assert np.max(np.abs(run.states - cold.states)) < 1e-12
        assert np.nanmax(np.abs(run.crossings - cold.crossings)) < 1e-18
    # another family, or none, starts cold again
    other = sim.tran(1e-9, 400e-9, warm_start="other")
    assert other.stats["jacobi_sweeps"] == first.stats["jacobi_sweeps"]


def test_warm_starts_beyond_the_memory_budget_start_cold(monkeypatch):
    from cnnpath.mna.dominant import StartingPoints

    c = read_file(REF / "grid9_be.cir")
    cold = Simulator(c).tran(1e-9, 400e-9, crossing_level=1.2)
    monkeypatch.setattr(StartingPoints, "BUDGET", 4 * 41 * 20)  # about 20 starts of 9 x 9
    sim = Simulator(c)
    first = sim.tran(1e-9, 400e-9, crossing_level=1.2, warm_start="wave")
    kept = sim._solver.dominant.starts._kept
    assert 0 < len(kept) < first.stats["solves"]
    assert sum(a.nbytes for a in kept) <= StartingPoints.BUDGET
    again = sim.tran(1e-9, 400e-9, crossing_level=1.2, warm_start="wave")
    assert first.stats["jacobi_sweeps"] > again.stats["jacobi_sweeps"]
    assert np.nanmax(np.abs(again.crossings - cold.crossings)) < 1e-18


def test_background_writer_keeps_every_block_in_order(tmp_path):
    out = tmp_path / "w.raw"
    w = RawWriter(out, "t", ["time", "v(a)"], ["time", "voltage"])
    rows = np.column_stack([np.arange(1000.0), np.arange(1000.0) * 2])
    for k in range(0, 1000, 7):
        w.add_block(rows[k:k + 7])
    w.close()
    names, data, _ = read_raw(out)
    assert np.array_equal(data, rows)


def test_a_failed_background_write_raises_and_leaves_no_file(tmp_path):
    out = tmp_path / "w.raw"
    w = RawWriter(out, "t", ["time", "v(a)"], ["time", "voltage"])

    def fail(*a):
        raise OSError(28, "No space left on device")
    w.f.write = fail
    w.add_block(np.zeros((3, 2)))
    with pytest.raises(OSError):
        w.close()
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


def test_tolerance_floor_is_below_every_entry():
    from cnnpath.mna.newton import QUIET, Tolerances, TolVec

    class _S:
        is_voltage = np.array([True, True, False, True])
    tol = Tolerances(_S(), reltol=1e-3, vntol=1e-6, abstol=1e-12)
    x = np.array([0.97, -1.75, 3e-5, 0.0])
    for scale in (1.0, QUIET):
        tv = TolVec(tol, np.abs(x), scale)
        assert np.array_equal(tv.full, scale * (1e-3 * np.abs(x) + tol.atol) if scale != 1.0
                              else 1e-3 * np.abs(x) + tol.atol)
        assert tv.floor <= tv.full.min()


def test_a_b_source_reading_ground_gives_the_same_waveform():
    text = ("t\ni1 0 a pulse(0 1m 1n 1n 1n 20n)\nr1 a 0 1k\nc1 a 0 1p\n"
            "b1 a 0 I={{1e-4*{v}^2}}\n.tran 0.1n 50n\n.end\n")
    direct = read_text(text.format(v="V(a)"))
    via_ground = read_text(text.format(v="(V(a)-V(0))"))
    a = Simulator(direct).tran(0.1e-9, 50e-9)
    b = Simulator(via_ground)
    assert b.system.nl_reads_ground and not Simulator(direct).system.nl_reads_ground
    rb = b.tran(0.1e-9, 50e-9)
    assert np.array_equal(a.time, rb.time)
    assert np.max(np.abs(a.states - rb.states)) < 1e-15


def test_a_grid_run_is_the_same_with_and_without_the_lte_cap(monkeypatch):
    c = read_file(REF / "grid9_be.cir")
    a = Simulator(c).tran(1e-9, 1e-6)
    step = integration.truncation_step
    monkeypatch.setattr(integration, "truncation_step",
                        lambda *args, cap=None, **kw: step(*args, **kw))
    b = Simulator(c).tran(1e-9, 1e-6)
    assert np.array_equal(a.time, b.time)
    assert np.array_equal(a.states, b.states)


def _varah_claims(seed=9, trials=150):
    """(claimed, true) per random dominant Jacobian and residual: did ``within`` say every
    |J^-1 F| is within tolerance, and is it (spsolve)?"""
    from cnnpath.mna.newton import Tolerances, TolVec

    class _S:
        is_voltage = np.ones(64, bool)
    tol = Tolerances(_S(), reltol=1e-3, vntol=1e-6)
    rng = np.random.default_rng(seed)
    out = []
    for trial in range(trials):
        m = grid_matrix(8, g=rng.uniform(0.3e-4, 0.95e-4), seed=trial)  # rho <= 0.76
        pat = _Pattern(m)
        dom = DominantJacobian(pat)
        diag = pat.data[pat.diag_slots]
        assert dom.setup(pat.data, diag, _NoNl(pat), "key", False) is not None
        tv = TolVec(tol, np.abs(rng.uniform(-2, 2, pat.n)))
        # a residual of one sign (the coupling adds up) or of random signs, scaled so that
        # the bound lands near the tolerance
        f = rng.uniform(0.5, 1.0, pat.n) if trial % 2 else rng.standard_normal(pat.n)
        offsum = np.bincount(dom._off_rows, np.abs(pat.data[dom._off_slots]), minlength=pat.n)
        bound = (np.abs(f) + offsum * np.abs(f).max() / np.min(np.abs(diag) - offsum)) / \
            np.abs(diag)
        f *= float(np.min(tv.full / bound)) * rng.uniform(0.3, 1.5)
        claimed = dom.within(f, diag, tv)
        out.append((claimed, bool(np.all(np.abs(sla.spsolve(m, f)) <= tv.full))))
    return out


def test_varahs_bound_never_claims_an_update_that_is_too_large():
    """``DominantJacobian.within`` (skips the confirming solve of a dominant Jacobian): when
    it says |J^-1 F| <= tolerance, a solve agrees; it says so often enough to matter."""
    cases = _varah_claims()
    claims = [ok for claimed, ok in cases if claimed]
    assert all(claims)
    assert 30 <= len(claims) <= len(cases) - 30


def test_varahs_check_fails_without_the_coupling_term(monkeypatch):
    """The test above has teeth: a bound that forgets the off-diagonal row sums (|y_i| <=
    |F_i| / |d_i|) claims too much."""
    setup = DominantJacobian.setup

    def forgetting(self, *args):
        out = setup(self, *args)
        self._offsum = np.zeros_like(self._offsum)
        return out
    monkeypatch.setattr(DominantJacobian, "setup", forgetting)
    cases = _varah_claims()
    assert sum(claimed and not ok for claimed, ok in cases) >= 3


def test_sweeps_that_cannot_meet_their_bound_give_way_to_lu(monkeypatch):
    """Past MAX_SWEEPS the sweeps return None and the solver factorises: the solve is the LU
    one, directly and in a grid run (same points and crossings as the sweeps give)."""
    m = grid_matrix(12)
    pat = _Pattern(m)
    F = np.random.default_rng(8).standard_normal(pat.n) * 1e-6
    monkeypatch.setattr(dominant, "MAX_SWEEPS", 1)
    dom = DominantJacobian(pat)
    assert dom.setup(pat.data, pat.data[pat.diag_slots], _NoNl(pat), "key", False) is not None
    assert dom.solve(F, 1.0) is None
    monkeypatch.undo()
    c = read_file(REF / "grid9_be.cir")
    sim = Simulator(c)
    a = sim.tran(1e-9, 300e-9, crossing_level=1.2)
    assert sim._solver.factorizations == 0
    monkeypatch.setattr(dominant, "MAX_SWEEPS", 1)
    sim = Simulator(c)
    b = sim.tran(1e-9, 300e-9, crossing_level=1.2)
    assert sim._solver.dominant.sweeps > 0 and sim._solver.factorizations > 0
    assert len(a.time) == len(b.time)
    assert np.max(np.abs(a.time - b.time)) <= 1e-20
    assert np.max(np.abs(a.states - b.states)) <= 1e-12
    assert np.nanmax(np.abs(a.crossings - b.crossings)) <= 1e-18


def test_solves_skipped_by_varahs_bound_give_the_iterates_the_solves_would(monkeypatch):
    """On a grid run the skipped confirming solves (Varah's bound) return the iterate the
    solve would have confirmed: the run is the same bit for bit with those skips off."""
    c = read_file(REF / "grid9_be.cir")
    a = Simulator(c).tran(1e-9, 400e-9)
    bound = linsolve.LinearSolver.surely_converged
    monkeypatch.setattr(linsolve.LinearSolver, "surely_converged",
                        lambda self, F, jnl, tv: bound(self, F, jnl, tv)
                        if tv._scale != 1.0 or self.mode != "dominant" else False)
    b = Simulator(c).tran(1e-9, 400e-9)
    assert a.stats["solves_skipped"] > b.stats["solves_skipped"]
    assert b.stats["solves"] > a.stats["solves"]
    assert np.array_equal(a.time, b.time)
    assert np.array_equal(a.states, b.states)


def test_a_run_after_the_couplings_change_sweeps_with_the_new_ones():
    # G is replaced, not changed in place, when element values change: the sweeps' blocks
    # must follow the new array, as a simulator built with the new values from the start does
    c = read_file(REF / "grid9_be.cir")
    names = [f"rh{r}_{k}" for r in range(9) for k in range(8)]
    stiffer = np.full(len(names), 20e3)
    sim = Simulator(c)
    sim.tran(1e-9, 200e-9)
    sim.set_resistances(names, stiffer)
    again = sim.tran(1e-9, 200e-9)
    fresh = Simulator(c)
    fresh.set_resistances(names, stiffer)
    want = fresh.tran(1e-9, 200e-9)
    assert sim._solver.dominant.sweeps > 0
    assert np.array_equal(again.time, want.time)
    assert np.array_equal(again.states.view(np.int64), want.states.view(np.int64))
