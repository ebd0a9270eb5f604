"""Linear solves with the exact Newton Jacobian: sweeps, LU reuse, exact low-rank updates.

``LinearSolver`` solves a strictly diagonally dominant Jacobian by relaxation sweeps
(``mna.dominant``); any other it factorises, keeping the sparse LU of a reference Jacobian and
correcting it when only diagonal entries changed (Woodbury) and the correction provably
loses at most LOSS_MAX of the reference solve's accuracy, refactoring otherwise. Bounds
(Varah's, or an M-matrix one) recognise updates that are provably within tolerance without
solving.
``describe_singular`` names the node of a singular matrix.
"""

import numpy as np

from cnnpath.netlist.errors import SimulationError

from . import scipy_ext
from .dominant import RHO_MAX, DominantJacobian
from .kernels import finite
from .sparse_lu import factorize, factorize_pivoting, lapack


class NotDominant(SimulationError):
    """A solve that may not factorise (``LinearSolver(factorise=False)``) met a Jacobian the
    relaxation sweeps cannot solve."""


class LinearSolver:
    """Solves with the exact Jacobian at the current iterate, factorising as rarely as it can.

    The sparse LU of a reference Jacobian J_ref is kept while the linear part (ag0, element
    values) is unchanged. When the current Jacobian differs from J_ref only on the diagonal
    (PWL cells that changed segment), the solve is corrected with the Woodbury identity:
    J = J_ref + E D E^T, J^-1 F = y - Z D (I + Z_S D)^-1 y_S, y = J_ref^-1 F, Z = J_ref^-1 E
    (one solve per changed unknown, cached). It refactors instead past a few dozen changed
    unknowns, or when the loss bound of ``_update`` exceeds LOSS_MAX (a change that is huge
    against J_ref, e.g. an exponential diode turning on, or one that nearly cancels an
    entry of J_ref: the correction would cancel digits that a fresh factorisation keeps).

    A strictly diagonally dominant Jacobian (the usual case at a transient step of the cell
    array, where ag0*C dominates) is solved by relaxation sweeps to rounding instead
    (``mna.dominant``): no factorisation, no columns.

    After each factorisation it checks whether J_ref is a nonsingular M-matrix (off-diagonal
    entries <= 0 and w = J_ref^-1 1 > 0); then |J^-1 F| <= ||F||_inf w / (1 - beta) with
    beta = max(|J - J_ref| w) < 1 (for diagonal changes, decreases only), a rigorous bound
    used to recognise converged iterates without a solve.
    """

    NEW_MAX = 24   # new Woodbury columns in one step before refactoring is cheaper
    TOTAL_MAX = 96  # Woodbury columns held before refactoring
    CACHE = 12     # factorisations kept by linear part (step size), most recent first
    LOSS_MAX = 1e3  # accuracy a Woodbury correction may lose against its reference solve
    WITNESS = 2.0  # off-diagonal sum / |diagonal| of a row that surely refuses dominance

    def __init__(self, system, rho_max=RHO_MAX, factorise=True):
        """``rho_max``: the largest row ratio the sweeps take on (``DominantJacobian``);
        ``factorise`` False: never an LU, a Jacobian the sweeps cannot solve raises
        ``NotDominant`` instead."""
        self.system = system
        self.factorise = factorise
        self.lu = None
        self.lin_key = None
        self.jnl_ref = None
        self.ders = None  # derivative arrays the solve is currently set up for
        self.w = None
        self.factorizations = 0
        self.solves = 0
        self.skipped = 0
        self.woodbury_columns = 0
        self.woodbury_refused = 0  # updates refactored instead: loss bound above LOSS_MAX
        self.last_loss = None      # loss bound of the last update considered
        self._lin_key = None
        self._jlin = None
        self._jlin_full = None  # (whole data, matrix) of the linear part, when built
        self._jlin_diag = None
        self._cache = {}  # linear-part key -> (lu, jnl_ref, w, w_max, Woodbury columns)
        self._cache_clean = None  # when not None: the linear version of every key in ``_cache``
        self._pattern = None  # (off-diagonal mask, column of each slot): the LU path's, on use
        self._reset_update()
        self.dominant = DominantJacobian(system, rho_max)
        self.mode = None      # "dominant" or "lu": how solve() works for the prepared Jacobian
        self._dom_args = None  # (jl_data, lin_key, ders, jnl) of the dominant Jacobian
        self._dom_diag = None
        self.lu_uses = 0  # prepares and solves on the LU path (a Newton memo needs none)
        self.newton_memo = None  # (inputs, entry state, result) of the last Newton solve
        self._witness = None  # a row that refused dominance (``_take_witness``)

    @property
    def linear_key(self):
        """The key of the linear part last set up (``linear_part``), or None."""
        return self._lin_key

    @property
    def linear_data(self):
        """The whole data (on the pattern) of the linear part last set up, or None."""
        return None if self._jlin is None else self._full(self._jlin[0], self._lin_key)

    @property
    def linear_diagonal(self):
        """The diagonal of the linear part last set up, or None."""
        return self._jlin_diag

    def _reset_update(self):
        self._zcol = {}          # unknown -> (row indices, values) of its column of Z
        self._S = None           # unknowns where J differs from J_ref (None: J == J_ref)
        self.beta = 0.0

    def linear_part(self, ag0, extra_diag=None):
        """(data, matrix) of G + ag0*C (+ diagonal additions), cached by ag0, with its
        diagonal ``linear_diagonal``. When C lies on the diagonal (``System.c_diag``), data
        is G's own array, right off the diagonal only (G + ag0*C there is G + 0.0: the same
        numbers); the whole data is then built only where it is read (``_full``)."""
        s = self.system
        key = (ag0, s.linear_version, None if extra_diag is None else hash(extra_diag.tobytes()))
        if key != self._lin_key:
            last = self._jlin  # G's own array with another diagonal: copied (``matvec_form``)
            like = last[1] if last is not None and last[0] is s.g_data else None
            self._jlin = self._jlin_full = None
            c_diag = getattr(s, "c_diag", None)
            if c_diag is not None:
                d = s.g_data[s.diag_slots]
                if ag0:
                    d = d + ag0 * c_diag
                if extra_diag is not None:
                    d = d + extra_diag
                self._jlin = (s.g_data, s.matvec_form(s.g_data, d, like))
                self._jlin_diag = d
            else:
                data = s.g_data + ag0 * s.c_data if ag0 else s.g_data.copy()
                if extra_diag is not None:
                    data = data.copy()
                    data[s.diag_slots] += extra_diag
                self._jlin = self._jlin_full = (data, s.matvec_form(data))
                self._jlin_diag = data[s.diag_slots]
            self._lin_key = key
        return self._jlin

    def _full(self, jl_data, lin_key):
        """The whole linear data of which ``jl_data`` (``linear_part``'s for ``lin_key``)
        may hold the off-diagonal entries only: built on first use for the linear part set
        up. An array not from ``linear_part`` is whole already."""
        jlin, whole = self._jlin, self._jlin_full
        if jlin is None or jl_data is not jlin[0]:
            return jl_data
        if lin_key != self._lin_key:  # its diagonal is no longer known
            raise RuntimeError("linear data of a linear part no longer set up")
        if whole is None:
            full = jl_data.copy()
            full[self.system.diag_slots] = self._jlin_diag
            whole = self._jlin_full = (full, jlin[1])
        return whole[0]

    def matches(self, lin_key, ders):
        """True when solve() already uses the Jacobian with this linear part and these ders."""
        if self.mode == "dominant":
            key, ref = self._dom_args[1], self._dom_args[2]
        elif self.lu is not None:
            key, ref = self.lin_key, self.ders
        else:
            return False
        return key == lin_key and ref is not None and _same_arrays(ders, ref)

    def state_token(self):
        """What decides the next solves besides their inputs: (linear key, derivative arrays)
        of the dominant Jacobian; None in LU mode (its rounding depends on the LU history)."""
        if self.mode != "dominant":
            return None
        return self._dom_args[1], self._dom_args[2]

    @staticmethod
    def same_state(a, b):
        return a[0] == b[0] and _same_arrays(a[1], b[1])

    def can_bound(self, lin_key):
        """True when surely_converged() can bound updates for this linear part."""
        if self.mode == "dominant":
            return self._dom_args[1] == lin_key
        return self.w is not None and self.lin_key == lin_key

    def prepare(self, jl_data, lin_key, ders, jnl):
        """Set solve() up for the Jacobian jl_data + jnl (its derivative arrays ``ders``)."""
        if self._still_refused(jl_data, lin_key, jnl):
            self.dominant.forget()
        else:
            d = jnl.total_diag(self._jlin_diag)
            nl_offdiag = self.system.nl_offdiag  # then the setup reads every entry
            data = self._full(jl_data, lin_key) if nl_offdiag else jl_data
            diag = self.dominant.setup(data, d, jnl, lin_key, nl_offdiag)
            if diag is not None:
                self.mode = "dominant"
                self._dom_args = (jl_data, lin_key, list(ders), jnl)
                self._dom_diag = diag
                return
            self._take_witness(d)
        if not self.factorise:
            raise NotDominant(f"the Jacobian is not dominant enough for the sweeps (a row "
                              f"ratio above {self.dominant.rho_max:g})")
        self.mode = "lu"
        self.lu_uses += 1
        self._prepare_lu(jl_data, lin_key, ders, jnl)

    def _still_refused(self, jl_data, lin_key, jnl):
        """True when the row that kept the last Jacobian from dominance (``_take_witness``)
        has off-diagonal entries summing to at least WITNESS times its |diagonal| in this
        one too: ``DominantJacobian.setup`` refuses it then, far beyond rounding."""
        w = self._witness
        if w is None:
            return False
        slots, at = w
        nl = jnl.data
        jl_data = self._full(jl_data, lin_key)
        off = float(np.abs(jl_data[slots] + nl[slots]).sum())
        return abs(float(jl_data[at] + nl[at])) * self.WITNESS <= off

    def _take_witness(self, d):
        """After a refused setup with diagonal ``d``: the row farthest from dominance, kept
        as ``_witness`` (its off-diagonal slots, its diagonal slot) when its off-diagonal sum
        is at least WITNESS times its |diagonal|. Only for stateful devices (MOSFETs: a
        Jacobian seldom dominant, new at every iteration, set up anew at every ``setup``),
        where a skipped setup leaves nothing behind. The rows and columns are the swept ones
        (``DominantJacobian.perm``: pinned unknowns left out), as in the setup's test."""
        s, dom = self.system, self.dominant
        self._witness = None
        if not (getattr(s, "stateful", False) and s.nl_offdiag):
            return
        swept = dom.perm
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = dom.offsum[swept] / np.abs(d[swept])
        j = int(np.argmax(np.where(np.isnan(ratio), 0.0, ratio)))
        if ratio[j] >= self.WITNESS:
            k = int(swept[j])
            kept = np.zeros(s.n, bool)
            kept[swept] = True
            offdiag, cols = self._slots()
            slots = np.flatnonzero((s.indices == k) & offdiag & kept[cols])
            self._witness = (slots, int(s.diag_slots[k]))

    def _slots(self):
        """(off-diagonal mask, column) of every slot of the pattern, built on first use (a
        dominant Jacobian never needs them: two nnz-sized arrays fewer)."""
        if self._pattern is None:
            s = self.system
            cols = np.repeat(np.arange(s.n), np.diff(s.indptr))
            self._pattern = (s.indices != cols, cols)
        return self._pattern

    def _prepare_lu(self, jl_data, lin_key, ders, jnl):
        jl_data = self._full(jl_data, lin_key)
        if self.lu is None or self.lin_key != lin_key:
            if not self._restore(lin_key):
                return self.factor(jl_data + jnl.data, lin_key, ders, jnl)
        dj = jnl.data - self.jnl_ref
        if dj[self._slots()[0]].any():  # an off-diagonal change (the test below finds it too)
            return self.factor(jl_data + jnl.data, lin_key, ders, jnl)
        nz = np.flatnonzero(dj)
        if nz.size == 0:
            self._S = None
            self.beta = 0.0
        else:
            s = self.system
            rows = s.indices[nz]
            if (s.diag_slots[rows] != nz).any():  # an off-diagonal change: refactor
                return self.factor(jl_data + jnl.data, lin_key, ders, jnl)
            new = [r for r in rows.tolist() if r not in self._zcol]
            if len(new) > self.NEW_MAX or len(self._zcol) + len(new) > self.TOTAL_MAX:
                return self.factor(jl_data + jnl.data, lin_key, ders, jnl)
            if new:
                self._add_columns(new)
            d = dj[nz]
            update = self._update(rows, d)
            if update is None:  # the correction would lose digits a fresh LU keeps
                self.woodbury_refused += 1
                return self.factor(jl_data + jnl.data, lin_key, ders, jnl)
            self._S = update
            self.beta = self._beta_diag(rows, d)
        self.ders = list(ders)

    def _update(self, rows, d):
        """(rows, Z D, LU of C) for the diagonal change ``d`` at ``rows``, C = I + (Z D)_S;
        None when its loss bound exceeds LOSS_MAX (a fresh factorisation is then taken).

        y = J_ref^-1 F = x + Z D x_S, so |y| <= (1 + g) |x| with g = ||Z D||_inf, and the
        solution of C u = y_S is u = x_S exactly. x = y - Z D u therefore cancels at most
        (1 + g) |x|; u carries the rounding of its solve (kappa_1(C)) and of forming C
        (about (1 + g) ||C^-1||_1), both magnified by g when multiplied by Z D:
        loss = 1 + g + g ||C^-1||_1 (||C||_1 + 1 + g), with LAPACK's estimate of ||C^-1||_1,
        bounds how much less accurate x is than the reference solve y.
        """
        dense = lapack()
        zd = _Columns([(i, v * dj) for (i, v), dj in
                       zip((self._zcol[r] for r in rows.tolist()), d)], self.system.n)
        g = float(zd.abs_row_sums().max())
        self.last_loss = 1.0 + 2.0 * g  # kappa >= 1: a lower bound of the loss
        if not self.last_loss <= self.LOSS_MAX:
            return None
        cap = np.eye(len(rows)) + zd.rows(rows)
        # scipy.linalg.lu_factor's call; an exactly singular C (info > 0): rcond 0 refuses it
        lu = dense.dgetrf(cap, overwrite_a=False)[:2]
        norm = float(np.abs(cap).sum(axis=0).max())
        rcond, info = dense.dgecon(lu[0], norm, norm="1")
        inv_norm = 1.0 / (rcond * norm) if info == 0 and rcond > 0.0 else np.inf
        self.last_loss = 1.0 + g + g * inv_norm * (norm + 1.0 + g)
        if not self.last_loss <= self.LOSS_MAX:
            return None
        return rows, zd, lu

    def _restore(self, lin_key):
        """Take up a kept factorisation of this linear part (a step size seen before)."""
        entry = self._cache.pop(lin_key, None)
        if entry is None:
            return False
        self._cache[lin_key] = entry  # most recent last
        self.lu, self.jnl_ref, self.w, self.w_max, self._zcol = entry
        self.lin_key = lin_key
        self._S = None
        self.beta = 0.0
        return True

    def _keep(self):
        version = self.system.linear_version
        if version != self._cache_clean:  # else no key of another version is held
            for key in [k for k in self._cache if k[1] != version]:
                del self._cache[key]  # element values changed: never valid again
        self._cache_clean = version if self.lin_key[1] == version else None
        self._cache.pop(self.lin_key, None)
        self._cache[self.lin_key] = (self.lu, self.jnl_ref, self.w, getattr(self, "w_max", 0.0),
                                     self._zcol)
        while len(self._cache) > self.CACHE:
            del self._cache[next(iter(self._cache))]

    def _add_columns(self, rows):
        """Columns ``rows`` of J_ref^-1 (one multi-right-hand-side solve), kept sparse: entries
        below 1e-17 of a column's largest are dropped (far below rounding in the correction)."""
        e = np.zeros((self.system.n, len(rows)), order="F")
        e[rows, np.arange(len(rows))] = 1.0
        z = self.lu.solve(e).reshape(self.system.n, len(rows))
        self.solves += len(rows)
        self.woodbury_columns += len(rows)
        for k, r in enumerate(rows):
            col = z[:, k]
            keep = np.flatnonzero(np.abs(col) > 1e-17 * np.max(np.abs(col)))
            self._zcol[r] = (keep, col[keep])

    def _beta_diag(self, rows, d):
        """beta for a diagonal change d at ``rows``: only decreases count (M-matrix monotony)."""
        if self.w is None:
            return 1.0
        neg = np.maximum(-d, 0.0)
        return float(np.max(neg * self.w[rows])) if len(rows) else 0.0

    def factor(self, data, lin_key, ders, jnl):
        s = self.system
        if not finite(data):  # a load overflowed: a failed Newton, not a singular J
            from .newton import NewtonFailure
            self.lu = None
            self.lin_key = None
            m = s.matrix(np.where(np.isfinite(data), 0.0, 1.0)).tocoo()
            raise NewtonFailure(int(m.row[m.data != 0][0]))
        try:
            self.lu = factorize(s, data)
        except RuntimeError:
            try:  # a tiny pivot the diagonal preference kept: partial pivoting instead
                self.lu = factorize_pivoting(s, data)
            except RuntimeError:
                self.lu = None
                self.lin_key = None
                raise SimulationError(f"singular matrix: {describe_singular(s, data)}") from None
        self.lin_key = lin_key
        self.jnl_ref = jnl.data
        self.ders = list(ders)
        self.factorizations += 1
        self._reset_update()
        self.w = None
        # the M-matrix bound serves only Newton's skipped solves, never taken with stateful
        # devices (MOSFETs): their circuits need not solve for w at every factorisation
        if not getattr(s, "stateful", False) and np.all(data[self._slots()[0]] <= 0.0):
            w = self.lu.solve(np.ones(s.n))
            self.solves += 1
            if np.all(w > 0.0) and np.all(np.isfinite(w)):
                self.w = w * (1.0 + 1e-9) + 1e-300
                self.w_max = float(np.max(self.w))
        self._keep()

    def solve(self, rhs, scale=0.0, budget=0.0):
        """J^-1 rhs; ``scale``, the largest |x| of the iterate the update applies to, sets the
        dominant solve's accuracy; ``budget``: how far below every unknown's tolerance an
        update may be dropped (``mna.front``; sweeps only)."""
        self.solves += 1
        if self.mode == "dominant":
            y = self.dominant.solve(rhs, scale, budget)
            if y is not None:
                return y
            if not self.factorise:
                raise NotDominant("rounding kept the sweeps from their bound")
            self.mode = "lu"  # rounding kept the bound from being met: factorise after all
            self._prepare_lu(*self._dom_args)
        self.lu_uses += 1
        y = self.lu.solve(rhs)
        if self._S is None:
            return y
        rows, zd, cap = self._S
        lu, piv = cap
        u = lapack().dgetrs(lu, piv, y[rows], trans=0, overwrite_b=False)[0]  # lu_solve's call
        return y - zd.dot(u)

    def swept_budget(self, tol, abs_x):
        """``front.BUDGET`` of the smallest Newton tolerance among the unknowns the sweeps
        solve (``DominantJacobian.swept_budget``), for the Jacobian prepared; 0 when no front
        can use it."""
        if self.mode != "dominant":
            return 0.0
        return self.dominant.swept_budget(tol, abs_x)

    def surely_converged(self, F, jnl, tolvec):
        """True when every Newton update J^-1 F is provably within ``tolvec``.

        ``jnl``: the current nonlinear Jacobian (``NlJacobian``), or None when solve() is set up
        for it. Uses |J^-1 F| <= ||F||_inf w / (1 - beta) (Neumann series of M-matrices; a
        diagonal increase only shrinks J^-1, so for diagonal changes only decreases count).
        For a dominant Jacobian the bound is Varah's (``DominantJacobian.within``).
        """
        if self.mode == "dominant":
            return self._dominant_converged(F, jnl, tolvec)
        w = self.w
        if w is None:
            return False
        fmax = float(np.abs(F).max()) if len(F) else 0.0
        if jnl is None:
            beta = self.beta
        else:
            dj = jnl.data - self.jnl_ref
            nz = np.flatnonzero(dj)
            rows = self.system.indices[nz]
            if (self.system.diag_slots[rows] == nz).all():
                beta = self._beta_diag(rows, dj[nz])
            else:
                # |dJ| @ w summed column by column, as SciPy's CSC product sums it
                beta = float(np.max(np.bincount(self.system.indices, np.abs(dj) * w[self._slots()[1]],
                                                minlength=self.system.n)))
        if beta >= 0.5:
            return False
        bound = fmax / (1.0 - beta)
        if bound * self.w_max <= tolvec.floor:
            return True
        return bool((bound * w <= tolvec.full).all())

    def _dominant_converged(self, F, jnl, tolvec):
        if jnl is None:
            diag = self._dom_diag
        elif self.system.nl_offdiag:
            return False
        else:
            diag = jnl.total_diag(self._jlin_diag)  # can_bound: the prepared linear part
        return self.dominant.within(F, diag, tolvec)


def _same_arrays(xs, ys):
    """True when the two lists hold the same derivative arrays (objects). The devices
    return a new array object whenever its values may differ (``devices.bsource.BGroup.eval``;
    a MOS load's is a new view of rows the next load rewrites, ``devices.mosfet.MosGroup.
    eval``, read before it), so the arrays are held, not copied, and never compared entry by
    entry: equal values in a new array only cost a setup."""
    return len(xs) == len(ys) and all(x is y for x, y in zip(xs, ys))


class _Columns:
    """The Woodbury columns Z (n x k, column j the sparse pair (rows, values)) for the few
    products the update needs, without building a sparse matrix every Newton iteration."""

    __slots__ = ("n", "k", "index", "value", "col")

    def __init__(self, cols, n):
        self.n, self.k = n, len(cols)
        self.index = np.concatenate([c[0] for c in cols])
        self.value = np.concatenate([c[1] for c in cols])
        self.col = np.repeat(np.arange(len(cols)), [len(c[0]) for c in cols])

    def rows(self, rows):
        """Z[rows, :] as a dense (len(rows), k) array."""
        at = np.full(self.n, -1)
        at[rows] = np.arange(len(rows))
        hit = at[self.index]
        keep = hit >= 0
        out = np.zeros((len(rows), self.k))
        out[hit[keep], self.col[keep]] = self.value[keep]
        return out

    def dot(self, v):
        """Z @ v, summed entry by entry in column order as SciPy's CSC product does."""
        return np.bincount(self.index, self.value * v[self.col], minlength=self.n)

    def abs_row_sums(self):
        """sum_j |Z_ij| for every row i (the infinity norm's terms)."""
        return np.bincount(self.index, np.abs(self.value), minlength=self.n)


def describe_singular(system, data):
    """Name a node that has no path to ground through the Jacobian's nonzero couplings."""
    sp = scipy_ext.imported("scipy.sparse")
    connected_components = scipy_ext.imported("scipy.sparse.csgraph").connected_components

    n = system.n
    m = system.matrix(data).tocoo()
    keep = m.data != 0
    rows, cols, vals = m.row[keep], m.col[keep], m.data[keep]
    # a row whose node-voltage entries do not cancel is tied to ground through some element
    # (a conductance to ground, a voltage source from ground); a resistor between two
    # nodes adds entries that cancel in both rows
    on_nodes = cols < system.n_nodes
    total = np.bincount(rows[on_nodes], vals[on_nodes], minlength=n)
    size = np.bincount(rows[on_nodes], np.abs(vals[on_nodes]), minlength=n)
    grounded = np.abs(total) > 1e-9 * size
    off = rows != cols
    g = sp.coo_matrix((np.ones(off.sum()), (rows[off], cols[off])), shape=(n, n))
    ncomp, labels = connected_components(g, directed=False)
    for c in range(ncomp):
        members = np.flatnonzero(labels == c)
        if not grounded[members].any():
            return f"node {system.unknown_name(members[0])} has no DC path to ground"
    diag = np.zeros(n)
    m2 = system.matrix(data).tocoo()
    on = m2.row == m2.col
    np.add.at(diag, m2.row[on], m2.data[on])
    k = int(np.argmin(np.abs(diag)))
    return f"check node {system.unknown_name(k)} (floating or in a loop of voltage sources)"
