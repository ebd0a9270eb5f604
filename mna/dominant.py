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

A voltage source from a node to ground pins that node: its branch row reads y_a = s F_b, so
the node and the branch current leave the relaxation (``pinned_sources``). The other
unknowns solve J_RR y_R = F_R - J_RP y_P by the sweeps above (dominance is asked of J_RR
only), and the branch current follows from the node's row, y_b = s (F_a - J_a. y). Program
lines driving MOS gates are such sources: the gate columns then leave the matrix that is
swept, and the cell grid's red-black order remains.
"""

import math

import numpy as np

from . import front, jit, nl_stamps
from .kernels import (Csr, DiagonalLayout, adder, compact_index, finite, neighbours, ranges,
                      unique)

RHO_MAX = 0.8     # contraction above which a factorisation is cheaper
EPS = 2.0 ** -53  # accuracy of an update, relative to the largest unknown
MAX_SWEEPS = 400  # only rounding can keep the bound from being met; then LU takes over
_NONE = np.zeros(0)  # no second data array (``stamp_jit.take_offdiag``)


def two_colouring(n, rows, cols):
    """A bool colour per unknown with every (rows, cols) edge joining two colours, or None.

    Breadth-first by whole levels (numpy), one component after another.
    """
    indptr, indices = neighbours(n, rows, cols)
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
            nb = indices[ranges(indptr[frontier], indptr[frontier + 1])]
            nb = unique(nb[colour[nb] < 0])
            c = 1 - c
            colour[nb] = c
            frontier = nb
    if np.any(colour[rows] == colour[cols]):
        return None
    return colour.astype(bool)


def pinned_sources(system):
    """(nodes, branches, signs) of the voltage sources that join a node to ground, whose node
    no other element draws current from (its row holds the source's entry only: a line
    driving MOS gates) and whose branch current no other element reads. ``signs``:
    +1 when the node is the source's positive terminal, -1 when negative (the entries of the
    incidence stamps). None when there are none."""
    vs = getattr(system, "vsrc", None)  # (a bare matrix pattern has no sources)
    if vs is None or not len(vs):
        return None
    n = system.n
    pos, neg = np.asarray(vs.pos, np.int64), np.asarray(vs.neg, np.int64)
    grounded = (pos < 0) != (neg < 0)
    node = np.where(pos >= 0, pos, neg)
    ok = grounded & (np.bincount(node[grounded], minlength=n)[node] == 1)
    br = np.asarray(system.vbr, np.int64)
    rows = system.indices.astype(np.int64)
    cols = np.repeat(np.arange(n), np.diff(system.indptr))
    owner = np.full(n, -1, np.int64)  # branch unknown -> its source's node (the candidates)
    owner[br[ok]] = node[ok]
    is_br = owner >= 0
    # the branch column only in its node's row, the branch row only at its node (and the diagonal)
    branch_of = np.full(n, -1, np.int64)  # candidate node -> its branch unknown
    branch_of[node[ok]] = br[ok]
    is_node = branch_of >= 0
    off = rows != cols
    bad_col = is_br[cols] & off & (rows != owner[cols])  # a branch read elsewhere
    bad_row = is_br[rows] & off & (cols != owner[rows])  # a branch row beyond its node
    bad_node = is_node[rows] & off & (cols != branch_of[rows])  # current drawn from the node
    spoiled = np.zeros(n, bool)
    spoiled[cols[bad_col]] = True
    spoiled[rows[bad_row]] = True
    spoiled[branch_of[rows[bad_node]]] = True
    ok &= ~spoiled[br]
    if not ok.any():
        return None
    return node[ok], br[ok], np.where(pos >= 0, 1.0, -1.0)[ok]


class _Pinned:
    """The pinned nodes P and branches B of ``pinned_sources`` and the Jacobian slots the solve
    reads besides J_RR: J_RP (moved to the right-hand side) and the rows of P (off the
    diagonal, branch columns left out)."""

    def __init__(self, system, nodes, branches, signs, rows, cols):
        n = system.n
        self.nodes, self.branches, self.signs = nodes, branches, signs
        in_p = np.zeros(n, bool)
        in_p[nodes] = True
        out = in_p.copy()
        out[branches] = True
        self.keep = ~out  # the unknowns R that are swept
        off = rows != cols
        self.rp_slots = np.flatnonzero(off & self.keep[rows] & in_p[cols])
        self.rp_rows, self.rp_cols = rows[self.rp_slots], cols[self.rp_slots]
        row_pos = np.full(n, -1, np.int64)
        row_pos[nodes] = np.arange(len(nodes))
        self.p_slots = np.flatnonzero(off & in_p[rows] & ~np.isin(cols, branches))
        self.p_rows, self.p_cols = row_pos[rows[self.p_slots]], cols[self.p_slots]
        self.slots = np.concatenate((self.rp_slots, self.p_slots))

    def take(self, data, nl=None):
        """Take the slots' values from the Jacobian data, ``data + nl`` when ``nl`` is given
        (held, not changed; J_RP is read from them when a solve needs it)."""
        self._data = (data, nl)
        self._rp_vals = None
        self.p_vals = self._at(self.p_slots)

    def _at(self, slots):
        data, nl = self._data
        return data[slots] if nl is None else data[slots] + nl[slots]

    @property
    def rp_vals(self):
        if self._rp_vals is None:
            self._rp_vals = self._at(self.rp_slots)
        return self._rp_vals

    def rhs(self, rhs):
        """(y_P, F_R - J_RP y_P: a full-length array, ``rhs`` itself when y_P = 0).

        Once the pinned nodes sit at their sources' values (a program line after the first
        iteration) y_P is zero: every product J_RP y_P is then +-0 (the entries are finite),
        their sums from +0.0 are +0.0, and subtracting +0.0 leaves each entry of ``rhs`` as
        it is, so no product is formed."""
        y_p = self.signs * rhs[self.branches]
        if not y_p.any():
            return y_p, rhs
        y = np.zeros(len(rhs))
        y[self.nodes] = y_p
        return y_p, rhs - np.bincount(self.rp_rows, self.rp_vals * y[self.rp_cols],
                                      minlength=len(rhs))

    def finish(self, rhs, y_p, d_p, out):
        """Write y_P and the branch currents y_B = s (F_a - J_a. y) into ``out``."""
        out[self.nodes] = y_p
        out[self.branches] = 0.0
        acc = np.bincount(self.p_rows, self.p_vals * out[self.p_cols], minlength=len(y_p))
        out[self.branches] = self.signs * (rhs[self.nodes] - (acc + d_p * y_p))


def stepper(step):
    """``run(n, src, dst) -> (previous, latest, max |latest - previous|)`` doing ``n`` sweeps
    by ``step(y_from, y_to)``, the first from ``src`` into ``dst``, then back and forth (the
    difference in one scratch array, made at the first call)."""
    scratch = []

    def run(n, src, dst):
        step(src, dst)
        for _ in range(n - 1):
            src, dst = dst, src
            step(src, dst)
        if not scratch:
            scratch.append(np.empty_like(dst))
        diff = np.subtract(dst, src, out=scratch[0])
        return src, dst, float(np.abs(diff, out=diff).max(initial=0.0))
    return run


def block(slots, r_local, c_local, shape):
    """A block of -D^-1 N from its Jacobian slots and local (row, column) positions: by
    diagonals when it lies on a few (``kernels.DiagonalLayout``; a cell grid's red-black
    blocks lie on 5, about 0.8 full), else CSR."""
    layout = DiagonalLayout.of(r_local, c_local, shape)
    if layout is not None:
        return _DiagonalBlock(slots, layout)
    return _Block(slots, r_local, c_local, shape)


class _Block:
    """A block of -D^-1 N (rows of one colour, columns of the other, in solve order) as CSR:
    its values are taken from the Jacobian data per linear part and scaled at each setup."""

    def __init__(self, slots, r_local, c_local, shape):
        order = np.lexsort((c_local, r_local))
        self.slots = slots[order]
        self.row_of = r_local[order]
        indptr = np.concatenate(([0], np.cumsum(np.bincount(self.row_of, minlength=shape[0]))))
        self.m = Csr(np.zeros(len(order)), c_local[order].astype(np.int32),
                     indptr.astype(np.int32), shape)
        self.add = adder(self.m)  # out += m @ x

    def take(self, data):
        """Take the block's off-diagonal values from the Jacobian data array."""
        self.values = data[self.slots]

    def fill(self, neg_inv_d):
        """Scale the values by -1/d of their rows into the matrix."""
        np.multiply(self.values, neg_inv_d[self.row_of], out=self.m.data)

    def refill(self, rows, neg_inv_d):
        """``fill`` for the local ``rows`` only (``neg_inv_d``: their -1/d)."""
        ip = self.m.indptr
        k = ranges(ip[rows], ip[rows + 1])
        self.m.data[k] = self.values[k] * np.repeat(neg_inv_d, ip[rows + 1] - ip[rows])


def _destinations(off_slots, blocks):
    """Each off-diagonal slot's position among two blocks' values (``values_flat``; the
    second block's after the first's) when the blocks hold each slot once, else an empty
    array (``stamp_jit.take_offdiag_once``)."""
    if len(blocks) != 2:
        return np.zeros(0, np.int32)
    b0, b1 = blocks
    slots = np.concatenate((b0.slots, b1.slots))
    where = np.concatenate((b0.pos, b1.pos + b0.values_flat.size))
    order = np.argsort(slots, kind="stable")
    ranked = slots[order]
    if len(ranked) != len(off_slots) or not np.array_equal(ranked, off_slots[np.argsort(
            off_slots, kind="stable")]) or np.any(ranked[1:] == ranked[:-1]) or \
            where.max(initial=0) >= 2 ** 31:
        return np.zeros(0, np.int32)
    return where[order[np.searchsorted(ranked, off_slots)]].astype(np.int32)


class _DiagonalBlock:
    """``_Block`` stored by diagonals: its product reads no column indices, about 1.5x faster
    than CSR on the cell grid, with the same sums bit for bit. Every row has one position per
    diagonal (the spare column where the diagonal leaves the block). ``version`` counts the
    changes of the data (``fill``, ``refill``), for copies of it (``front.GatheredRows``);
    ``refilled`` names the rows the last refills changed."""

    LOG = 8  # refills whose rows are kept (``refilled``)

    def __init__(self, slots, layout):
        n_rows, n_cols = layout.shape
        offsets, width = layout.offsets.astype(np.int64), layout.width
        self.slots, self._pos, self._nd = slots, layout.pos, len(offsets)
        self.offsets = offsets  # int64, for ``jit.kernels()``
        self._n_rows, self._n_cols = n_rows, n_cols
        self._data = layout.zeros()
        self._flat = self._data.reshape(-1)
        self._values = np.zeros_like(self._data)
        # per diagonal, the columns the product reads and their rows: (k, column slice,
        # row slice)
        self._spans = [(k, slice(max(0, o), min(n_rows + o, n_cols)),
                        slice(max(0, o) - o, min(n_rows + o, n_cols) - o))
                       for k, o in enumerate(offsets.tolist())]
        self._diag_start = np.arange(self._nd) * width  # each diagonal's first position
        self.add = layout.adder(self._data)
        self.version = 0
        self._log = []  # (version, rows) of the refills since the last fill, newest last

    @property
    def stored(self):
        """The values by diagonal, (diagonals, columns + 1): read-only for others."""
        return self._data

    @property
    def n_cols(self):
        """The block's columns (the spare one not counted)."""
        return self._n_cols

    @property
    def flat(self):
        """``stored`` as one flat view."""
        return self._flat

    @property
    def pos(self):
        """Each slot's flat position among the values (``take``)."""
        return self._pos

    @property
    def values_flat(self):
        """The values ``take`` writes, as one flat view (for a compiled take)."""
        return self._values.reshape(-1)

    def take(self, data):
        """Take the block's off-diagonal values from the Jacobian data array."""
        self._values.reshape(-1)[self._pos] = data[self.slots]

    def fill(self, neg_inv_d):
        """Scale the values by -1/d of their rows into the matrix (the positions the product
        reads; a diagonal's row is its column less its offset: a shifted slice)."""
        data, values = self._data, self._values
        for k, cols, rows in self._spans:
            np.multiply(values[k, cols], neg_inv_d[rows], out=data[k, cols])
        self.version += 1
        self._log = []

    def fill_compiled(self, kernels, inv_d):
        """``fill(-inv_d)`` by ``stamp_jit.fill_diagonals`` (``kernels``): the same products."""
        kernels.fill_diagonals(self._values, self._data, self.offsets, self._n_rows,
                               self._n_cols, inv_d)
        self.filled()

    @property
    def fill_args(self):
        """(offsets, rows, columns, stored values) as ``stamp_jit.fill_diagonals`` reads them
        after the values."""
        return self.offsets, self._n_rows, self._n_cols, self._data

    def filled(self):
        """Count a fill of every row (``fill_compiled``, or a compiled setup's)."""
        self.version += 1
        self._log = []

    def refill(self, rows, neg_inv_d):
        """``fill`` for the local ``rows`` only (``neg_inv_d``: their -1/d)."""
        col = np.asarray(rows, np.int64)[:, None] + self.offsets[None, :]
        col[(col < 0) | (col >= self._n_cols)] = self._n_cols  # the spare column
        p = (col + self._diag_start).reshape(-1)  # each row's positions, diagonal by diagonal
        self._flat[p] = self._values.reshape(-1)[p] * np.repeat(neg_inv_d, self._nd)
        self.refilled_rows(rows)

    def refilled_rows(self, rows):
        """Count a refill of the local ``rows`` (``refill``, or a compiled one)."""
        self.version += 1
        self._log = self._log[1 - self.LOG:] + [(self.version, rows)]

    def refilled(self, version):
        """The local rows whose positions (and the spare column's) changed since
        ``version``, or None when a fill came between or the refills are no longer kept."""
        log = self._log
        if not log or log[0][0] > version + 1:
            return None
        return np.concatenate([rows for v, rows in log if v > version])


class StartingPoints:
    """Starting iterates for the sweeps of a run that closely repeats an earlier one.

    Runs of one family (``begin(key)``; the next wave from the same target) take the same
    sequence of solves; the k-th solve of a run starts from the k-th solution of the last
    run of its family, kept in float32 (one family at a time; about 1.8 solves a time point,
    13 kB each on the 80 x 80 array: 70 MB for a 3 us wave). A start is only where the
    sweeps begin: the accuracy bound is the same from any start, so a misaligned sequence
    costs sweeps, never accuracy. At most ``BUDGET`` bytes are kept; later solves of a
    longer run start from zero.
    """

    BUDGET = 256 * 2 ** 20

    def __init__(self):
        self._bytes = 0
        self._family = None
        self._kept = None   # solutions of the last run of ``_family``
        self._rec = None    # solutions of the current run, when it belongs to a family
        self._use = None
        self._k = 0

    def begin(self, key):
        """A run starts: of family ``key``, or of none (None: no starts, nothing kept)."""
        self._k = 0
        self._bytes = 0
        self._rec = [] if key is not None else None
        self._use = self._kept if key is not None and key == self._family else None
        if key is not None:
            self._family = key

    def end(self):
        if self._rec is not None:
            self._kept = self._rec
        self._rec = self._use = None

    def idle(self):
        """True when the run neither uses nor keeps starting points."""
        return self._rec is None and self._use is None

    def take(self):
        """The starting point of the next solve, or None (each is dropped once taken, so
        the kept and the current run together hold about one run's worth)."""
        use, k = self._use, self._k
        self._k = k + 1
        if use is None or k >= len(use):
            return None
        start, use[k] = use[k], None
        return start

    def keep(self, y):
        if self._rec is not None and self._bytes + 4 * y.size <= self.BUDGET:
            self._rec.append(y.astype(np.float32))
            self._bytes += 4 * y.size

    def skip(self):
        """A solve that needed no sweeps (its update provably 0, ``mna.latent``): it keeps
        its place in the sequence, so the next run's later solves still find their starts."""
        self.take()
        if self._rec is not None:
            self._rec.append(None)


class DominantJacobian:
    """Relaxation sweeps for strictly diagonally dominant Jacobians; see the module docstring."""

    def __init__(self, system, rho_max=RHO_MAX):
        """``rho_max``: the largest row ratio the sweeps take on (``setup`` refuses more)."""
        self.system = system
        self.rho_max = rho_max
        n = system.n
        rows = system.indices
        cols = np.repeat(np.arange(n), np.diff(system.indptr))
        off = rows != cols
        pinned = pinned_sources(system)
        self._pin = None if pinned is None else _Pinned(system, *pinned, rows, cols)
        if self._pin is not None:  # only J_RR is swept
            off = off & self._pin.keep[rows] & self._pin.keep[cols]
        self._off_slots = compact_index(np.flatnonzero(off), len(off))
        colour = two_colouring(n, rows[off], cols[off]) if off.any() else None
        if colour is None and self._pin is not None:  # Jacobi over R
            self.perm = np.flatnonzero(self._pin.keep)
            self.n_red = len(self.perm)
            local = np.full(n, -1, np.int64)
            local[self.perm] = np.arange(len(self.perm))
            self._blocks = [block(self._off_slots, local[rows[off]], local[cols[off]],
                                  (len(self.perm),) * 2)]
        elif colour is None:  # Jacobi: one block, every row
            self.perm = np.arange(n)
            self.n_red = n
            self._blocks = [block(self._off_slots, rows[off], cols[off], (n, n))]
        else:
            keep = np.ones(n, bool) if self._pin is None else self._pin.keep
            red, black = np.flatnonzero(~colour & keep), np.flatnonzero(colour & keep)
            self.perm = np.concatenate((red, black))
            pos = np.empty(n, np.int64)
            pos[red] = np.arange(len(red))
            pos[black] = np.arange(len(black))
            self.n_red = len(red)
            sel_r = off & ~colour[rows]
            sel_b = off & colour[rows]
            self._blocks = [
                block(compact_index(np.flatnonzero(sel_r), len(off)), pos[rows[sel_r]],
                      pos[cols[sel_r]], (len(red), len(black))),
                block(compact_index(np.flatnonzero(sel_b), len(off)), pos[rows[sel_b]],
                      pos[cols[sel_b]], (len(black), len(red)))]
        self.red_black = colour is not None
        self._offsum = None
        self._offsum_perm = None  # _offsum in solve order, for full setups
        self._key = None
        self.inv_d = None
        self.gamma = 1.0
        self.sweeps = 0
        self._diag_stats = None  # (diagonal, |diagonal|, Varah margin, max |diagonal|)
        self._within_scratch = None  # scratch arrays of ``within``
        self._d = None  # the diagonal the blocks are filled for
        self._off_values = None  # the linear part's off-diagonal entries the blocks hold
        self._off_source = None  # or G's array they were taken from (``setup``)
        self._ratio = None
        self._pos = np.empty(n, np.int64)  # unknown -> position in solve order
        self._pos[self.perm] = np.arange(len(self.perm))
        self._watch = self._off_slots if self._pin is None else \
            np.concatenate((self._off_slots, self._pin.slots))
        self._d_p = None  # the pinned nodes' diagonal the solve uses
        self._red, self._black = self.perm[:self.n_red], self.perm[self.n_red:]
        self.starts = StartingPoints()
        # compiled red-black sweeps (``mna.jit``, asked at each solve until it gives them)
        # when both blocks are stored by diagonals; else the NumPy sweeps (the reference)
        self._jit_ok = self.red_black and all(isinstance(b, _DiagonalBlock)
                                              for b in self._blocks)
        self._jit = None
        self._off_slots32 = None  # ``_stamp_kernel``'s index arrays: the slots ...
        self._off_rows32 = None   # ... and their rows (kept: a MOS load takes them each time)
        self._off_dest = None  # ``stamp_jit.take_offdiag_once``'s positions in the blocks
        self._swept = 0  # unknown_sweeps reported to jit.kernels
        self.rho = 1.0  # largest row ratio r_i / |d_i| of the set-up Jacobian
        self._rho_rb = (1.0, 1.0)  # the red and black rows' largest (``_set_rho``)
        # the front (``mna.front``): the coupling graph in solve order, when sweeps can be
        # restricted to rows (red-black blocks stored by diagonals)
        self._reach = None
        if self._jit_ok and front.enabled(n):
            m = len(self.perm)  # the swept unknowns (pinned ones left out)
            # with pinned program lines (MOS gates) the first iteration of a point has
            # sources nearly everywhere (early in a run the junctions' GMIN currents move
            # every resting cell), so a set too large is tried at almost every point: it
            # then leaves the set the later iterations use
            self._reach = front.Reach(m, self._pos[rows[off]], self._pos[cols[off]],
                                      keep=self._pin is not None)
        self._rows = None  # the active set's rows (``_front_rows``)
        self._atol_swept = None  # (tolerances, their smallest atol over the swept unknowns)
        self._stateful_front = front.forced()  # ``swept_budget`` gives a budget
        self._units = None  # (the active set, its unknowns) (``_set_unknowns``)
        self.unknown_sweeps = 0  # sum over sweeps of the unknowns swept
        self.front_solves = 0    # solves restricted to the front

    @property
    def _off_rows(self):
        """The rows of ``_off_slots`` (formed when read: one array fewer kept)."""
        return self.system.indices[self._off_slots]

    # what the latent rows (``mna.latent``) read of the solver's state
    @property
    def reach(self):
        """The front's coupling graph and active set (``front.Reach``), or None."""
        return self._reach

    @property
    def pinned(self):
        """True when unknowns are pinned (their rows left out of the sweeps)."""
        return self._pin is not None

    @property
    def offsum(self):
        """Per unknown, the sum of |off-diagonal entries| of its row, as last set up."""
        return self._offsum

    @property
    def position(self):
        """Each unknown's position in the sweeps' (red-black) order."""
        return self._pos

    def forget(self):
        """Drop the kept diagonal and key: the next ``setup`` fills every row anew."""
        self._key = None
        self._d = None

    def setup(self, jl_data, d, jnl, lin_key, nl_offdiag):
        """Take up the Jacobian jl_data + jnl (linear data on the pattern, ``NlJacobian``)
        whose diagonal is ``d``; return ``d``, or None when it is not dominant enough
        (rho > ``rho_max``).

        ``nl_offdiag``: the nonlinear part has off-diagonal entries; otherwise the off-diagonal
        entries, their row sums and their blocks' values are those of the linear part, kept
        for ``lin_key`` (and across a new step size when they are the same numbers: capacitors
        to ground only change the diagonal), and when few diagonal entries changed since the
        last setup only their rows are redone (the same arithmetic, entry by entry).
        """
        new_step = False
        if nl_offdiag:
            self._key = None
            k = self._stamp_kernel()
            if k is not None:
                return self._setup_compiled(k, jl_data, jnl.data, d)
            self._take_offdiag(jl_data + jnl.data)
        elif self._key != lin_key:
            self._key = lin_key
            new_step = True
            if jl_data is getattr(self.system, "g_data", None):
                # G's own array (C on the diagonal): replaced at a change, never changed in
                # place, so the values taken last are its values while it is the same array
                if jl_data is not self._off_source:
                    self._take_offdiag(jl_data)
                    self._off_source = jl_data
            else:
                off = jl_data[self._watch]
                if self._off_values is None or not np.array_equal(off, self._off_values):
                    self._take_offdiag(jl_data)
                    self._off_values = off
        if self._pin is not None:
            self._d_p = d[self._pin.nodes]
        if self._d is not None and not new_step:  # a new step size changes every C's row
            changed = np.flatnonzero(d != self._d)
            if self._pin is not None:
                changed = changed[self._pin.keep[changed]]
            if changed.size * 8 <= d.size:
                return self._update(d, changed)
        self._d = None
        k = self._stamp_kernel()
        if k is not None:  # the same ratios, 1/d and blocks by compiled passes
            m = len(self.perm)
            ratio, inv = np.empty(m), np.empty(m)
            ok, rho_r, rho_b = k.diagonal_ratios(d, self.perm, self._offsum_perm, self.n_red,
                                                 ratio, inv)
            if not self._keep_ratios(ok, rho_r, rho_b, ratio, inv):
                return None
            self._blocks[0].fill_compiled(k, inv[:self.n_red])
            self._blocks[1].fill_compiled(k, inv[self.n_red:])
            self._d = d
            return d
        dp = d[self.perm]  # solve order
        ad = np.abs(dp)
        if not (ad > self._offsum_perm).all():
            return None
        self._ratio = self._offsum_perm / ad
        if not self._set_gamma():
            return None
        self.inv_d = 1.0 / dp
        neg = -self.inv_d
        if self.red_black:
            self._blocks[0].fill(neg[:self.n_red])
            self._blocks[1].fill(neg[self.n_red:])
        else:
            self._blocks[0].fill(neg)
        self._d = d
        return d

    def _setup_compiled(self, k, data, nl, d):
        """``setup`` of the Jacobian ``data + nl`` (nonlinear off-diagonal entries) with
        diagonal ``d`` by one compiled call (``stamp_jit.setup_offdiag``): the row sums, the
        blocks' values, ratios, 1/d and filled blocks of ``_take_offdiag`` and the full
        path, the same numbers."""
        self._diag_stats = None
        self._off_values = self._off_source = None
        self._d = None
        m = len(self.perm)
        self._offsum = np.zeros(self.system.n)
        self._offsum_perm = np.empty(m)
        ratio, inv = np.empty(m), np.empty(m)
        b0, b1 = self._blocks
        ok, rho_r, rho_b = k.setup_offdiag(
            data, nl, self._off_slots32, self._off_rows32, self._offsum, self._offsum_perm,
            b0.slots, b0.pos, b0.values_flat, b1.slots, b1.pos, b1.values_flat, d, self.perm,
            self.n_red, ratio, inv, self.rho_max, *b0.fill_args, *b1.fill_args,
            self._off_dest)
        if self._pin is not None:
            self._pin.take(data, nl)
            self._d_p = d[self._pin.nodes]
        if not self._keep_ratios(ok, rho_r, rho_b, ratio, inv):
            return None
        b0.filled()
        b1.filled()
        self._d = d
        return d

    def _keep_ratios(self, ok, rho_r, rho_b, ratio, inv):
        """Take up a compiled full setup's row ratios and 1/d (``stamp_jit.diagonal_ratios``'
        ``ok``, ``rho_r``, ``rho_b``); False when a row is not dominant enough."""
        if not ok:
            return False
        self._ratio = ratio
        if not self._set_rho(rho_r, rho_b):
            return False
        self.inv_d = inv
        return True

    def _set_gamma(self):
        """gamma from the row ratios r_i/|d_i| (solve order); False when rho > ``rho_max``."""
        ratio = self._ratio
        if self.red_black:
            return self._set_rho(float(ratio[:self.n_red].max(initial=0.0)),
                                 float(ratio[self.n_red:].max(initial=0.0)))
        return self._set_rho(float(ratio.max(initial=0.0)))

    def _set_rho(self, rho_r, rho_b=None):
        """gamma and rho from the colours' largest row ratios (one for Jacobi)."""
        self._rho_rb = (rho_r, rho_b)
        if rho_b is None:
            self.gamma = self.rho = rho_r
        else:
            self.gamma = rho_r * rho_b
            self.rho = max(rho_r, rho_b)
        return self.rho <= self.rho_max

    def update_rows(self, d, changed):
        """Take up a diagonal ``d`` that changed at the unknowns ``changed`` only, in work
        proportional to them: gamma and rho become upper bounds (a row whose ratio fell
        keeps the old maxima), which every bound that uses them allows. False when a row
        is no longer dominant enough (nothing usable is then set up)."""
        self._d = None  # the next ``setup`` fills every row anew
        self._diag_stats = None
        return not changed.size or self._take_rows(d, changed, exact=False)

    def _update(self, d, changed):
        """``setup`` for a diagonal that differs from the last one at ``changed`` only."""
        self._d = None
        if not self._take_rows(d, changed, exact=True):
            return None
        self._d = d
        return d

    def _take_rows(self, d, changed, exact):
        """Ratios, 1/d and the blocks' rows for the diagonal ``d`` at ``changed``; gamma and
        rho over every row (``exact``) or as upper bounds from these rows' ratios. False when
        a row is not dominant enough (the rows are then not all taken up)."""
        if self._jit is not None:  # (red-black blocks by diagonals)
            return self._take_rows_compiled(d, changed, exact)
        dc, off = d[changed], self._offsum[changed]
        ad = np.abs(dc)
        if not (ad > off).all():
            return False
        p = self._pos[changed]
        ratio = off / ad
        self._ratio[p] = ratio
        red = p < self.n_red
        if exact:
            ok = self._set_gamma()
        elif self.red_black:
            rho_r, rho_b = self._rho_rb
            ok = self._set_rho(max(rho_r, float(ratio[red].max(initial=0.0))),
                               max(rho_b, float(ratio[~red].max(initial=0.0))))
        else:
            ok = self._set_rho(max(self._rho_rb[0], float(ratio.max())))
        if not ok:
            return False
        inv = 1.0 / dc
        self.inv_d[p] = inv
        if self.red_black:
            self._blocks[0].refill(p[red], -inv[red])
            self._blocks[1].refill(p[~red] - self.n_red, -inv[~red])
        else:
            self._blocks[0].refill(p, -inv)
        return True

    def _take_rows_compiled(self, d, changed, exact=True):
        """``_take_rows`` by the compiled kernels (red-black blocks stored by diagonals): the
        same ratios, maxima (or their bounds), 1/d and block values."""
        k = self._jit
        if exact:
            ok, rho_r, rho_b = k.row_ratios(d, changed, self._offsum, self._pos, self.n_red,
                                            self._ratio)
        else:
            ok, rho_r, rho_b = k.row_ratios_bound(d, changed, self._offsum, self._pos,
                                                  self.n_red, self._ratio, *self._rho_rb)
        if not ok or not self._set_rho(rho_r, rho_b):
            return False
        br, bb = self._blocks
        red, black = np.empty(len(changed), np.int64), np.empty(len(changed), np.int64)
        n_r, n_b = k.refill_rows(d, changed, self._pos, self.n_red, self.inv_d, br.offsets,
                                 br.n_cols, br.values_flat, br.flat, bb.offsets, bb.n_cols,
                                 bb.values_flat, bb.flat, red, black)
        br.refilled_rows(red[:n_r])
        bb.refilled_rows(black[:n_b])
        return True

    def _take_offdiag(self, data):
        """Take the off-diagonal entries of the Jacobian ``data``: their row sums and the
        blocks' values."""
        self._diag_stats = None
        self._off_values = self._off_source = None
        self._d = None  # the blocks must be filled anew
        k = self._stamp_kernel()
        if k is not None:  # the same sums and values in one compiled pass
            self._offsum = np.zeros(self.system.n)
            b0, b1 = self._blocks
            k.take_offdiag(data, _NONE, self._off_slots32, self._off_rows32, self._offsum,
                           b0.slots, b0.pos, b0.values_flat, b1.slots, b1.pos, b1.values_flat)
            self._offsum_perm = self._offsum[self.perm]
            if self._pin is not None:
                self._pin.take(data)
            return
        self._offsum = np.bincount(self._off_rows, np.abs(data[self._off_slots]),
                                   minlength=self.system.n)
        self._offsum_perm = self._offsum[self.perm]
        for b in self._blocks:
            b.take(data)
        if self._pin is not None:
            self._pin.take(data)

    def _stamp_kernel(self):
        """``nl_stamps.compiled``'s kernels when both blocks are stored by diagonals and the
        data are contiguous doubles, else None (the NumPy code)."""
        if not self._jit_ok:
            return None
        k = nl_stamps.compiled(self.system)
        if k is not None and self._off_slots32 is None:  # int32 already unless nnz >= 2^31
            self._off_slots32 = self._off_slots.astype(np.int32, copy=False)
            self._off_rows32 = self._off_rows.astype(np.int32, copy=False)
            self._off_dest = _destinations(self._off_slots, self._blocks)
        return k

    def _sweep_count(self, d1, tol):
        """Sweeps after which the a-priori bound gamma^k / (1 - gamma) d1 is within tol."""
        g = self.gamma
        if d1 <= tol or g == 0.0:
            return 1
        return max(1, math.ceil(math.log(tol * (1.0 - g) / d1) / math.log(g)))

    def solve(self, rhs, scale, budget=0.0):
        """J^-1 rhs to EPS * max(scale, |J^-1 rhs|), or None when rounding stops the bound.

        The sweeps start from ``starts.take()`` when it has a starting point (a run that
        repeats an earlier one), else from zero; any start meets the same bound. With a
        ``budget`` > 0 the sweeps may skip rows whose update provably stays below it: the
        result is then within ``budget`` / 2 more (``mna.front``).
        """
        pin = self._pin
        if pin is not None:
            full, (y_p, rhs) = rhs, pin.rhs(rhs)
        out = np.empty(self.system.n)
        k = self._jit
        if k is not None:
            it = self._solve_compiled(k, rhs, scale, budget, out)
        else:
            c = np.take(rhs, self.perm)
            c *= self.inv_d
            start = self.starts.take()
            rows = None
            if self._reach is not None and budget > 0.0 and finite(c):
                rows = self._front_rows(np.abs(c), budget)  # else full sweeps
            it = self._solve_on(c, scale, rows, start, out)
        if it is None:
            return None
        self.starts.keep(it)
        if pin is not None:
            pin.finish(full, y_p, self._d_p, out)
        return out

    def _solve_on(self, c, scale, rows, start, out):
        """``solve``'s sweeps for the scaled right-hand side ``c``: on the front's ``rows``
        (``_front_rows``) or, None, every row; the solution into ``out``. Returns the black
        iterate the next run starts from, or None."""
        if rows is not None:
            it = self._red_black_front(c, scale, rows, out, start)
            if it is not None:  # the next run's start: every black unknown (0 off the set)
                it = out[self._black]
        elif self.red_black:
            it = self._red_black(c, scale, start, out)
        else:
            it = self._jacobi(c, scale, start)
            if it is not None:
                out[self.perm] = it
        return it

    def _solve_compiled(self, k, rhs, scale, budget, out):
        """``solve``'s part after the pinned rows by one compiled call (``rb_solve_rhs``):
        the scaled right-hand side, the front's first test (``front.Reach.active``'s count)
        and the whole red-black solve. The front's set, where that count allows one, and a
        solve the kernel leaves to the NumPy sweeps run as ``_solve_on`` runs them."""
        m, nr = len(self.perm), self.n_red
        c, ac = np.empty(m), np.empty(m)
        start = self.starts.take()
        test = self._front_test(budget)
        tau, log_q, limit = (0.0, 0.0, 0.0) if test is None else test
        br, bb = self._blocks
        y_old = np.zeros(m - nr) if start is None else start.astype(float)
        y, red = np.empty(m - nr), np.empty(nr)
        sweeps = (br.offsets, br._data, bb.offsets, bb._data, y_old, y, red, scale, self.gamma,
                  EPS, MAX_SWEEPS, self._red, self._black, out)  # ``rb_solve``'s arguments
        done, where = k.rb_solve_rhs(rhs, self.perm, self.inv_d, c, ac, test is not None, tau,
                                     limit, nr, *sweeps)
        if where == -3:  # few enough sources for a set: the front's own test decides
            act = self._reach.counted(ac, tau, log_q, limit)
            if act is not None:
                return self._solve_on(c, scale, self._gathered(act), start, out)
            done, where = k.rb_solve(c[:nr], c[nr:], *sweeps)  # nothing swept yet
        if where == -2:  # a logarithm Python refuses: the NumPy code raises
            return self._solve_on(c, scale, None, start, out)
        self.sweeps += done
        self.unknown_sweeps += done * m
        return None if where == -1 else (y_old, y)[where]

    def _front_test(self, budget):
        """(tau, log_q, the largest set) of ``_front_rows``' test for ``budget``, or None
        when no set can be proved (no front kept, no budget, tau 0)."""
        if self._reach is None or not budget > 0.0:
            return None
        tau, log_q = front.threshold(self.rho, budget)
        if not tau > 0.0:
            return None
        share = front.MAX_SHARE if self.starts.idle() else front.WARM_SHARE
        return tau, log_q, share * len(self.perm)

    def swept_budget(self, tol, abs_x):
        """``front.BUDGET`` (reltol min |x_R| + min atol_R) over the swept unknowns R (every
        unknown but the pinned nodes and their branches): at most that fraction of each of
        their Newton tolerances (``newton.Tolerances``, ``abs_x``: |x|). Pinned nodes and
        branch currents do not read the swept update (their rows hold no entry of R), so an
        update within this budget on R is within it everywhere. 0 when no front is kept,
        and unless the front was switched on at any size (``front.forced``): Newton asks
        this budget for stateful devices only."""
        if self._reach is None or not self._stateful_front or not len(self.perm):
            return 0.0
        if self._atol_swept is None or self._atol_swept[0] is not tol:
            self._atol_swept = (tol, float(tol.atol.take(self.perm).min(initial=np.inf)))
        lo = float(abs_x.take(self.perm).min(initial=np.inf))
        return front.BUDGET * (tol.reltol * lo + self._atol_swept[1])

    def _front_rows(self, ac, budget):
        """(red rows, black rows, their ``GatheredRows``) of the active set for |c| = ``ac``,
        or None (``mna.front``); kept with the set. A warm-started run's full sweeps start
        near their solution, so its sets must be smaller to pay (``front.WARM_SHARE``)."""
        share = front.MAX_SHARE if self.starts.idle() else front.WARM_SHARE
        act = self._reach.active(ac, self.rho, budget, share * len(ac))
        if act is None:
            return None
        return self._gathered(act)

    def _gathered(self, act):
        """(red rows, black rows, their ``GatheredRows``) of the active set ``act``, kept
        with the set."""
        if self._rows is None or self._rows[0] is not act:
            split = np.searchsorted(act, self.n_red)
            r_rows, b_rows = act[:split], act[split:] - self.n_red
            self._rows = (act, r_rows, b_rows,
                          front.GatheredRows(self._blocks[0], r_rows, b_rows),
                          front.GatheredRows(self._blocks[1], b_rows, r_rows))
        return self._rows[1:]

    def _red_black_front(self, c, scale, rows, out, start=None):
        """``_red_black`` over the local red and black ``rows`` only, y = 0 elsewhere: the
        iterates hold the active rows' values and one zero (``front.GatheredRows``); from
        ``start`` (every black unknown, as ``starts`` keeps them) on those rows when given."""
        nr = self.n_red
        r_rows, b_rows = rows[0], rows[1]
        got = self._front_sweeps(c[:nr][r_rows], c[nr:][b_rows], scale, rows, start)
        if got is None:
            return None
        red, black = got
        out.fill(0.0)
        out[self._red[r_rows]] = red
        out[self._black[b_rows]] = black
        return black

    def _front_sweeps(self, c_r, c_b, scale, rows, start=None):
        """(red, black) solution on the gathered ``rows`` (``_front_rows``) for the scaled
        right-hand sides ``c_r``, ``c_b`` of those rows, y = 0 elsewhere; or None. The sweeps
        begin at ``start`` (all black unknowns; None: zero) on those rows: any start meets
        the same bound."""
        r_rows, b_rows, to_red, to_black = rows
        to_red.take()
        to_black.take()
        m_r, m_b = len(r_rows), len(b_rows)
        red = np.zeros(m_r + 1)
        k = self._kernels()
        if k is not None:  # the whole solve in one compiled call
            pair = (self._first(start, b_rows), np.zeros(m_b + 1))
            done, where = k.front_solve(c_r, c_b, to_red.cols, to_red.vals, to_black.cols,
                                        to_black.vals, *pair, red, scale, self.gamma, EPS,
                                        MAX_SWEEPS)
            if where != -2:  # else a logarithm Python refuses: the NumPy code raises
                self.sweeps += done
                self.unknown_sweeps += done * (m_r + m_b)
                if where == -1:
                    return None
                self.front_solves += 1
                return red[:m_r], pair[where][:m_b]

        def step(b_from, b_to):
            to_red.apply(c_r, b_from, red[:m_r])
            to_black.apply(c_b, red, b_to[:m_b])
        first = self._first(start, b_rows)
        black = self._iterate(first, np.zeros(m_b + 1), scale, stepper(step), m_r + m_b)
        if black is None:
            return None
        to_red.apply(c_r, black, red[:m_r])
        self.front_solves += 1
        return red[:m_r], black[:m_b]

    @staticmethod
    def _first(start, b_rows):
        """The first black iterate on the gathered ``b_rows``: ``start`` there (None: zero),
        then the padding zero."""
        first = np.zeros(len(b_rows) + 1)
        if start is not None:
            first[:-1] = start[b_rows]
        return first

    def front_set(self, cand, ac, tau, log_q):
        """Sorted solve-order positions of the active set whose sources are the unknowns
        ``cand`` (system order) with |c| = ``ac`` > tau, every other unknown having |c| <= tau
        (``front.Reach.active_from``); None when it would be too large or no front is kept."""
        if self._reach is None:
            return None
        src = ac > tau
        return self._reach.active_from(self._pos[cand[src]], ac[src], tau, log_q,
                                       front.MAX_SHARE * len(self.perm))

    def solve_rows(self, rhs, act, scale):
        """(unknowns, y): J^-1 rhs on the active set ``act`` (``front_set``) as ``solve`` with a
        budget gives it, reading ``rhs`` on those unknowns only (from the run's starting
        point there, when ``starts`` has one); None when rounding stops the bound."""
        rows = self._gathered(act)
        r_rows, b_rows = rows[0], rows[1]
        nr = self.n_red
        k = self._kernels()
        if k is not None:  # the same products, gathered in one compiled pass
            units = self._set_unknowns(act)
            c = np.empty(len(act))
            k.scaled_rows(rhs, units, act, self.inv_d, c)
            c_r, c_b = c[:len(r_rows)], c[len(r_rows):]
        else:
            red_u, black_u = self._red[r_rows], self._black[b_rows]
            c_r = rhs[red_u] * self.inv_d[r_rows]
            c_b = rhs[black_u] * self.inv_d[nr + b_rows]
        got = self._front_sweeps(c_r, c_b, scale, rows, self.starts.take())
        if got is None:
            return None
        if not self.starts.idle():
            black = np.zeros(len(self.perm) - nr)
            black[b_rows] = got[1]
            self.starts.keep(black)
        if k is not None:
            return units, np.concatenate(got)
        return np.concatenate((red_u, black_u)), np.concatenate(got)

    def _set_unknowns(self, act):
        """The unknowns (system order) of the active set ``act``, red then black as
        ``solve_rows`` returns them: kept with the set."""
        kept = self._units
        if kept is None or kept[0] is not act:
            kept = self._units = (act, self.perm[act])
        return kept[1]

    def _kernels(self):
        """The compiled sweeps (``mna.jit``, asked with the sweeps' work until it gives
        them) when both blocks are stored by diagonals, else None."""
        k = self._jit
        if k is None and self._jit_ok:
            k = self._jit = jit.kernels(len(self.perm), work=self.unknown_sweeps - self._swept)
            self._swept = self.unknown_sweeps
        return k

    def _jacobi(self, c, scale, start):
        add = self._blocks[0].add
        y_old = c.copy() if start is None else start.astype(float)

        def step(y_from, y_to):
            np.copyto(y_to, c)
            add(y_from, y_to)
        return self._iterate(y_old, np.empty_like(c), scale, stepper(step))

    def _red_black(self, c, scale, start, out):
        """The black part (the iterate of the sweeps), or None; the solution goes into
        ``out`` (system order)."""
        nr = self.n_red
        c_r, c_b = c[:nr], c[nr:]
        add_r, add_b = self._blocks[0].add, self._blocks[1].add
        red = np.empty(nr)
        k = self._kernels()
        if k is not None:  # the whole solve in one compiled call
            br, bb = self._blocks
            y_old = np.zeros(len(c) - nr) if start is None else start.astype(float)
            y = np.empty_like(y_old)
            done, where = k.rb_solve(c_r, c_b, br.offsets, br._data, bb.offsets, bb._data,
                                     y_old, y, red, scale, self.gamma, EPS, MAX_SWEEPS,
                                     self._red, self._black, out)
            if where != -2:  # else a logarithm Python refuses: the NumPy code raises
                self.sweeps += done
                self.unknown_sweeps += done * len(self.perm)
                return None if where == -1 else (y_old, y)[where]

        def step(b_from, b_to):
            np.copyto(red, c_r)
            add_r(b_from, red)
            np.copyto(b_to, c_b)
            add_b(red, b_to)
        y_old = np.zeros(len(c) - nr) if start is None else start.astype(float)
        black = self._iterate(y_old, np.empty_like(y_old), scale, stepper(step))
        if black is None:
            return None
        np.copyto(red, c_r)
        add_r(black, red)
        out[self._red] = red
        out[self._black] = black
        return black

    def _iterate(self, y_old, y, scale, run, width=None):
        """Sweeps from the first (y_old -> y) until the a-posteriori bound
        gamma / (1 - gamma) |y_k - y_k-1| meets the tolerance (``run``: see ``stepper``).

        Where to check it is predicted from the contraction the second sweep shows (at most
        gamma; on the cell array about half of it), never later than the a-priori count;
        past a failed check, every sweep is checked.
        """
        before = self.sweeps
        try:
            return self._sweep(y_old, y, scale, run)
        finally:
            swept = len(self.perm) if width is None else width
            self.unknown_sweeps += (self.sweeps - before) * swept

    def _sweep(self, y_old, y, scale, run):
        """``_iterate``'s sweeps (counted in ``sweeps``)."""
        y_old, y, d = run(1, y_old, y)
        self.sweeps += 1
        if not math.isfinite(d):
            return y
        tol = EPS * max(scale, float(np.abs(y).max(initial=0.0)))
        if d == 0.0:
            return y
        g = self.gamma
        d_first = d
        apriori = self._sweep_count(d, tol)
        target = min(apriori, 2)
        k = 1
        while True:
            if k < target:
                y_old, y, d = run(target - k, y, y_old)
                self.sweeps += target - k
                k = target
            bound = g / (1.0 - g) * d
            if bound <= tol:
                return y
            if k >= MAX_SWEEPS:
                return None
            target = k + 1
            if k == 2 and d > 0.0:
                rate = min(g, d / d_first)
                more = math.ceil(math.log(tol / bound) / math.log(rate)) if rate > 0.0 else 1
                target = max(k + 1, min(apriori, k + more))

    def within(self, F, diag, tolvec):
        """True when |J^-1 F| <= tolvec provably (a ``newton.TolVec``), J having this diagonal.

        Varah: |J^-1 F|_inf <= |F|_inf / min_i(|d_i| - r_i) =: B; when B is above the smallest
        tolerance, per unknown |y_i| <= (|F_i| + r_i B) / |d_i|. False when J is not dominant,
        and at once when max|F| / max|d| already exceeds the largest tolerance (every bound
        is at least |F_i| / |d_i|). The diagonal's statistics are kept for the next call.
        """
        if self._pin is not None:  # the bound would not cover the branch currents
            return False
        st = self._diag_stats
        k = self._jit
        if st is None or st[0] is not diag:
            if k is not None and len(diag):  # |d|, the margin and max |d| in one pass
                ad = np.empty(len(diag))
                margin, ad_max = k.diagonal_margin(diag, self._offsum, ad)
            else:
                ad = np.abs(diag)
                margin, ad_max = float((ad - self._offsum).min()), float(ad.max())
            st = self._diag_stats = (diag, ad, margin, ad_max)
        _, ad, margin, ad_max = st
        if not margin > 0.0:
            return False
        if k is not None and len(F):  # the same test in two compiled passes
            reltol, atol, abs_x, scale = tolvec.parts
            return k.within_bound(F, self._offsum, ad, margin, ad_max, tolvec.floor,
                                  tolvec.ceiling, reltol, abs_x, atol, scale)
        sc = self._within_scratch
        if sc is None or len(sc[0]) != len(F):  # |F|, the per-unknown bounds, their test
            sc = self._within_scratch = (np.empty(len(F)), np.empty(len(F)),
                                         np.empty(len(F), bool))
        aF, bound, ok = sc
        np.abs(F, out=aF)
        fmax = float(aF.max()) if len(F) else 0.0
        if fmax / margin <= tolvec.floor:
            return True
        if fmax / ad_max > tolvec.ceiling:
            return False
        np.multiply(self._offsum, fmax / margin, out=bound)
        bound += aF
        bound /= ad
        return bool(np.less_equal(bound, tolvec.full, out=ok).all())
