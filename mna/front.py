"""Work along the front: relaxation sweeps over the unknowns whose update can matter.

During a wave most of a cell array is at rest or settled: its residual F is a rounding
residue, and J y = F changes those unknowns by less than the engine already counts as zero
(``newton.QUIET``: 1e-12 of ngspice's tolerance). ``active`` finds, by the contraction bound
of ``mna.dominant``, the unknowns the update can reach beyond a budget B; the sweeps then run
over those rows only (``GatheredRows``), with y = 0 elsewhere.

The bound. With M = -D^-1 N (row sums of |M| at most rho < 1) and c = D^-1 F, the solution is
y* = sum_k M^k c, and (M^k c)_i reads c_j only at graph distance dist(i, j) <= k. Take
theta = rho^0.1, q = rho / theta and tau = B (1 - theta)(1 - rho) / 2. Every unknown j with
|c_j| > tau is active together with the unknowns within its reach
D_j = ceil(log(|c_j| / tau) / log(1 / q)) - 1. For i outside the active set A every j then
has |c_j| <= tau q^-dist(i, j), so |(M^k c)_i| <= rho^k tau q^-k = tau theta^k and
|y*_i| <= tau / (1 - theta). The rows of A solved with y = 0 outside give y' with
|y'_A - y*_A| <= rho / (1 - rho) max |y*_I|: the update returned differs from J^-1 F by at most
B / 2 beyond the sweeps' own bound (the factor 2 covers the rounding of c and rho).

``CNNPATH_FRONT=0`` turns this off (every solve sweeps every row, as before), ``1`` turns it
on at any size; unset, systems of ``MIN_SIZE`` unknowns or more use it, but for those with
stateful devices (MOSFETs), which use it only at ``1`` (``forced``).
"""

import math
import threading

import numpy as np

from . import accel, jit
from .kernels import distinct, neighbours, ranges

MIN_SIZE = 2500  # unknowns below which the full sweeps are kept (the front does not pay)
MAX_SHARE = 0.3  # above this share of unknowns active, the full sweeps are cheaper
WARM_SHARE = 0.1  # ... and above this one when the full sweeps start warm (hardware mode)
MARGIN = 3       # cells a new active set reaches beyond the bound, to serve several solves
BUDGET = 1e-10   # fraction of the smallest Newton tolerance an update may leave out
SLACK = 1e-9     # the compiled reach test's margin (``Reach._kept``), relative


def size_switch(variable, n, min_size):
    """The switch of environment ``variable`` for a system of ``n`` unknowns, as
    ``accel.current()`` sets it: ``0`` (or ``false``, ``no``, ``off``): off; ``1`` (``true``,
    ``yes``, ``on``): on; unset: on from ``min_size`` unknowns."""
    return accel.current().on_for(accel.NAMES[variable], n, min_size)


def enabled(n):
    """Whether a system of ``n`` unknowns restricts its sweeps to the front
    (``CNNPATH_FRONT``, ``size_switch``, from ``MIN_SIZE`` unknowns)."""
    return size_switch("CNNPATH_FRONT", n, MIN_SIZE)


def forced():
    """Whether the front is switched on at any size (``CNNPATH_FRONT=1``). Systems with
    stateful devices (MOS gates) use it only then: the first Newton iteration of their time
    points has sources nearly everywhere, and the sets of the others did not pay on the
    arrays measured (docs/mos-gates.md)."""
    return accel.current().front is True


def threshold(rho, budget):
    """(tau, log(1 / q)) of the bound for contraction ``rho`` and ``budget``: an unknown with
    |c| <= tau is no source (tau 0: no set can be proved)."""
    if rho > 0.0:
        theta = rho ** 0.1
        log_q = math.log(theta / rho)
    else:
        theta, log_q = 0.0, math.inf
    return 0.5 * budget * (1.0 - theta) * (1.0 - rho), log_q


class Reach:
    """The coupling graph of n unknowns (edges (rows, cols), either direction) and the active
    set of the last right-hand sides (``active``), kept while it still covers them."""

    def __init__(self, n, rows, cols, keep=False):
        self.indptr, self.indices = neighbours(n, rows, cols)
        # per unknown, how far beyond it the active set reaches (-1: not active); the max
        # over the sources j of r_j - dist(i, j) when the set was built
        self._field = np.full(n, -1, np.int64)
        self._mark = None  # ``distinct``'s scratch for the NumPy build, made on first use
        self._seen = np.zeros(n, bool)  # ``_sorted_set``'s scratch, False between calls
        # ``keep``: a build that fails leaves the kept set (new sets are built in a second
        # field); else the set is dropped when a new one is built
        self._spare = np.full(n, -1, np.int64) if keep else None
        self.act = None   # the active set (sorted positions), or None
        self.builds = 0   # active sets built
        self._wait = self._backoff = 0  # solves to skip after a set too large to pay

    def active(self, ac, rho, budget, limit):
        """Sorted positions of the unknowns whose update can exceed ``budget`` / 2 (``ac``:
        |c| = |D^-1 F|, ``rho``: the largest row ratio r_i / |d_i|; see the module text), or
        None when more than ``limit`` unknowns would be active.

        The set is kept from call to call while every source j (|c_j| > tau) still lies
        within it by its reach (D_j <= field_j); a new one reaches ``MARGIN`` further, so
        that it serves while the front moves on."""
        tau, log_q = threshold(rho, budget)
        if not tau > 0.0:
            return None
        k = jit.kernels(len(ac))
        if k is not None and k.count_above(ac, tau, limit) > limit:
            return None  # ``active_from``'s first test, without gathering the sources
        big = np.flatnonzero(ac > tau)
        return self.active_from(big, ac[big], tau, log_q, limit)

    def counted(self, ac, tau, log_q, limit):
        """``active`` once at most ``limit`` unknowns are known to have |c| > tau
        (``threshold``'s tau, log_q): the sources are gathered only when a set is tried."""
        if self.act is None and self._wait > 0:  # ``active_from``'s next test
            self._wait -= 1
            return None
        big = np.flatnonzero(ac > tau)
        return self.active_from(big, ac[big], tau, log_q, limit)

    def active_from(self, big, ac_big, tau, log_q, limit):
        """``active`` given its sources ``big`` (positions, |c| = ``ac_big`` > tau) and
        ``threshold``'s (tau, log_q): every unknown left out has |c| <= tau."""
        if big.size > limit:
            return None
        if self.act is None and self._wait > 0:  # no set to keep: ``need`` is not read
            self._wait -= 1
            return None
        kept = self._kept(big, ac_big, tau, log_q)
        if kept:
            return self.act
        if math.isinf(log_q):
            need = np.zeros(big.size)
        else:
            need = np.log(ac_big / tau) / log_q  # D_j = ceil(need) - 1
        if kept is None and self.act is not None and bool(np.all(need <= self._field[big] + 1)):
            return self.act
        if self._wait > 0:  # the last set was too large: the full sweeps for a while
            self._wait -= 1
            return None
        act = self._build(big, np.ceil(need).astype(np.int64) - 1 + MARGIN, limit)
        if act is None:
            self._backoff = min(2 * self._backoff + 1, 64)
            self._wait = self._backoff
        else:
            self._backoff = 0
        return act

    def _kept(self, big, ac_big, tau, log_q):
        """Whether the kept set still covers the sources ``big`` (``active_from``'s test) as
        the compiled pass decides it without NumPy's logarithm (``jitkernels.within_reach``);
        None when it is not asked or leaves it to that test."""
        k = jit.fused() if self.act is not None and not math.isinf(log_q) else None
        if k is None:
            return None
        got = k.within_reach(big, ac_big, tau, log_q, self._field, SLACK)
        return None if got < 0 else bool(got)

    def _build(self, big, r, limit):
        """The active set of sources ``big`` with reaches ``r`` (a max-plus dilation on the
        graph, level by level from the farthest reach down: each unknown is expanded once,
        at its final reach), or None past ``limit`` unknowns (the kept set then stays only
        when the Reach was made to ``keep`` it)."""
        field = self._field if self._spare is None else self._spare
        if self.act is not None and self._spare is None:
            field[self.act] = -1
            self.act = None
        self.builds += 1
        if not big.size:
            return self._take(big)
        field[big] = r
        order = np.argsort(_small(-r), kind="stable")
        by_r, r_sorted = big[order], -r[order]  # ascending -r: farthest reach first
        k = jit.fused()
        if k is not None:  # the same sets, level by level, in one compiled call
            buf = np.empty(big.size + int(limit) + len(field) + 1, np.int64)
            count = k.reach_build(by_r, r_sorted, self.indptr, self.indices, field, int(limit),
                                  buf)
            if count < 0:
                return None
            # (numpy 2.4's hashing ``np.unique`` took 60 ms for 53 000 entries of a 512 x 512
            # build; ``_sorted_set``: 0.34 ms for 83 000 entries of 262 144 unknowns, where
            # the sort of ``kernels.unique`` took 0.93 ms)
            return self._take(self._sorted_set(buf[:count]) if r_sorted[0] < 0
                              else np.sort(big))
        if self._mark is None:
            self._mark = np.zeros(len(field), np.int64)
        mark = self._mark
        touched, count = [big], big.size
        cur = big[:0]
        indptr, indices = self.indptr, self.indices
        for level in range(int(-r_sorted[0]), 0, -1):
            lo, hi = np.searchsorted(r_sorted, [-level, -level + 1])
            cur = np.concatenate((cur, by_r[lo:hi]))
            cur = cur[field[cur] == level]
            nb = indices[ranges(indptr[cur], indptr[cur + 1])]
            nb = nb[field[nb] < level - 1]
            field[nb] = level - 1
            nb = distinct(nb, mark)
            touched.append(nb)
            count += nb.size
            if count > limit:
                field[np.concatenate(touched)] = -1
                return None
            cur = nb
        act = self._sorted_set(np.concatenate(touched)) if len(touched) > 1 else np.sort(big)
        return self._take(act)

    def _sorted_set(self, a):
        """The distinct entries of ``a`` (unknowns), ascending: ``kernels.unique``, by marks
        in an array of the n unknowns (a scan of n bytes, against a sort of ``a``)."""
        seen = self._seen
        seen[a] = True
        out = np.flatnonzero(seen)
        seen[out] = False
        return out

    def _take(self, act):
        """Make ``act`` (built in the spare field, when there is one) the kept set."""
        if self._spare is not None:
            if self.act is not None:
                self._field[self.act] = -1
            self._field, self._spare = self._spare, self._field
        self.act = act
        return act


def _small(keys):
    """``keys`` (int64) as int16 when they fit, where NumPy's stable sort is a radix sort
    (0.15 ms for 20 000 reaches against 0.8 ms); the same order, as the keys compare the same."""
    if keys.size and -32768 <= keys.min() and keys.max() <= 32767:
        return keys.astype(np.int16)
    return keys


_scratch = threading.local()  # per thread: an int64 map of ``_FREE`` (``_positions``)
_FREE = np.iinfo(np.int64).max


def _positions(cols, col_rows, size):
    """Each entry of ``cols`` (in [0, size)) as its position in ``col_rows`` (distinct), or
    len(col_rows) where it is none of them. The map read holds ``_FREE`` between calls, so a
    call costs the entries it reads and writes, not a fill of ``size`` entries (on a
    512 x 512 array a build filled two maps of 131 073 entries, 80 us each)."""
    local = getattr(_scratch, "map", None)
    if local is None or local.size < size:
        local = _scratch.map = np.full(size, _FREE, np.int64)
    local[col_rows] = np.arange(len(col_rows))
    try:
        out = local[cols]
    finally:
        local[col_rows] = _FREE
    return np.minimum(out, len(col_rows), out=out)


class GatheredRows:
    """Rows ``rows`` of a block stored by diagonals (``dominant._DiagonalBlock``), for
    products with the block's columns ``col_rows`` only (the other colour's active rows), as
    a vector of their values padded by one zero; every other column (and the block's spare
    one, where a diagonal leaves it) reads that zero, as y = 0 outside the active set.

    ``take`` gathers the block's current values, again only when its data changed since
    (``_DiagonalBlock.version``), and then only the rows a refill changed (and the spare
    column's entries) when the block names them: ``takes`` counts the gathers."""

    def __init__(self, blk, rows, col_rows):
        n_cols = blk.stored.shape[1] - 1
        cols = rows[None, :] + blk.offsets[:, None]
        cols[(cols < 0) | (cols >= n_cols)] = n_cols  # outside the block: the spare column
        self._at = cols + (np.arange(len(cols)) * (n_cols + 1))[:, None]  # into the data
        self._edge = np.flatnonzero(cols == n_cols)  # entries reading the spare column
        self.cols = _positions(cols, col_rows, n_cols + 1)
        self.rows = rows
        self.blk, self.vals, self._version, self.takes = blk, None, None, 0

    def take(self):
        blk = self.blk
        if self._version == blk.version:
            return
        changed = None if self.vals is None else blk.refilled(self._version)
        k = jit.fused() if changed is not None else None
        if changed is None:
            self.vals = np.take(blk.flat, self._at)
        elif k is not None:  # the same copies in one compiled pass
            k.gathered_refresh(self.rows, changed, self._at, blk.flat, self.vals, self._edge)
        else:  # the same values: those of the changed rows read again (rows sorted)
            at = np.searchsorted(self.rows, changed)
            hit = at < len(self.rows)
            at = at[hit]
            at = at[self.rows[at] == changed[hit]]
            self.vals[:, at] = np.take(blk.flat, self._at[:, at])
            edge = self._edge
            self.vals.reshape(-1)[edge] = np.take(blk.flat, self._at.reshape(-1)[edge])
        self._version = blk.version
        self.takes += 1

    def apply(self, c, x_pad, out):
        """out = c + A[rows] x (``x_pad``: the values of ``col_rows``, then a zero), the
        diagonals added in ascending order as ``dia_matvec`` adds them."""
        p = self.vals * x_pad[self.cols]
        np.add(c, p[0], out=out)
        for k in range(1, len(p)):
            out += p[k]
