"""The LU path of the linear solve against fresh factorisations: the Woodbury correction and
its fallback, the M-matrix bound that skips solves, and a diode whose conductance jumps by
30 to 50 orders of magnitude (against ngspice)."""

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as sla
from reference.regenerate import diode_jump
from test_dominant import _Pattern
from waveforms import Waves, run_ngspice, swing_deviation

from cnnpath.mna import Simulator
from cnnpath.mna.dominant import EPS
from cnnpath.mna.linsolve import LinearSolver
from cnnpath.mna.newton import Tolerances, TolVec
from cnnpath.netlist.reader import read_text


class _System(_Pattern):
    """The System attributes LinearSolver reads, for a linear part given as a sparse matrix."""

    def __init__(self, m):
        super().__init__(m)
        assert len(self.diag_slots) == self.n
        self.g_data = self.data.copy()
        self.c_data = np.zeros_like(self.g_data)
        self.linear_version = 0
        self.nl_offdiag = False
        self.is_voltage = np.ones(self.n, bool)

    def matvec_form(self, data):
        return self.matrix(data)

    def unknown_name(self, k):
        return f"u{k}"


class _Diagonal:
    """A nonlinear Jacobian that is the diagonal ``d`` (``NlJacobian``'s interface)."""

    def __init__(self, system, d):
        self.diag = np.asarray(d, float)
        self.data = np.zeros_like(system.g_data)
        self.data[system.diag_slots] = self.diag

    def total_diag(self, lin_diag):
        return lin_diag + self.diag

    def finite(self):
        return bool(np.isfinite(self.data).all())


def _prepare(solver, jnl):
    data, _ = solver.linear_part(0.0)
    solver.prepare(data, solver._lin_key, [jnl.diag], jnl)
    return data + jnl.data


def _random_matrix(rng, n=30, density=0.15):
    """A sparse nonsymmetric matrix whose rows are not all dominant (the LU path)."""
    a = sp.random(n, n, density=density, random_state=rng, data_rvs=rng.standard_normal)
    a = (a + sp.random(n, n, density=0.05, random_state=rng).T).tolil()
    a.setdiag(0.0)
    a = a.tocsr()
    rowsum = np.asarray(abs(a).sum(axis=1)).ravel() + 1.0
    sign = rng.choice([-1.0, 1.0], n)
    factor = rng.uniform(0.6, 2.0, n)
    factor[0] = 0.5  # one row not dominant
    return (a + sp.diags(sign * rowsum * factor)).tocsc()


def _skeel(j, x):
    """Skeel's condition number || |J^-1| |J| |x| ||_inf / ||x||_inf (dense)."""
    jd = j.toarray()
    return float(np.max(np.abs(np.linalg.inv(jd)) @ (np.abs(jd) @ np.abs(x))) / np.max(np.abs(x)))


def _rel(x, ref):
    return float(np.max(np.abs(x - ref)) / np.max(np.abs(ref)))


def _fresh(j, rhs):
    """A fresh sparse LU solve, factorised as the engine factorises (``LinearSolver.factor``):
    its preference for diagonal pivots keeps a row scaled by 1e40 from being chosen as the
    pivot of another column, where plain partial pivoting (LAPACK's, SuperLU's default) can
    lose every digit."""
    s = _System(j)
    solver = LinearSolver(s)
    solver.factor(s.g_data, "fresh", [], _Diagonal(s, np.zeros(s.n)))
    return solver.lu.solve(rhs)


def _exact(j, rhs):
    """J^-1 rhs to far below double rounding: ``_fresh`` refined with long-double residuals."""
    jl = j.toarray().astype(np.longdouble)
    x = _fresh(j, rhs).astype(np.longdouble)
    for _ in range(5):
        r = rhs.astype(np.longdouble) - jl @ x
        x = x + _fresh(j, r.astype(float)).astype(np.longdouble)
    return x.astype(float)


def _corrected_solve(rng, m, d_rows, d, newton=False, loss_max=None, monkeypatch=None):
    """Factorise ``m``, then solve with m + diag change ``d`` at ``d_rows``: (solver, x, J, F).

    F is random, or with ``newton`` J times a random x, as a Newton residual is: huge in a
    row whose conductance jumped while the update stays of the order of volts."""
    if loss_max is not None:
        monkeypatch.setattr(LinearSolver, "LOSS_MAX", loss_max)
    s = _System(m)
    solver = LinearSolver(s)
    _prepare(solver, _Diagonal(s, np.zeros(s.n)))
    assert solver.mode == "lu" and solver.factorizations == 1
    full = np.zeros(s.n)
    full[d_rows] = d
    j = s.matrix(_prepare(solver, _Diagonal(s, full)))
    f = j @ rng.standard_normal(s.n) if newton else rng.standard_normal(s.n)
    return solver, solver.solve(f), j, f


def test_a_woodbury_correction_solves_as_a_fresh_lu():
    """Moderate diagonal changes (PWL segments): corrected, not refactored, and within the
    loss bound of a fresh sparse LU solve."""
    rng = np.random.default_rng(11)
    corrected = 0
    for trial in range(60):
        m = _random_matrix(rng)
        k = int(rng.integers(1, 8))
        rows = rng.choice(m.shape[0], k, replace=False)
        d = m.diagonal()[rows] * rng.uniform(-1.5, 1.5, k)
        solver, x, j, f = _corrected_solve(rng, m, rows, d)
        assert solver.woodbury_columns == k
        ref = _fresh(j, f)
        if solver.factorizations == 1:
            corrected += 1
            loss = solver.last_loss
            assert loss <= LinearSolver.LOSS_MAX
            bound = 8 * EPS * (loss * _skeel(m, _fresh(m, f)) + _skeel(j, ref))
            assert _rel(x, ref) <= bound, (trial, _rel(x, ref), bound)
        else:
            assert solver.woodbury_refused == 1
            assert _rel(x, ref) <= 8 * EPS * _skeel(j, ref)
    assert corrected >= 45  # the correction is the usual outcome, not the fallback


@pytest.mark.parametrize("exponent", [10, 20, 30, 40, 50])
@pytest.mark.parametrize("direction", ["up", "down"])
def test_a_diagonal_jump_by_many_orders_is_refactored_not_corrected(exponent, direction):
    """A jump of 10^exponent in a few diagonal entries (an exponential diode turning on, or
    off again): the correction would cancel all its digits, so the bound refactors."""
    rng = np.random.default_rng(exponent)
    for trial in range(6):
        m = _random_matrix(rng, n=25)
        k = int(rng.integers(1, 4))
        rows = rng.choice(m.shape[0], k, replace=False)
        jump = np.abs(m.diagonal()[rows]) * 10.0 ** (exponent + rng.uniform(-1, 1, k))
        if direction == "down":  # the reference holds the jump; the update takes it away
            m = (m + sp.csc_matrix((jump, (rows, rows)), shape=m.shape)).tocsc()
            jump = -jump
        solver, x, j, f = _corrected_solve(rng, m, rows, jump, newton=trial % 2 == 0)
        ex = _exact(j, f)
        assert solver.woodbury_refused == 1 and solver.factorizations == 2
        assert _rel(x, ex) <= 8 * EPS * _skeel(j, ex)


def test_without_the_bound_a_jump_loses_every_digit(monkeypatch):
    """The comparison above has teeth: the unguarded correction is wrong by many orders."""
    rng = np.random.default_rng(40)
    m = _random_matrix(rng, n=25)
    rows = np.array([3])
    solver, x, j, f = _corrected_solve(rng, m, rows, abs(m.diagonal()[rows]) * 1e40,
                                       newton=True, loss_max=np.inf, monkeypatch=monkeypatch)
    assert solver.factorizations == 1 and solver.woodbury_refused == 0
    ex = _exact(j, f)
    assert _rel(x, ex) > 1e6 * 8 * EPS * _skeel(j, ex)


def test_the_loss_bound_holds_on_random_updates_of_every_kind(monkeypatch):
    """With the bound never refusing, the corrected solution is within eps * loss * (the
    reference solve's accuracy) of the exact one for moderate changes, huge jumps and
    changes that nearly cancel a diagonal entry (an ill-conditioned capacitance matrix)."""
    monkeypatch.setattr(LinearSolver, "LOSS_MAX", np.inf)
    rng = np.random.default_rng(5)
    big = 0
    for trial in range(180):  # trial % 3: kind of change, trial % 2: kind of residual
        m = _random_matrix(rng, n=20)
        s = _System(m)
        solver = LinearSolver(s)
        _prepare(solver, _Diagonal(s, np.zeros(s.n)))
        k = int(rng.integers(1, 5))
        rows = rng.choice(s.n, k, replace=False)
        z = solver.lu.solve(np.eye(s.n)[:, rows])[rows, np.arange(k)]
        kind = trial % 3
        if kind == 0:
            d = m.diagonal()[rows] * rng.uniform(-1.5, 1.5, k)
        elif kind == 1:
            d = np.abs(m.diagonal()[rows]) * 10.0 ** rng.uniform(3, 40, k)
        else:  # 1 + z d close to 0: the changed entry nearly singular
            d = -(1.0 + 10.0 ** rng.uniform(-12, -3, k) * rng.choice([-1, 1], k)) / z
        full = np.zeros(s.n)
        full[rows] = d
        j = s.matrix(_prepare(solver, _Diagonal(s, full)))
        f = j @ rng.standard_normal(s.n) if trial % 2 else rng.standard_normal(s.n)
        assert solver.mode == "lu"
        x = solver.solve(f)
        err = _rel(x, _exact(j, f))
        ref_acc = _skeel(m, _fresh(m, f))
        assert err <= 16 * EPS * solver.last_loss * ref_acc, (trial, kind, err, solver.last_loss)
        big += solver.last_loss > 1e6
    assert big >= 40  # the bound was tested where it matters, not only on easy cases


def _m_matrix(rng, n=30):
    """A nonsingular M-matrix (diagonally dominant, so w = J^-1 1 > 0) whose first row is
    dominant by 5 % only: the sweeps refuse it (rho > 0.8), the LU path takes it."""
    b = sp.random(n, n, density=0.2, random_state=rng).tolil()
    b.setdiag(0.0)
    b = b.tocsc()
    rowsum = np.asarray(b.sum(axis=1)).ravel() + 0.1
    factor = rng.uniform(1.1, 4.0, n)
    factor[0] = 1.05
    return (sp.diags(rowsum * factor) - b).tocsc()


def _m_matrix_claims(trials=120):
    """(claimed, true) per random case: did surely_converged say every |J^-1 F| is within
    tolerance, and is it (a fresh solve)? For diagonal increases and decreases, asked before
    and after prepare (they must agree)."""
    rng = np.random.default_rng(21)
    out = []
    for trial in range(trials):
        m = _m_matrix(rng)
        s = _System(m)
        solver = LinearSolver(s)
        _prepare(solver, _Diagonal(s, np.zeros(s.n)))
        assert solver.mode == "lu" and solver.w is not None
        tol = Tolerances(s, reltol=1e-3, vntol=1e-6)
        tv = TolVec(tol, np.abs(rng.uniform(-2, 2, s.n)))
        rows = rng.choice(s.n, int(rng.integers(1, 6)), replace=False)
        d = np.zeros(s.n)
        d[rows] = rng.uniform(-0.45, 1.0, len(rows)) / solver.w[rows]  # beta < 0.45
        tight = trial % 2 == 0
        if tight:  # a decrease at the unknown the bound is tightest at, a residual of one
            k = np.argmin(tv.full / solver.w)  # sign: where the bound is nearly reached
            d[k] = -rng.uniform(0.3, 0.45) / solver.w[k]
        jnl = _Diagonal(s, d)
        j = s.matrix(s.g_data + jnl.data)
        f = rng.uniform(0.9, 1.0, s.n) if tight else rng.standard_normal(s.n)
        f *= float(np.min(tv.full / solver.w)) / np.max(np.abs(f)) * rng.uniform(0.5, 1.3)
        exact = np.abs(sla.spsolve(j, f))
        before = solver.surely_converged(f, jnl, tv)
        solver.prepare(s.g_data, solver._lin_key, [jnl.diag], jnl)
        if solver.mode != "lu":  # row 0 made dominant: the sweeps' bound, not this one
            continue
        assert solver.factorizations == 1  # corrected: the bound with beta > 0 is used
        assert solver.surely_converged(f, None, tv) == before
        out.append((before, bool(np.all(exact <= tv.full))))
    return out


def test_the_m_matrix_bound_never_claims_an_update_that_is_too_large():
    cases = _m_matrix_claims()
    claims = [ok for claimed, ok in cases if claimed]
    assert all(claims)
    assert 20 <= len(claims) <= len(cases) - 20  # both answers occur


def test_the_m_matrix_check_fails_when_decreases_are_ignored(monkeypatch):
    """The test above has teeth: counting no diagonal decrease (beta = 0) claims too much."""
    monkeypatch.setattr(LinearSolver, "_beta_diag", lambda self, rows, d: 0.0)
    cases = _m_matrix_claims()
    assert sum(claimed and not ok for claimed, ok in cases) >= 3


def _cubic_chain(k=10):
    """k nodes in a resistor chain, each with a cubic conductance and 1 pF to ground, driven
    by a current pulse: an M-matrix Jacobian, not dominant at a 10 ns step (the LU path),
    whose nonlinear part changes only on the diagonal (Woodbury)."""
    lines = ["cubic chain", "i1 0 n1 pulse(0 2m 5n 5n 5n 100n)"]
    for i in range(1, k + 1):
        if i < k:
            lines.append(f"r{i} n{i} n{i + 1} 1k")
        lines += [f"b{i} n{i} 0 I=1e-4*V(n{i})*V(n{i})*V(n{i})", f"c{i} n{i} 0 1p"]
    return read_text("\n".join(lines + [f"rg n{k} 0 100k", ".tran 10n 1u", ".end", ""]))


def test_a_circuit_takes_the_corrections_and_skips_as_fresh_lu_would(monkeypatch):
    c = _cubic_chain()
    lu_skips = []
    bound = LinearSolver.surely_converged

    def counting(self, F, jnl, tv):
        out = bound(self, F, jnl, tv)
        if out and self.mode == "lu":
            lu_skips.append(tv.floor)
        return out
    monkeypatch.setattr(LinearSolver, "surely_converged", counting)
    sim = Simulator(c)
    a = sim.tran(10e-9, 1e-6)
    assert a.stats["woodbury_columns"] > 0 and sim._solver.woodbury_refused == 0
    assert len(lu_skips) > 10
    # every Jacobian refactored instead of corrected: the same points, to rounding
    monkeypatch.setattr(LinearSolver, "NEW_MAX", -1)
    b = Simulator(c).tran(10e-9, 1e-6)
    assert b.stats["woodbury_columns"] == 0 and b.stats["factorizations"] > a.stats[
        "factorizations"]
    assert len(a.time) == len(b.time)
    assert np.max(np.abs(a.time - b.time)) <= 1e-20
    assert np.max(np.abs(a.states - b.states)) <= 1e-12


def test_skipped_solves_give_the_iterates_the_solves_would(monkeypatch):
    """A confirming solve skipped by the M-matrix bound returns the iterate the solve would
    have confirmed: the run is the same bit for bit with the (non-quiet) skips off."""
    c = _cubic_chain()
    a = Simulator(c).tran(10e-9, 1e-6)
    bound = LinearSolver.surely_converged
    monkeypatch.setattr(LinearSolver, "surely_converged",
                        lambda self, F, jnl, tv: bound(self, F, jnl, tv)
                        if tv._scale != 1.0 or self.mode != "lu" else False)
    b = Simulator(c).tran(10e-9, 1e-6)
    assert b.stats["solves"] > a.stats["solves"]
    assert np.array_equal(a.time, b.time)
    assert np.array_equal(a.states, b.states)


def _diode_text(uic):
    """The stored reference diode_jump, or with its operating point (no uic)."""
    text = diode_jump()
    return text if uic else text.replace(" uic\n", "\n")


def _diode_run(uic):
    c = read_text(_diode_text(uic))
    sim = Simulator(c)
    res = sim.tran(1e-9, 200e-9, uic=uic, max_wall=60.0)
    return sim, res


@pytest.mark.parametrize("uic", [True, False], ids=["uic", "operating-point"])
def test_a_diode_jumping_many_orders_is_solved_with_fresh_factors(uic, monkeypatch):
    refused = []  # over every solver: the operating point has its own
    update = LinearSolver._update

    def recording(self, rows, d):
        out = update(self, rows, d)
        if out is None:
            refused.append(self.last_loss)
        return out
    monkeypatch.setattr(LinearSolver, "_update", recording)
    sim, res = _diode_run(uic)
    assert refused and min(refused) > LinearSolver.LOSS_MAX
    assert res.stats["accepted"] < 400
    v = res.voltages[:, sim.nodes.index("a")]
    assert np.all((v > 0.5) & (v < 0.6))  # ngspice: 0.558 to 0.562 V


@pytest.mark.ngspice
@pytest.mark.parametrize("uic", [True, False], ids=["uic", "operating-point"])
def test_a_diode_jumping_many_orders_matches_ngspice(uic, ngspice, tmp_path):
    net = tmp_path / "diode.cir"
    net.write_text(_diode_text(uic))
    run_ngspice(ngspice, net, tmp_path / "diode.raw", timeout=120)
    ref = Waves.from_raw(tmp_path / "diode.raw")
    sim, res = _diode_run(uic)
    got = Waves.from_result(sim, res)
    assert abs(len(got.time) - len(ref.time)) <= 0.03 * len(ref.time)
    for node in ("a", "b"):
        assert swing_deviation(ref.time, ref.v(node), got.time, got.v(node)) <= 5e-3
        # the operating point's swing is 5e-8 V: also within 1 uV absolutely
        assert np.max(np.abs(np.interp(ref.time, got.time, got.v(node)) - ref.v(node))) < 1e-6


def test_direct_factorisation_is_splus_bit_for_bit():
    """mna.sparse_lu calls SuperLU as splu does: the same permutations, factors and solves."""
    from cnnpath.mna.sparse_lu import _entry, factorize_sparse as factorize
    from cnnpath.mna.system import System

    assert _entry()  # this SciPy has the entry point: the direct call is what is tested
    lines = ["mesh", "v1 a0_0 0 1"]
    for i in range(6):
        for j in range(6):
            lines += [f"c{i}_{j} a{i}_{j} 0 1p", f"rh{i}_{j} a{i}_{j} a{(i + 1) % 6}_{j} 1k",
                      f"rv{i}_{j} a{i}_{j} a{i}_{(j + 2) % 6} 2k"]
    s = System(read_text("\n".join(lines + [".tran 1n 10n", ".end"]) + "\n"))
    rng = np.random.default_rng(3)
    for _ in range(5):
        data = rng.normal(0, 1, s.nnz)
        data[s.diag_slots] += 8.0
        a = factorize(s, data)
        b = sla.splu(s.matrix(data), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.001,
                     options={"SymmetricMode": True, "Equil": False, "Relax": 1,
                              "PanelSize": 1})
        assert np.array_equal(a.perm_c, b.perm_c) and np.array_equal(a.perm_r, b.perm_r)
        assert np.array_equal(a.L.toarray(), b.L.toarray())
        assert np.array_equal(a.U.toarray(), b.U.toarray())
        rhs = rng.normal(0, 1, s.n)
        assert np.array_equal(a.solve(rhs), b.solve(rhs))


def _mesh_system(side):
    from cnnpath.mna.system import System

    lines = ["mesh", "v1 a0_0 0 1"]
    for i in range(side):
        for j in range(side):
            lines += [f"c{i}_{j} a{i}_{j} 0 1p", f"rh{i}_{j} a{i}_{j} a{(i + 1) % side}_{j} 1k",
                      f"rv{i}_{j} a{i}_{j} a{i}_{(j + 2) % side} 2k"]
    return System(read_text("\n".join(lines + [".tran 1n 10n", ".end"]) + "\n"))


def test_small_systems_factorise_densely_with_splus_solutions():
    """Up to DENSE_MAX unknowns the LU is LAPACK's (partial pivoting): its solves, of one
    right-hand side or several, agree with splu's to rounding; larger systems stay SuperLU."""
    from cnnpath.mna.sparse_lu import DENSE_MAX, DenseLU, factorize

    s = _mesh_system(6)
    assert s.n <= DENSE_MAX
    rng = np.random.default_rng(5)
    data = rng.normal(0, 1, s.nnz)  # no diagonal dominance: pivoting is exercised
    lu = factorize(s, data)
    assert isinstance(lu, DenseLU)
    ref = sla.splu(s.matrix(data))
    rhs = rng.normal(0, 1, (s.n, 3))
    for b in (rhs[:, 0], np.asfortranarray(rhs)):
        x = lu.solve(b)
        assert x.shape == b.shape
        assert np.allclose(x, ref.solve(b), rtol=1e-9, atol=1e-12)
        assert np.allclose(s.matrix(data) @ x, b, atol=1e-9)
    big = _mesh_system(10)
    data = rng.normal(0, 1, big.nnz)
    data[big.diag_slots] += 8.0
    assert big.n > DENSE_MAX and not isinstance(factorize(big, data), DenseLU)


def test_dense_lu_refuses_a_singular_matrix_and_superlu_decides(monkeypatch):
    """An exactly singular small Jacobian raises RuntimeError (the solver then names the
    node); where the dense elimination meets an exact zero pivot SuperLU factorises."""
    from cnnpath.mna import sparse_lu
    from cnnpath.mna.sparse_lu import DenseLU, factorize

    s = _mesh_system(3)
    data = np.zeros(s.nnz)
    with pytest.raises(RuntimeError):
        DenseLU.of(s, data)
    with pytest.raises(RuntimeError):
        factorize(s, data)
    from cnnpath.netlist.errors import SimulationError

    solver = LinearSolver(s)
    with pytest.raises(SimulationError, match="singular matrix"):
        solver.factor(data, None, [], None)

    def zero_pivot(system, data):
        raise RuntimeError("Factor is exactly singular")

    data = np.random.default_rng(2).normal(0, 1, s.nnz)
    data[s.diag_slots] += 8.0
    monkeypatch.setattr(sparse_lu.DenseLU, "of", zero_pivot)
    lu = factorize(s, data)
    rhs = np.ones(s.n)
    assert not isinstance(lu, DenseLU)
    assert np.array_equal(lu.solve(rhs), sparse_lu.factorize_sparse(s, data).solve(rhs))
