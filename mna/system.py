"""Compile a flat circuit into arrays: unknowns, device groups, one sparse pattern.

The matrix pattern (CSC) is built once from every group's stamps; each stamp knows its slot
in the data array, so assembly is a vectorised scatter (``np.bincount``), never a new sparse
matrix. The Jacobian is ``G + ag0*C + dI_nl/dx`` with G the linear static part (resistors,
VCCS, voltage-source incidence), C the capacitance matrix and I_nl the B-source and MOSFET
currents (a MOSFET is three current rows, ``devices.mosfet``).
"""

import copy
import itertools

import numpy as np

from cnnpath.devices.bsource import block_group, group_bsources
from cnnpath.devices.linear import CapacitorGroup, ResistorGroup, VccsGroup
from cnnpath.devices.mosfet import group_mosfets
from cnnpath.devices.sources import SourceGroup
from cnnpath.netlist.blocks import NameIndex, Names
from cnnpath.netlist.errors import NetlistError
from cnnpath.netlist.model import GROUND

from . import jit, nl_stamps, scipy_ext
from .kernels import (Csr, DiagonalLayout, DiagonalMatrix, adder, compact_index,
                      compact_signs, finite, index_dtype, unique)
from .nl_stamps import GroupStamps
from .nl_sums import JacobianSums, ResidualRows


def _waves(offset, rows):
    """{index: wave} of the sources ``rows`` that have one, numbered after ``offset`` others."""
    return {offset + k: e.wave for k, e in enumerate(rows) if e.wave is not None}


def _block_column(block, field):
    """A block's node indices (``a``, ``b``) or ``values``."""
    return block.values if field == "value" else getattr(block, field)


def _element_column(rows, field, ix):
    """The elements' first (``a``) or second (``b``) node indices, or values."""
    if field == "value":
        return [float(e.value) for e in rows]
    k = 0 if field == "a" else 1
    return np.array([ix(e.nodes[k]) for e in rows], dtype=np.int64)


def _unique_inverse(keys):
    """``np.unique(keys, return_inverse=True)`` by a stable sort: the stamps come in sorted
    runs (a group's, row by row), which the sort merges (2x faster on a 600x600 array).
    The inverse is int32 while it fits (it is kept: every stamp's slot)."""
    order = np.argsort(keys, kind="stable")
    ranked = keys[order]
    new = np.empty(len(ranked), bool)
    new[:1] = True
    np.not_equal(ranked[1:], ranked[:-1], out=new[1:])
    rank = np.cumsum(new, dtype=index_dtype(len(ranked)))  # in the inverse's dtype: no
    rank -= 1                                             # int64 temporaries
    inv = np.empty_like(rank)
    inv[order] = rank
    return ranked[new], inv


def _distinct(idx, size):
    """True when no value of ``idx`` (integers in [0, size)) occurs twice."""
    return not len(idx) or int(np.bincount(idx, minlength=size).max()) <= 1


class _Stamps:
    """Collects COO stamp coordinates; ``build`` fixes the CSC pattern and returns slots."""

    def __init__(self, n):
        self.n = n
        self.parts = []

    def add(self, rows, cols):
        self.parts.append((np.asarray(rows, np.int64), np.asarray(cols, np.int64)))
        return len(self.parts) - 1

    def build(self):
        n = self.n
        diag = np.arange(n, dtype=np.int64)
        keys = np.concatenate([diag] + [c for _, c in self.parts])
        keys *= n
        keys += np.concatenate([diag] + [r for r, _ in self.parts])
        sizes = [len(r) for r, _ in self.parts]
        self.parts = None  # the coordinates are in the keys now
        uniq, inv = _unique_inverse(keys)
        del keys
        self.indices = (uniq % n).astype(np.int32)
        col_of = uniq // n
        self.indptr = np.searchsorted(col_of, np.arange(n + 1)).astype(np.int32)
        self.nnz = len(uniq)
        slots, start = [], n
        self.diag_slots = inv[:n].copy()
        for size in sizes:
            slots.append(inv[start:start + size])
            start += size
        return slots  # views of one array: what is kept of them is copied, the rest freed


class System:
    """A flat circuit compiled to arrays. Unknowns: node voltages, then branch currents."""

    def __init__(self, circuit):
        els = circuit.elements
        if any(e.kind == "X" for e in els) or any(b.lines is not None for b in circuit.blocks):
            raise NetlistError("circuit must be flattened before compiling")
        blocks = circuit.blocks
        known = NameIndex(Names([circuit.block_nodes])) if blocks else {}
        extra, seen = [], set()
        for e in els:
            for nd in e.nodes:
                if nd != GROUND and nd not in seen and nd not in known:
                    seen.add(nd)
                    extra.append(nd)
        if blocks:  # without extra nodes the lookup table built above serves again
            nodes = known.names if not extra else Names([circuit.block_nodes, extra])
            self.node_index = known if not extra else NameIndex(nodes)
        else:
            nodes = extra
            self.node_index = {nd: i for i, nd in enumerate(nodes)}
        self.nodes = nodes
        idx = self.node_index.get

        def ix(nd):
            return -1 if nd == GROUND else idx(nd)

        def pick(kind):
            return [e for e in els if e.kind == kind]

        def part(kind, rows, field):
            """A group's column ``field`` over its blocks, then its elements ``rows``."""
            cols = [_block_column(b, field) for b in blocks if b.kind == kind]
            return cols + [_element_column(rows, field, ix)]

        def names(kind, rows):
            return Names([b.names for b in blocks if b.kind == kind] + [[e.name for e in rows]])

        def column(kind, rows, field, dtype):
            parts = part(kind, rows, field)
            full = [c for c in parts if len(c)]
            if field != "value" and len(full) == 1 and isinstance(full[0], np.ndarray):
                return np.asarray(full[0], dtype)  # one block's node indices: shared, not copied
            return np.concatenate([np.asarray(c, dtype) for c in parts])

        rs, cs, gs = pick("R"), pick("C"), pick("G")
        isrc, vsrc = pick("I"), pick("V")
        bs = pick("B")
        b_i = [e for e in bs if e.btype.upper() == "I"]
        b_v = [e for e in bs if e.btype.upper() == "V"]
        for e in rs:
            if e.value == 0:
                raise NetlistError(f"resistor {e.name} has zero resistance", line=e.line or None)
        for b in blocks:
            if b.kind == "R" and not np.all(b.values != 0):
                k = int(np.flatnonzero(b.values == 0)[0])
                raise NetlistError(f"resistor {b.names[k]} has zero resistance")
        node = index_dtype(len(nodes))  # the resistors' node indices: int32 while they fit
        self.res = ResistorGroup(names("R", rs), column("R", rs, "a", node),
                                 column("R", rs, "b", node), column("R", rs, "value", float))
        self.cap = CapacitorGroup(names("C", cs), column("C", cs, "a", np.int64),
                                  column("C", cs, "b", np.int64), column("C", cs, "value", float))
        self.vccs = VccsGroup([e.name for e in gs], *([ix(e.nodes[k]) for e in gs] for k in range(4)),
                              [float(e.value) for e in gs])
        self.isrc = SourceGroup(names("I", isrc), column("I", isrc, "a", np.int64),
                                column("I", isrc, "b", np.int64),
                                column("I", isrc, "value", float),
                                _waves(sum(len(b) for b in blocks if b.kind == "I"), isrc),
                                kind="I")
        self.vsrc = SourceGroup([e.name for e in vsrc], [ix(e.nodes[0]) for e in vsrc],
                                [ix(e.nodes[1]) for e in vsrc], [float(e.value) for e in vsrc],
                                [e.wave for e in vsrc], kind="V")
        nn = len(nodes)
        self.branch_names = [e.name for e in vsrc] + [e.name for e in b_v]
        self.n_nodes = nn
        self.n = n = nn + len(self.branch_names)
        self.vbr = np.arange(nn, nn + len(vsrc), dtype=np.int64)
        self.bgroups = [block_group(b) for b in blocks if b.kind == "B"] + group_bsources(b_i, ix)
        self.mos = group_mosfets(pick("M"), circuit.models, ix, circuit.options,
                                 circuit.source)
        # MOSFETs remember their last load (limiting, prediction): Newton must not skip or
        # repeat a load, and asks them whether they converged
        self.stateful = self.mos is not None
        if self.mos is not None:
            self.mos.use_kernel(jit.mos_kernel)  # its compiled load, under ``mna.accel``
        self.igroups = self.bgroups + ([self.mos] if self.mos is not None else [])
        self.bvgroups = group_bsources(b_v, ix)
        start = nn + len(vsrc)
        for g in self.bvgroups:
            g.branch = np.arange(start, start + len(g.names), dtype=np.int64)
            start += len(g.names)
        for g in self.bgroups + self.bvgroups:
            g.use_kernels(jit.kernels)  # a shared PWL law's compiled pass (``mna.jit``)
        # branch unknowns are numbered group by group: name them in that order
        self.branch_names[len(vsrc):] = [name for g in self.bvgroups for name in g.names]
        self.is_voltage = np.zeros(n, bool)
        self.is_voltage[:nn] = True
        self._build_pattern()

    # ------------------------------------------------------------------ pattern
    def _build_pattern(self):
        st = _Stamps(self.n)
        lin = [(st.add(r, c),) + _LinearStamps.weights(grp, coef, elem) + (grp,)
               for grp in (self.res, self.vccs, self.cap)
               for r, c, coef, elem in [grp.stamps()]]  # (part id, coef, elem, group)
        # voltage-source incidence (constant +-1) and V-type B-source incidence
        rows, cols, vals = [], [], []
        for pos, neg, br in self._branches():
            for a, s in ((pos, 1.0), (neg, -1.0)):
                keep = a >= 0
                rows += [a[keep], br[keep]]
                cols += [br[keep], a[keep]]
                vals += [np.full(keep.sum(), s)] * 2
        if rows:
            self._inc_part = (st.add(np.concatenate(rows), np.concatenate(cols)), np.concatenate(vals))
        else:
            self._inc_part = None
        # nonlinear stamps: rows pos/neg (I type) or branch (V type), cols = inputs
        self._nl = []
        for g in self.igroups:
            k = g.vin.shape[1]
            rp = np.repeat(g.pos, k)
            rn = np.repeat(g.neg, k)
            cc = g.vin.ravel()
            sel_p = (rp >= 0) & (cc >= 0)
            sel_n = (rn >= 0) & (cc >= 0)
            part = st.add(np.concatenate([rp[sel_p], rn[sel_n]]), np.concatenate([cc[sel_p], cc[sel_n]]))
            self._nl.append((g, part, sel_p, sel_n))
        for g in self.bvgroups:
            k = g.vin.shape[1]
            rb = np.repeat(g.branch, k)
            cc = g.vin.ravel()
            sel = cc >= 0
            part = st.add(rb[sel], cc[sel])
            self._nl.append((g, part, sel, None))
        slots = st.build()
        self.indices, self.indptr, self.nnz = st.indices, st.indptr, st.nnz
        self._csc = None  # matrix()'s checked pattern, built on first use
        self._canonical = None  # canonical()'s answer, found on first use
        self._matvec_layout = None  # matvec_form's DiagonalLayout or CSR arrays, on first use
        self._matvec_diag = None  # the layout's positions of the diagonal, on first use
        self._nl_last = None  # (x_ext, its copy, nonlinear(x_ext)) of the last evaluation
        self._law = None  # ``law_residual``'s (group, law), False: not applicable; on use
        self._law_diag = None  # (derivative array, its Jacobian diagonal, finite) it formed
        self._no_nonlinear = (_read_only(np.zeros(self.n)), [])  # ``nonlinear``, no device
        self.diag_slots = st.diag_slots
        lin = [_LinearStamps(grp, coef, elem, slots[p], self.diag_slots)
               for p, coef, elem, grp in lin]
        self._lin, self._cap_stamps = lin[:2], lin[2]  # the linear static stamps; C's
        # the slots C fills
        self._c_slots = compact_index(unique(self._cap_stamps.slots(self.diag_slots)), self.nnz)
        rows = self.indices[self._c_slots]
        on_diag = np.array_equal(self.diag_slots[rows], self._c_slots)
        # C's rows when it lies on the diagonal (then ``c_diag``: its diagonal), else None
        self._c_rows = rows if on_diag else None
        self.c_diag = None
        if self._inc_part is not None:
            self._inc_slots = (slots[self._inc_part[0]].copy(), self._inc_part[1])
        self._nl = [(g, slots[p].copy(), sp_, sn) for g, p, sp_, sn in self._nl]
        # per group: the derivative entries its Jacobian entries take, and their signs
        self._nl_take = [(compact_index(np.flatnonzero(sp_), len(sp_)), None) if sn is None
                         else (compact_index(np.concatenate((np.flatnonzero(sp_),
                                                             np.flatnonzero(sn))), len(sp_)),
                               np.concatenate((np.ones(int(sp_.sum()), np.int8),
                                               -np.ones(int(sn.sum()), np.int8))))
                         for _, _, sp_, sn in self._nl]
        # per group: its stamps without structural zeros (``nl_stamps``), or None
        self._nl_whole = [GroupStamps.of(g, p, take, sign, self.nnz)
                          for (g, p, _, _), (take, sign) in zip(self._nl, self._nl_take)]
        diag = np.zeros(self.nnz, bool)
        diag[self.diag_slots] = True
        # per group: which of its entries are diagonal (None: all) and their rows
        # (rows None: row k at position k, every row once, as for a cell array)
        self._nl_diag = []
        for _, p, _, _ in self._nl:
            keep = None if np.all(diag[p]) else np.flatnonzero(diag[p])
            rows = self.indices[p if keep is None else p[keep]].astype(np.intp)
            whole = len(rows) == self.n and np.array_equal(rows, np.arange(self.n))
            self._nl_diag.append((keep, None if whole else rows))
        # True when some nonlinear Jacobian entry lies off the diagonal
        self.nl_offdiag = any(keep is not None for keep, _ in self._nl_diag)
        # per group: every slot at most once
        self._nl_once = [_distinct(p, self.nnz) for _, p, _, _ in self._nl]
        self._nl_unique = all(self._nl_once)
        # the B sources read ground (index -1): nonlinear() needs x with a trailing 0
        self.nl_reads_ground = any(np.any(g.vin < 0) for g, _, _, _ in self._nl)
        # per group: the Jacobian entries are d itself (I type, every output row a node, no
        # negative output), so no selection is needed
        self._nl_plain = [sn is not None and bool(np.all(sp_)) and not np.any(sn)
                          for _, _, sp_, sn in self._nl]
        # one group whose entries are the diagonal, row k at position k (a cell array's
        # law): ``jacobian_nl_diag`` is then +0.0 plus its derivatives
        self.nl_diag_plain = len(self._nl) == 1 and self._nl_plain[0] and \
            all(v is None for v in self._nl_diag[0])
        for g in self.igroups:
            g.incidence = _Incidence(self.n, g.pos, g.neg)
        for (g, _, _, _), whole in zip(self._nl, self._nl_whole):
            if whole is not None and g is self.mos:
                whole.fuse(self.n, g.incidence)  # its compiled load forms the stamps too
        # the residual and the Jacobian data summed over the groups in one pass, where the
        # order of the sums allows it (``mna.nl_sums``), else None
        self._nl_rows = ResidualRows.of(self)
        self._nl_sums = JacobianSums.of(self, self._nl_take, self._nl_whole)
        self.cap_incidence = _Incidence(self.n, self.cap.a, self.cap.b)
        self.isrc_incidence = _Incidence(self.n, self.isrc.pos, self.isrc.neg)
        self._dc_cache = (None, None)
        self._b_last = None  # (dc part, bits of the wave rows, values and V values, b)
        self.update_linear()

    def _branches(self):
        """(pos, neg, branch unknown) of every element with a branch current."""
        if len(self.vsrc):
            yield self.vsrc.pos, self.vsrc.neg, self.vbr
        for g in self.bvgroups:
            yield g.pos, g.neg, g.branch

    def update_linear(self):
        """Recompute the linear static and capacitance data after a parameter change."""
        g = np.zeros(self.nnz)
        ds = self.diag_slots
        for stamps in self._lin:
            g += np.bincount(stamps.slots(ds), stamps.values(), minlength=self.nnz)
        if self._inc_part is not None:
            s, v = self._inc_slots
            g += np.bincount(s, v, minlength=self.nnz)
        self.g_data = g  # replaced at each update, never changed in place
        # C on the slots the capacitors stamp only (a cell array's: the diagonal), each
        # slot's sum in the stamps' order as a bincount over the whole pattern adds them
        at = np.searchsorted(self._c_slots, self._cap_stamps.slots(ds))
        self.c_vals = np.bincount(at, self._cap_stamps.values(), minlength=len(self._c_slots))
        if self._c_rows is not None:
            self.c_diag = np.zeros(self.n)
            self.c_diag[self._c_rows] = self.c_vals
        self.linear_version = getattr(self, "linear_version", 0) + 1

    @property
    def c_data(self):
        """The capacitance matrix's data on the whole pattern (a new array)."""
        c = np.zeros(self.nnz)
        c[self._c_slots] = self.c_vals
        return c

    def matrix(self, data):
        """CSC matrix on the shared pattern with the given data array (held, not copied).

        The pattern is checked once; each matrix is a shallow copy of that one with its own
        data (scipy's constructor checks the index arrays every time: 8x slower on 250
        unknowns, and the LU path builds one matrix a factorisation)."""
        sp = scipy_ext.imported("scipy.sparse")
        tpl = self._template()
        data = np.asarray(data)
        if tpl is False or data.dtype != np.float64 or data.shape != (self.nnz,) or \
                not data.flags.c_contiguous:
            return sp.csc_matrix((data, self.indices, self.indptr), shape=(self.n, self.n))
        m = copy.copy(tpl)
        m.data = data
        return m

    def _template(self):
        """The CSC matrix of the pattern (zeros), or False when the pattern is not canonical."""
        tpl = self._csc
        if tpl is None:
            sp = scipy_ext.imported("scipy.sparse")
            tpl = sp.csc_matrix((np.zeros(self.nnz), self.indices, self.indptr),
                                shape=(self.n, self.n))
            # sorted without duplicates (np.unique): nothing may rewrite the shared index
            # arrays in place (sum_duplicates, sort_indices), which then stay untouched
            self._csc = tpl = tpl if tpl.has_canonical_format else False
        return tpl

    def canonical(self):
        """True when the pattern's columns are sorted without duplicates (checked once, as
        SciPy's ``has_canonical_format`` checks it, without building a SciPy matrix)."""
        if self._canonical is None:
            ptr, ind = self.indptr, self.indices
            cols = np.repeat(np.arange(self.n), np.diff(ptr))
            self._canonical = bool(np.all(np.diff(ptr) >= 0) and
                                   np.all((np.diff(cols) > 0) | (np.diff(ind) > 0)))
        return self._canonical

    def nl_jacobian(self, ders):
        """``NlJacobian`` at these derivative arrays."""
        return NlJacobian(self, ders)

    @property
    def nonlinear_stamps(self):
        """Per nonlinear group: (group, its Jacobian slots, I-type selections of the
        positive and the negative rows (None: a V-type group's branch rows))."""
        return self._nl

    @property
    def matvec_layout(self):
        """``matvec_form``'s layout (a ``DiagonalLayout`` or CSR arrays), None before use."""
        return self._matvec_layout

    def matvec_form(self, data, diag=None, like=None):
        """The matrix with this data (on the shared pattern) for ``kernels.add_matvec``: by
        diagonals when it lies on a few (a cell array's 5-point pattern), else as CSR with
        sorted columns. Either product sums every row in the same order as the CSC product
        (bit for bit), CSR about 1.5x faster than CSC and the diagonals 1.5x faster again.
        ``diag`` (n,), when given, replaces the data's diagonal. ``like``: a matrix this
        returned for the same ``data`` array (never changed in place) and some ``diag``; its
        stored array is copied and the diagonal replaced (the same matrix, without
        scattering every entry)."""
        layout = self._matvec_layout
        if layout is None:
            cols = np.repeat(np.arange(self.n), np.diff(self.indptr))
            layout = DiagonalLayout.of(self.indices, cols, (self.n, self.n))
            if layout is None:  # CSR: (CSC slot order, column indices, row pointers)
                order = np.lexsort((cols, self.indices))
                indptr = np.concatenate(([0], np.cumsum(np.bincount(self.indices,
                                                                    minlength=self.n))))
                layout = (order, cols[order].astype(self.indices.dtype),
                          indptr.astype(self.indptr.dtype))
            self._matvec_layout = layout
        if isinstance(layout, DiagonalLayout):
            if diag is not None and isinstance(like, DiagonalMatrix) and like.layout is layout:
                m = DiagonalMatrix(layout, data=like.data.copy())
            else:
                m = DiagonalMatrix(layout, data)
            if diag is not None:
                if self._matvec_diag is None:  # the diagonal's flat positions
                    self._matvec_diag = layout.pos[self.diag_slots]
                m.data.reshape(-1)[self._matvec_diag] = diag
            return m
        if diag is not None:
            data = data.copy()
            data[self.diag_slots] = diag
        order, indices, indptr = layout
        return Csr(data[order], indices, indptr, (self.n, self.n))

    # ------------------------------------------------------------------ evaluation
    def nonlinear(self, x_ext):
        """B-source residual contributions (n,) and derivative arrays at ``x_ext`` (the
        unknowns with a trailing 0 for ground; the unknowns alone when ``nl_reads_ground`` is
        False). Called again with the same array, unchanged (a time point's first Newton
        iterate is the last one the point before evaluated), it returns the same result."""
        if not self._nl:  # no nonlinear device: zeros, kept (the caller only reads them)
            return self._no_nonlinear
        if self.stateful:  # every load counts: no reuse
            return self._evaluate_nonlinear(x_ext)
        out = self._repeated(x_ext)
        if out is not None:
            return out
        out = self._evaluate_nonlinear(x_ext)
        self._nl_last = (x_ext, x_ext.copy(), out)
        return out

    def law_residual(self, x, k, f0, jl, out, abs_x):
        """``nonlinear(x)`` and the residual ``k.newton_residual(f0, fnl, jl.offsets, jl.data,
        x, out, abs_x)`` after it (``mna.newton``) in one compiled call (``jitkernels.
        law_residual``): the same numbers, law state and evaluation memo. Returns
        (derivative arrays, min |x|, max |x|), or None, the caller then doing both itself,
        unless the B sources are one shared PWL law on every row in order
        (``ResidualRows.one_law``), no device is stateful, ``x`` holds the n unknowns alone
        as contiguous doubles and the law's compiled pass applies (``PwlEvaluator.kept``).
        A repeat of the last evaluation takes its result as ``nonlinear`` does."""
        plan = self._law
        if plan is None:
            plan = self._law = (self._nl_rows.one_law() if self._nl_rows is not None and
                                not self.stateful else None) or False
        if not plan or x.shape != (self.n,) or not x.flags.c_contiguous:
            return None
        g, law = plan
        repeat = self._repeated(x)
        if repeat is not None:
            fnl, ders = repeat
            lo, hi = k.newton_residual(f0, fnl, jl.offsets, jl.data, x, out, abs_x)
            return ders, lo, hi
        kept = law.kept(x)
        if kept is None:
            return None
        n = self.n
        val, new, diag, x_copy = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
        status, lo, hi = k.law_residual(x, *kept, *law.tables, val, new, diag, x_copy, f0,
                                        jl.offsets, jl.data, out, abs_x)
        if status:  # new slopes, and the B sources' diagonal of them (``NlJacobian.finite``)
            law.moved(new)
            self._law_diag = (g.der_of(new), diag, status == 1)
        ders = [g.der_of(law.slope)]
        self._nl_last = (x, x_copy, (val, ders))
        return ders, lo, hi

    def law_diag(self, der):
        """(the Jacobian diagonal, whether finite) ``law_residual`` formed with the derivative
        array ``der`` (the same object), or None: ``plus_zero``'s result for it."""
        formed = self._law_diag
        if formed is None or formed[0] is not der:
            return None
        return formed[1], formed[2]

    def _repeated(self, x_ext):
        """The last evaluation's (f, derivative arrays) when ``x_ext`` is its array, unchanged:
        equal values as np.array_equal sees them (-0.0 equals 0.0; ``jit.same``: one
        compiled pass once the kernels are loaded; a NaN never repeats), else None."""
        last = self._nl_last
        if last is not None and last[0] is x_ext and jit.same(last[1], x_ext):
            return last[2]
        return None

    def _evaluate_nonlinear(self, x_ext):
        if self._nl_rows is not None:
            return self._nl_rows(x_ext)
        f = None
        ders = []
        for g, slots, sel_p, sel_n in self._nl:
            val, der = g.eval(x_ext)
            if sel_n is None:  # V type: branch row  v+ - v- - f(x) = 0
                part = np.zeros(self.n)
                part[g.branch] = -val
            else:
                part = g.fused_residual(val) if g is self.mos else None
                if part is None:
                    part = g.incidence @ val
            f = part if f is None else f + part
            ders.append(der)
        return (np.zeros(self.n) if f is None else f), ders

    def _nl_weights(self, ders, whole=None):
        """(slots, values) of each group's Jacobian entries from its derivative array; with
        ``whole`` (``_nl_whole``), (None, the group's summed data) where it has a callable."""
        for (g, slots, sel_p, sel_n), der, plain, (take, sign), summed in zip(
                self._nl, ders, self._nl_plain, self._nl_take, whole or [None] * len(ders)):
            d = der.ravel()
            if summed is not None:
                yield None, summed(der)
            elif plain:
                yield slots, d
            else:  # the entries d[sel_p], then -d[sel_n] (V type: -d[sel_p]), by one gather
                yield slots, (-d[take] if sign is None else d[take] * sign)

    def _scatter(self, pairs, size, once=None):
        """Sum of the (positions, values) pairs into an array of ``size``; positions None:
        the values in order, one per position. ``once``: per pair, True when its positions
        are distinct (None: not known).

        The sum starts from +0.0 and adds whole arrays and ``np.bincount``'s sums (which
        start from +0.0), so it never holds -0.0 (x + y is -0.0 only when both are). Where
        the compiled stamping runs (``nl_stamps.compiled``), a pair with distinct positions
        is added at those positions only (``stamp_jit.add_distinct``): the same numbers
        without the bincount's array of ``size``; and to a whole array with one such pair
        the pair is added in place (``nl_stamps.whole_and_distinct``)."""
        k = None if once is None else nl_stamps.compiled(self)
        if k is not None:
            pairs = list(pairs)
            two = nl_stamps.whole_and_distinct(pairs, once)
            if two is not None:  # a zero array, + the one, + the other: the other, + the one
                whole, idx, w = two
                k.add_distinct(whole, idx, w)
                return whole
        out = np.zeros(size)
        for (idx, w), distinct in zip(pairs, once or itertools.repeat(False)):
            if idx is None:
                out += w
            elif len(self._nl) == 1 and self._nl_unique:
                out[idx] = w  # one group, every slot once: a scatter
            elif distinct and k is not None and w.dtype == np.float64:
                k.add_distinct(out, idx, np.ascontiguousarray(w))
            else:
                out += np.bincount(idx, w, minlength=size)
        return out

    def jacobian_nl(self, ders):
        """Jacobian data (nnz,) of the B sources from their derivative arrays."""
        if self._nl_sums is not None:
            return self._nl_sums(ders)
        whole = None if len(self._nl) == 1 and self._nl_unique else self._nl_whole
        return self._scatter(self._nl_weights(ders, whole), self.nnz, self._nl_once)

    def jacobian_nl_diag(self, ders):
        """The diagonal (n,) of ``jacobian_nl(ders)``, summed in the same order; every entry
        when ``nl_offdiag`` is False."""
        return self._scatter(((rows, w if keep is None else w[keep])
                              for (keep, rows), (_, w) in zip(self._nl_diag,
                                                              self._nl_weights(ders))), self.n)

    def start_load(self, init):
        """How the devices' next load starts: None (from the iterate), ("jct",) (an operating
        point's first) or ("pred", xfact) (a time point's first, extrapolating)."""
        if self.mos is not None:
            self.mos.init = init

    def device_entry(self):
        """What the devices' next load reads besides the iterate (``MosGroup.entry_state``),
        or None without stateful devices."""
        return None if self.mos is None else self.mos.entry_state()

    def same_device_entry(self, a, b):
        """Whether two ``device_entry`` states are the same, bit for bit."""
        return self.mos.same_entry(a, b)

    def device_exit(self):
        """The state the devices' last load left (``MosGroup.exit_state``), or None."""
        return None if self.mos is None else self.mos.exit_state()

    def restore_devices(self, left):
        """Give the devices back a state ``device_exit`` took."""
        if self.mos is not None:
            self.mos.restore(left)

    def devices_converged(self):
        """False when the last load limited a device voltage (ngspice's CKTnoncon)."""
        return self.mos is None or self.mos.converged()

    def start_transient(self, x0=None):
        """Device histories at t = 0: the operating point's, or with the UIC vector ``x0``
        its own."""
        if self.mos is not None:
            self.mos.start_transient(None if x0 is None else np.append(x0, 0.0))

    def expect_loads(self, loads):
        """The run ahead loads the devices at least ``loads`` times (``MosGroup.expect``)."""
        if self.mos is not None:
            self.mos.expect(loads)

    def accept_state(self):
        """An accepted time point: the devices' last load becomes their newest history."""
        if self.mos is not None:
            self.mos.accept()

    def source_vector(self, t, scale=1.0):
        """Excitation b(t): the residual is F(x) = (linear + nonlinear + capacitive)(x) - b.

        Read-only: the last call's array again when its parts are the same (a resting
        circuit's sources between corners), so that a repeated point is seen at once
        (``newton.newton`` compares its inputs by identity first)."""
        base = self._dc_part(scale)
        rows, vals = self._wave_rows(base, t, scale)
        vs = self.vsrc.values(t, scale) if len(self.vsrc) else None
        key = (rows.tobytes(), vals.tobytes(), None if vs is None else vs.tobytes())
        last = self._b_last  # the same bits (a -0.0 is not a 0.0 here)
        if last is not None and last[0] is base and last[1] == key:
            return last[2]
        b = base.copy()
        b[rows] = vals
        if vs is not None:
            b[self.vbr] += vs
        b.flags.writeable = False
        self._b_last = (base, key, b)
        return b

    def source_parts(self, t, scale=1.0):
        """(base, rows, values): ``source_vector(t)`` is ``base`` with ``values`` at ``rows``
        (the rows the time-varying current sources feed, sorted), when there are no voltage
        sources. ``base`` is kept: it must not be changed."""
        base = self._dc_part(scale)
        return (base,) + self._wave_rows(base, t, scale)

    def _dc_part(self, scale):
        """The DC current sources' part of b (kept until the sources or ``scale`` change)."""
        src = self.isrc
        key = (id(src.dc), src.version, tuple(sorted(src.waves)), scale)
        if self._dc_cache[0] != key:
            dc = src.dc.copy()
            dc[list(src.waves)] = 0.0
            self._dc_cache = (key, -(self.isrc_incidence @ dc) * scale if len(src) else np.zeros(self.n))
        return self._dc_cache[1]

    def _wave_rows(self, base, t, scale):
        """(rows, values at those rows) of ``base`` with the time-varying current sources
        added at t, one after another as their order gives."""
        src = self.isrc
        if not src.waves:
            return _NO_ROWS
        acc = {}
        for k, v in zip(list(src.waves), src.wave_values(t)):
            v = v * scale
            for node, sign in ((src.pos[k], -1.0), (src.neg[k], 1.0)):
                if node >= 0:
                    node = int(node)
                    acc[node] = acc.get(node, base[node]) + sign * v
        rows = sorted(acc)
        return np.array(rows, np.int64), np.array([acc[r] for r in rows], float)

    def configure(self, tstep, tstop):
        self.isrc.configure(tstep, tstop)
        self.vsrc.configure(tstep, tstop)

    def accept(self, t):
        """Breakpoints the sources ask for at accepted time t when a step cut to a breakpoint
        reached it (ngspice's CKTaccept: current sources first, then voltage sources)."""
        return self.isrc.accept(t) + self.vsrc.accept(t)

    def unknown_name(self, k):
        """Human name of unknown k: a node, or a branch current."""
        if k < self.n_nodes:
            return self.nodes[k]
        return f"{self.branch_names[k - self.n_nodes]}#branch"


class _LinearStamps:
    """One linear group's stamps on the pattern (``update_linear``), their values
    coef * param[elem] in the stamps' order. A group that forms them itself
    (``stamp_values``) keeps no coef and elem here; one whose stamps begin with diagonal
    ones (``diagonal_rows``: their rows) keeps the slots past those only (theirs are the
    diagonal's)."""

    __slots__ = ("group", "coef", "elem", "head", "tail")

    def __init__(self, group, coef, elem, slots, diag_slots):
        self.group, self.coef, self.elem = group, coef, elem
        rows = group.diagonal_rows() if hasattr(group, "diagonal_rows") else None
        self.head = rows is not None and np.array_equal(slots[:len(rows)], diag_slots[rows])
        self.tail = (slots[len(rows):] if self.head else slots).copy()

    @staticmethod
    def weights(group, coef, elem):
        """(coef, elem) kept for ``values``: compact, or (None, None) when ``group`` forms
        its values itself."""
        if hasattr(group, "stamp_values"):
            return None, None
        return compact_signs(coef), compact_index(elem, len(group.param))

    def slots(self, diag_slots):
        """Each stamp's slot, in order."""
        if not self.head:
            return self.tail
        return np.concatenate((diag_slots[self.group.diagonal_rows()], self.tail))

    def values(self):
        """Each stamp's value coef * param[elem], in order (param as it is now)."""
        g = self.group
        return g.stamp_values() if self.coef is None else self.coef * g.param[self.elem]


def _read_only(a):
    a.flags.writeable = False
    return a


_NO_ROWS = (_read_only(np.zeros(0, np.int64)), _read_only(np.zeros(0)))  # no waves: shared


class _Incidence:
    """``M @ val`` for M (n x m) with M[pos_k, k] = +1 and M[neg_k, k] = -1 (ground dropped).

    When no row is hit twice (one B source or capacitor per node, the cell array's case) the
    product is two scatters instead of a sparse product.
    """

    def __init__(self, n, pos, neg):
        pos, neg = np.asarray(pos, np.int64), np.asarray(neg, np.int64)
        self.n = n
        kp, kn = pos >= 0, neg >= 0
        hit = np.concatenate((pos[kp], neg[kn]))
        self._simple = _distinct(hit, n)
        # no ground terminal: the index arrays themselves (shared with the group)
        self._pos, self._pos_k = (pos, None) if kp.all() else (pos[kp], np.flatnonzero(kp))
        self._neg, self._neg_k = (neg, None) if kn.all() else (neg[kn], np.flatnonzero(kn))
        self.adds = not self._simple  # a product (rows fed twice), not two scatters
        self._m = None if self._simple else _incidence_matrix(n, pos, neg)
        self._add = None if self._simple else adder(self._m)  # out += M @ val, SciPy's kernel
        # every row once, in order, nothing negative: M @ val is val itself
        self._identity = (self._simple and not len(self._neg) and self._pos_k is None
                          and len(pos) == n and bool(np.all(pos == np.arange(n))))

    def __matmul__(self, val):
        if self._identity:
            return np.asarray(val, dtype=float)
        if not self._simple:
            if type(val) is not np.ndarray or val.dtype != np.float64 or \
                    not val.flags.c_contiguous or val.ndim != 1:
                return self._m @ val
            out = np.zeros(self.n)  # as SciPy's product: zeros, then its csr_matvec
            self._add(val, out)
            return out
        out = np.zeros(self.n)
        out[self._pos] = val if self._pos_k is None else val[self._pos_k]
        if len(self._neg):
            out[self._neg] = -(val if self._neg_k is None else val[self._neg_k])
        return out


def _incidence_matrix(n, pos, neg):
    """CSR matrix M (n x m) with M[pos_k, k] = +1 and M[neg_k, k] = -1 (ground rows dropped)."""
    m = len(pos)
    k = np.arange(m)
    rows = np.concatenate([pos, neg])
    cols = np.concatenate([k, k])
    vals = np.concatenate([np.ones(m), -np.ones(m)])
    keep = rows >= 0
    return Csr.from_coo(vals[keep], rows[keep], cols[keep], (n, m))


class NlJacobian:
    """The B sources' Jacobian at one iterate: ``data`` on the pattern and ``diag``, each
    built on first use (the dominant solver needs only the diagonal when the B sources have
    no off-diagonal entries: no nnz-sized array then)."""

    __slots__ = ("_system", "_ders", "_data", "_diag", "_total")

    def __init__(self, system, ders):
        self._system, self._ders = system, ders
        self._data = self._diag = self._total = None

    def total_diag(self, lin_diag):
        """lin_diag + diag, kept for this ``lin_diag`` (the same array object)."""
        if self._total is None or self._total[0] is not lin_diag:
            self._total = (lin_diag, lin_diag + self.diag)
        return self._total[1]

    @property
    def data(self):
        if self._data is None:
            self._data = self._system.jacobian_nl(self._ders)
        return self._data

    @property
    def diag(self):
        if self._diag is None:
            s = self._system
            # with off-diagonal entries the whole data is needed anyway: one scatter
            self._diag = self.data[s.diag_slots] if self._data is not None or s.nl_offdiag \
                else s.jacobian_nl_diag(self._ders)
        return self._diag

    def finite(self):
        """True when every entry is finite (the diagonal holds them all unless nl_offdiag).
        With the kernels loaded and one group on the diagonal (``System.nl_diag_plain``) the
        diagonal and its test are one compiled pass (``plus_zero``, the same numbers)."""
        s = self._system
        if self._diag is None and s.nl_diag_plain:
            formed = s.law_diag(self._ders[0])
            if formed is not None:
                self._diag = formed[0]
                return formed[1]
            k = jit.fused()
            der = self._ders[0]
            if k is not None and der.dtype == np.float64 and der.size == s.n:
                self._diag = np.empty(s.n)
                return k.plus_zero(der.reshape(-1), self._diag)
        return finite(self.data if s.nl_offdiag else self.diag)
