"""Solves with a strictly diagonally dominant Jacobian by Jacobi sweeps, to rounding, no LU.

At a transient step the capacitive term ag0*C usually dominates the cell array's Jacobian
(80 x 80 grid at 1 ns: diagonal >= 5e-4 S, off-diagonal row sums 1e-4 S). Then the Jacobi
iteration y <- D^-1 (F - N y) contracts in the max norm by rho = max_i sum_j |N_ij| / |D_ii|
< 1, whatever the diagonal's nonlinear part, and a factorisation is never needed. The
iteration count comes from the a-priori bound |y* - y_k| <= rho^k / (1 - rho) |y_1 - y_0|
and is confirmed a posteriori: the returned update is within half an ulp of the largest
unknown (2^-53 max(|x|, |y|)), the rounding the subtraction x - y makes anyway.
"""

import math

import numpy as np

RHO_MAX = 0.5     # contraction above which a factorisation is cheaper
EPS = 2.0 ** -53  # accuracy of an update, relative to the largest unknown
MAX_SWEEPS = 200  # only rounding can keep the bound from being met; then LU takes over


class DominantJacobian:
    """Jacobi sweeps for one strictly diagonally dominant Jacobian; see the module docstring."""

    def __init__(self, system):
        self.system = system
        rows = system.indices
        cols = np.repeat(np.arange(system.n), np.diff(system.indptr))
        self._offdiag = rows != cols
        self._off_rows = rows[self._offdiag]
        self._key = None       # linear part the off-diagonal matrix belongs to
        self._off = None       # CSC matrix of the off-diagonal entries
        self._offsum = None    # sum_j |J_ij| over j != i
        self.inv_d = None
        self.rho = 1.0
        self.delta = 0.0
        self.sweeps = 0

    def setup(self, data, lin_key, nl_offdiag):
        """Take up the Jacobian ``data``; False when it is not dominant enough (rho > RHO_MAX).

        ``nl_offdiag``: the nonlinear part has off-diagonal entries, so the off-diagonal
        matrix is rebuilt even when the linear part is unchanged.
        """
        if nl_offdiag or self._key != lin_key:
            off = np.where(self._offdiag, data, 0.0)
            self._off = self.system.matrix(off)
            self._offsum = np.bincount(self._off_rows, np.abs(off[self._offdiag]),
                                       minlength=self.system.n)
            self._key = None if nl_offdiag else lin_key
        d = data[self.system.diag_slots]
        ad = np.abs(d)
        margin = ad - self._offsum
        if not np.all(margin > 0.0):
            return False
        rho = float(np.max(self._offsum / ad))
        if rho > RHO_MAX:
            return False
        self.inv_d = 1.0 / d
        self.rho = rho
        self.delta = float(np.min(margin))
        return True

    def solve(self, rhs, scale):
        """J^-1 rhs to EPS * max(scale, |J^-1 rhs|), or None when rounding stops the bound."""
        inv_d, off, rho = self.inv_d, self._off, self.rho
        y = rhs * inv_d
        if rho == 0.0:
            return y
        y_new = (rhs - off @ y) * inv_d
        self.sweeps += 1
        d1 = float(np.max(np.abs(y_new - y)))
        if not math.isfinite(d1) or d1 == 0.0:
            return y_new
        tol = EPS * max(scale, float(np.max(np.abs(y_new))))
        # sweeps from y for rho^k / (1 - rho) d1 <= tol, confirmed by the a-posteriori bound
        target = math.ceil(math.log(tol * (1.0 - rho) / d1) / math.log(rho)) if tol < d1 else 1
        k = 1
        buf = np.empty_like(y)
        while True:
            while k < target:
                y, y_new = y_new, y
                np.subtract(rhs, off @ y, out=buf)
                np.multiply(buf, inv_d, out=y_new)
                k += 1
                self.sweeps += 1
            if rho / (1.0 - rho) * float(np.max(np.abs(y_new - y))) <= tol:
                return y_new
            if k >= MAX_SWEEPS:
                return None
            target = k + 1

    def bound(self, F, diag):
        """Per-unknown bound on |J^-1 F| for the Jacobian with this diagonal (same off part).

        Varah: |J^-1 F|_inf <= |F|_inf / min_i(|d_i| - r_i), r the off-diagonal row sums;
        then |y_i| <= (|F_i| + r_i |y|_inf) / |d_i|. None when J is not dominant.
        """
        ad = np.abs(diag)
        margin = float(np.min(ad - self._offsum))
        if not margin > 0.0:
            return None
        aF = np.abs(F)
        ymax = float(np.max(aF)) / margin if len(F) else 0.0
        return (aF + self._offsum * ymax) / ad
