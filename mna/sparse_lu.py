"""The LU of a Jacobian on the system's fixed pattern: LAPACK's dense ``getrf`` for a small
system, else SuperLU's ``gstrf`` called the way ``scipy.sparse.linalg.splu`` calls it, without
splu's per-call checks and conversions.

Up to ``DENSE_MAX`` unknowns the matrix is scattered into a dense array and factorised with
partial pivoting (``DenseLU``): SuperLU's fixed cost per call (ordering, symbolic analysis,
allocations) dominates there. On MOS circuits' Jacobians (benchmarks/lu_crossover.py, the
project's busy 2-core machine) a factorisation and solve took 16-42 us dense against
48-105 us sparse at 37 to 66 unknowns, 63 against 83 us at 92, the same at 103 and 2.8 ms
against 0.1 ms at 154 (the dense LU's threads compete then).

Pivots: partial pivoting takes the largest entry of each column. ngspice chooses a Markowitz
order with pivots of at least 1e-3 of their column's largest (spOrderAndFactor, pivrel) when
NIiter asks it to reorder, then refactorises in that order (SMPluFac) until a pivot falls
below pivtol (1e-13, absolute) and orders again; SuperLU here prefers the diagonal down to
1e-3 of its column's largest (DiagPivotThresh) at every factorisation. Neither accepts a
pivot smaller relative to its column than ngspice's reordering does.

splu checks the format, sums duplicates, casts the index arrays and builds its options
on every call: about half of the factorisation's time on a 200-unknown Jacobian. The pattern
here is fixed and canonical (``System.matrix``), so ``factorize`` hands SuperLU the same
arrays and options directly: the same factors, bit for bit. Where SciPy's private entry point
is missing (another SciPy) or the pattern is not canonical, it calls splu.
"""

import weakref

import numpy as np

from . import scipy_ext
from .kernels import unique
from .refactor import Refactor

# Relax=1, PanelSize=1: no relaxed supernodes. With SuperLU's default (subtrees of up to 20
# columns stored dense) a circuit whose supply node touches every device (an inverter chain)
# takes 10x longer to factorise at the same fill (4 ms against 0.4 ms at 504 unknowns).
OPTIONS = dict(DiagPivotThresh=0.001, ColPerm="MMD_AT_PLUS_A", PanelSize=1, Relax=1,
               SymmetricMode=True, Equil=False)
_GSTRF = None  # (gstrf, csc_array) or False, found on first use
_LU_JIT = None  # ``mna.lu_jit`` once the compiled MOS load has asked for it
DENSE_MAX = 96  # unknowns up to which the LU is dense (LAPACK)


def _entry():
    global _GSTRF
    if _GSTRF is None:
        try:
            _GSTRF = (scipy_ext.load("scipy.sparse.linalg._dsolve._superlu").gstrf, _csc_array)
        except (ImportError, AttributeError):
            _GSTRF = False
    return _GSTRF


def _csc_array(*args, **kwargs):
    """``scipy.sparse.csc_array``, imported at its first call: SuperLU builds its factors
    ``L`` and ``U`` with it only when they are read, which the engine never does (a small
    circuit's run need not import ``scipy.sparse``)."""
    return scipy_ext.imported("scipy.sparse").csc_array(*args, **kwargs)


def factorize(system, data):
    """The LU of the Jacobian ``data`` on ``system``'s pattern: a ``DenseLU`` up to
    ``DENSE_MAX`` unknowns, else SuperLU's (``factorize_sparse``). Either has ``solve(rhs)``
    for a vector or an (n, k) array. Raises RuntimeError when the matrix is singular.

    A matrix singular within rounding (an operating point's first iterate, where a chain of
    gates leaves the last node almost floating) can meet an exactly zero pivot in the dense
    elimination where SuperLU's order meets a small nonzero one: SuperLU's is taken then,
    as it was before the dense LU existed.

    A MOS circuit whose compiled load runs keeps its pivot order at every size
    (``mna.refactor``): a refactorisation and solve in the kept order took 7-14 us where the
    dense LU took 14-60 us on the Jacobians of MOS circuits of 37 to 92 unknowns."""
    kernels = _refactor_kernels(system)
    if kernels is None:
        if system.n <= DENSE_MAX and data.dtype == np.float64:
            try:
                return DenseLU.of(system, data)
            except RuntimeError:
                pass
        return factorize_sparse(system, data)
    ref = _ORDERS.get(system, 0)
    if isinstance(ref, Refactor):
        lu = ref.factor(data)
        if lu is not None:
            return lu
        ref = 0
    lu = factorize_sparse(system, data)  # a pivot failed (or the first call): order anew
    if ref > 0:  # an order that could not be kept: SuperLU's for RETRY factorisations
        _ORDERS[system] = ref - 1
    else:
        _ORDERS[system] = Refactor.of(kernels, system, lu, data, OPTIONS) or RETRY
    return lu


# system -> its kept pivot order (``mna.refactor``), or the SuperLU factorisations left
# before keeping one is tried again (``Refactor.of`` refused the last: an ill-conditioned
# Jacobian whose refactorisation does not solve as SuperLU's does, say)
_ORDERS = weakref.WeakKeyDictionary()
RETRY = 64


def _refactor_kernels(system):
    """``mna.lu_jit`` when ``system`` has MOSFETs whose compiled load is in use (the same
    switch and start, ``mna.jit.mos_kernel``), else None."""
    global _LU_JIT
    mos = getattr(system, "mos", None)
    if mos is None or mos.kernel_loader is None or mos.kernel_loader(0) is None:
        return None
    if _LU_JIT is None:  # imported once: an import statement costs every factorisation
        from . import lu_jit
        _LU_JIT = lu_jit
    return _LU_JIT


class DenseLU:
    """LAPACK's LU with partial pivoting (``getrf``) of a small Jacobian, and its solves."""

    __slots__ = ("lu", "piv", "_getrs")

    def __init__(self, lu, piv, getrs):
        self.lu, self.piv, self._getrs = lu, piv, getrs

    @classmethod
    def of(cls, system, data):
        lp = lapack()
        n = system.n
        flat, once = _dense_slots(system)
        a = np.zeros(n * n)
        if once:
            a[flat] = data
        else:  # a pattern with duplicates (not canonical): they add up, as in a CSC matrix
            np.add.at(a, flat, data)
        lu, piv, info = lp.dgetrf(a.reshape((n, n), order="F"), overwrite_a=True)
        if info != 0:  # info > 0: an exactly zero pivot, the matrix is singular
            raise RuntimeError("Factor is exactly singular")
        return cls(lu, piv, lp.dgetrs)

    def solve(self, rhs):
        x, info = self._getrs(self.lu, self.piv, rhs)
        return x


_SLOTS = weakref.WeakKeyDictionary()  # system -> (flat positions, no position twice)


def _dense_slots(system):
    """Where each entry of the data array goes in the column-major n x n array (made once
    per system), and whether no two entries share a position."""
    got = _SLOTS.get(system)
    if got is None:
        n = system.n
        cols = np.repeat(np.arange(n), np.diff(system.indptr))
        flat = np.asarray(system.indices, np.intp) + cols * n
        got = _SLOTS[system] = (flat, len(unique(flat)) == len(flat))
    return got


def lapack():
    """SciPy's LAPACK wrappers (``dgetrf``, ``dgetrs``, ``dgecon`` of ``scipy.linalg.lapack``),
    loaded by their first use without importing scipy.linalg (``scipy_ext``)."""
    global _LAPACK
    if _LAPACK is None:  # scipy_ext imports the module as usual where its file is elsewhere
        _LAPACK = scipy_ext.load("scipy.linalg._flapack")
    return _LAPACK


_LAPACK = None


def factorize_sparse(system, data):
    """SuperLU object of the Jacobian ``data`` on ``system``'s pattern (splu's options:
    MMD on A^T + A, diagonal pivot threshold 0.001, symmetric mode, no equilibration; no
    relaxed supernodes, ``OPTIONS``).
    Raises RuntimeError when the matrix is singular, as splu does."""
    entry = _entry()
    canonical = getattr(system, "canonical", None)  # a System; any other holder: splu
    if entry and canonical is not None and canonical() and data.dtype == np.float64 and \
            data.flags.c_contiguous and system.indices.dtype == np.intc and \
            system.indptr.dtype == np.intc:
        gstrf, csc_array = entry
        return gstrf(system.n, len(data), data, system.indices, system.indptr,
                     csc_construct_func=csc_array,
                     ilu=False, options=dict(OPTIONS))
    import warnings

    sla = scipy_ext.imported("scipy.sparse.linalg")
    opts = dict(OPTIONS)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return sla.splu(system.matrix(data), permc_spec=opts.pop("ColPerm"),
                        diag_pivot_thresh=opts.pop("DiagPivotThresh"), options=opts)


def factorize_pivoting(system, data):
    """SuperLU object of the Jacobian ``data`` with partial pivoting (COLAMD ordering,
    pivot threshold 1): the retry when ``factorize``'s diagonal preference met a tiny pivot.
    Raises RuntimeError when the matrix is singular."""
    import warnings

    sla = scipy_ext.imported("scipy.sparse.linalg")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return sla.splu(system.matrix(data), permc_spec="COLAMD", diag_pivot_thresh=1.0)
