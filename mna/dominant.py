"""Solves with a strictly diagonally dominant Jacobian by relaxation sweeps, to rounding, no LU.

At a transient step the capacitive term ag0*C usually dominates the cell array's Jacobian
(80 x 80 grid at 1 ns: diagonal >= 5e-4 S, off-diagonal row sums 1e-4 S). With D the
diagonal and N the rest, M = -D^-1 N contracts in the max norm by rho = max_i r_i / |d_i|
(r_i: the off-diagonal row sums), whatever the nonlinear part of D, so y = D^-1 F + M y is
solved by iteration and a factorisation is never needed.

When the coupling graph is bipartite (the cell grid is: red and black cells), red-black
Gauss-Seidel is used: the black unknowns follow y_b <- c_b + M_br (c_r + M_rb y_b), a
contraction by gamma = rho_red * rho_black <= rho^2 per sweep; otherwise Jacobi (gamma =
rho). The sweep count comes from the a-priori bound |y* - y_k| <= gamma^k / (1 - gamma)
|y_1 - y_0| and is confirmed by the a-posteriori bound gamma / (1 - gamma) |y_k - y_k-1|: the
update is returned within half an ulp of the largest unknown (2^-53 max(|x|, |y|)), the
rounding the subtraction x - y makes anyway.
"""

import math

import numpy as np
import scipy.sparse as sp

from .kernels import adder

RHO_MAX = 0.8     # contraction above which a factorisation is cheaper
EPS = 2.0 ** -53  # accuracy of an update, relative to the largest unknown
MAX_SWEEPS = 400  # only rounding can keep the bound from being met; then LU takes over


def two_colouring(n, rows, cols):
    """A bool colour per unknown with every (rows, cols) edge joining two colours, or None.

    Breadth-first by whole levels (numpy), one component after another.
    """
    g = sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    g = (g + g.T).tocsr()
    indptr, indices = g.indptr, g.indices
    colour = np.full(n, -1, np.int8)
    colour[np.diff(indptr) == 0] = 0  # isolated unknowns
    while True:
        left = np.flatnonzero(colour < 0)
        if not left.size:
            break
        frontier = left[:1]
        colour[frontier] = 0
        c = 0
        while frontier.size:
            starts, ends = indptr[frontier], indptr[frontier + 1]
            counts = ends - starts
            # indices[starts[k] : ends[k]] for every k, in one gather
            offs = np.repeat(starts - np.concatenate(([0], np.cumsum(counts)[:-1])), counts)
            nb = indices[offs + np.arange(offs.size)]
            nb = np.unique(nb[colour[nb] < 0])
            c = 1 - c
            colour[nb] = c
            frontier = nb
    if np.any(colour[rows] == colour[cols]):
        return None
    return colour.astype(bool)


class _Block:
    """A block of -D^-1 N (rows of one colour, columns of the other, in solve order) as CSR:
    its values are taken from the Jacobian data per linear part and scaled at each setup."""

    def __init__(self, slots, r_local, c_local, shape):
        order = np.lexsort((c_local, r_local))
        self.slots = slots[order]
        self.row_of = r_local[order]
        indptr = np.concatenate(([0], np.cumsum(np.bincount(self.row_of, minlength=shape[0]))))
        self.m = sp.csr_matrix((np.zeros(len(order)), c_local[order].astype(np.int32),
                                indptr.astype(np.int32)), shape=shape)
        self.add = adder(self.m)  # out += m @ x

    def take(self, data):
        """Take the block's off-diagonal values from the Jacobian data array."""
        self.values = data[self.slots]

    def fill(self, neg_inv_d):
        """Scale the values by -1/d of their rows into the matrix."""
        np.multiply(self.values, neg_inv_d[self.row_of], out=self.m.data)


class DominantJacobian:
    """Relaxation sweeps for strictly diagonally dominant Jacobians; see the module docstring."""

    def __init__(self, system):
        self.system = system
        n = system.n
        rows = system.indices
        cols = np.repeat(np.arange(n), np.diff(system.indptr))
        off = rows != cols
        self._off_slots = np.flatnonzero(off)
        self._off_rows = rows[off]
        colour = two_colouring(n, rows[off], cols[off]) if off.any() else None
        if colour is None:  # Jacobi: one block, every row
            self.perm = np.arange(n)
            self.n_red = n
            self._blocks = [_Block(self._off_slots, rows[off], cols[off], (n, n))]
        else:
            red, black = np.flatnonzero(~colour), np.flatnonzero(colour)
            self.perm = np.concatenate((red, black))
            pos = np.empty(n, np.int64)
            pos[red] = np.arange(len(red))
            pos[black] = np.arange(len(black))
            self.n_red = len(red)
            sel_r = off & ~colour[rows]
            sel_b = off & colour[rows]
            self._blocks = [
                _Block(np.flatnonzero(sel_r), pos[rows[sel_r]], pos[cols[sel_r]],
                       (len(red), len(black))),
                _Block(np.flatnonzero(sel_b), pos[rows[sel_b]], pos[cols[sel_b]],
                       (len(black), len(red)))]
        self.red_black = colour is not None
        self._offsum = None
        self._key = None
        self.inv_d = None
        self.gamma = 1.0
        self.sweeps = 0

    def setup(self, jl_data, jnl, lin_key, nl_offdiag):
        """Take up the Jacobian jl_data + jnl (linear and nonlinear data on the pattern);
        return its diagonal, or None when it is not dominant enough (rho > RHO_MAX).

        ``nl_offdiag``: the nonlinear part has off-diagonal entries; otherwise the off-diagonal
        entries, their row sums and their blocks' values are those of the linear part, kept
        for ``lin_key``.
        """
        slots = self.system.diag_slots
        if nl_offdiag:
            data = jl_data + jnl
            self._key = None
            self._take_offdiag(data)
        elif self._key != lin_key:
            self._key = lin_key
            self._take_offdiag(jl_data)
        d = jl_data[slots] + jnl[slots]
        ad = np.abs(d)
        if not np.all(ad > self._offsum):
            return None
        ratio = (self._offsum / ad)[self.perm]
        if self.red_black:
            rho_r = float(np.max(ratio[:self.n_red], initial=0.0))
            rho_b = float(np.max(ratio[self.n_red:], initial=0.0))
            if max(rho_r, rho_b) > RHO_MAX:
                return None
            self.gamma = rho_r * rho_b
        else:
            self.gamma = float(np.max(ratio))
            if self.gamma > RHO_MAX:
                return None
        inv_d = 1.0 / d[self.perm]
        self.inv_d = inv_d
        neg = -inv_d
        if self.red_black:
            self._blocks[0].fill(neg[:self.n_red])
            self._blocks[1].fill(neg[self.n_red:])
        else:
            self._blocks[0].fill(neg)
        return d

    def _take_offdiag(self, data):
        self._offsum = np.bincount(self._off_rows, np.abs(data[self._off_slots]),
                                   minlength=self.system.n)
        for b in self._blocks:
            b.take(data)

    def _sweep_count(self, d1, tol):
        g = self.gamma
        if d1 <= tol or g == 0.0:
            return 1
        return max(1, math.ceil(math.log(tol * (1.0 - g) / d1) / math.log(g)))

    def solve(self, rhs, scale):
        """J^-1 rhs to EPS * max(scale, |J^-1 rhs|), or None when rounding stops the bound."""
        c = rhs[self.perm] * self.inv_d
        y = self._red_black(c, scale) if self.red_black else self._jacobi(c, scale)
        if y is None:
            return None
        out = np.empty_like(y)
        out[self.perm] = y
        return out

    def _jacobi(self, c, scale):
        add = self._blocks[0].add
        y_old, y = c.copy(), c.copy()
        add(y_old, y)
        self.sweeps += 1

        def step(y_from, y_to):
            np.copyto(y_to, c)
            add(y_from, y_to)
        return self._iterate(y_old, y, scale, step)

    def _red_black(self, c, scale):
        nr = self.n_red
        c_r, c_b = c[:nr], c[nr:]
        add_r, add_b = self._blocks[0].add, self._blocks[1].add
        red = np.empty(nr)

        def step(b_from, b_to):
            np.copyto(red, c_r)
            add_r(b_from, red)
            np.copyto(b_to, c_b)
            add_b(red, b_to)
        y_old = np.zeros(len(c) - nr)
        y = np.empty_like(y_old)
        step(y_old, y)
        self.sweeps += 1
        out = self._iterate(y_old, y, scale, step)
        if out is None:
            return None
        np.copyto(red, c_r)
        add_r(out, red)
        return np.concatenate((red, out))

    def _iterate(self, y_old, y, scale, step):
        """Sweeps from the first (y_old -> y) until the bounds meet the tolerance."""
        d1 = float(np.max(np.abs(y - y_old), initial=0.0))
        if not math.isfinite(d1):
            return y
        tol = EPS * max(scale, float(np.max(np.abs(y), initial=0.0)))
        if d1 == 0.0:
            return y
        target = self._sweep_count(d1, tol)
        g = self.gamma
        k = 1
        while True:
            while k < target:
                y_old, y = y, y_old
                step(y_old, y)
                k += 1
                self.sweeps += 1
            if g / (1.0 - g) * float(np.max(np.abs(y - y_old))) <= tol:
                return y
            if k >= MAX_SWEEPS:
                return None
            target = k + 1

    def within(self, F, diag, tolvec):
        """True when |J^-1 F| <= tolvec provably (a ``newton.TolVec``), J having this diagonal.

        Varah: |J^-1 F|_inf <= |F|_inf / min_i(|d_i| - r_i) =: B; when B is above the smallest
        tolerance, per unknown |y_i| <= (|F_i| + r_i B) / |d_i|. False when J is not dominant.
        """
        ad = np.abs(diag)
        margin = float(np.min(ad - self._offsum))
        if not margin > 0.0:
            return False
        aF = np.abs(F)
        ymax = float(np.max(aF)) / margin if len(F) else 0.0
        if ymax <= tolvec.floor:
            return True
        return bool(np.all((aF + self._offsum * ymax) / ad <= tolvec.full))
