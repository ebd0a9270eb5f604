"""The sparse LU of a Jacobian on the system's fixed pattern: SuperLU's ``gstrf`` called the
way ``scipy.sparse.linalg.splu`` calls it, without splu's per-call checks and conversions.

splu checks the format, sums duplicates, casts the index arrays and builds its options
on every call: about half of the factorisation's time on a 200-unknown Jacobian. The pattern
here is fixed and canonical (``System.matrix``), so ``factorize`` hands SuperLU the same
arrays and options directly: the same factors, bit for bit. Where SciPy's private entry point
is missing (another SciPy) or the pattern is not canonical, it calls splu.
"""

import numpy as np

OPTIONS = dict(DiagPivotThresh=0.001, ColPerm="MMD_AT_PLUS_A", PanelSize=None, Relax=None,
               SymmetricMode=True, Equil=False)
_GSTRF = None  # (gstrf, csc_array) or False, found on first use


def _entry():
    global _GSTRF
    if _GSTRF is None:
        try:
            from scipy.sparse import csc_array
            from scipy.sparse.linalg._dsolve import _superlu
            _GSTRF = (_superlu.gstrf, csc_array)
        except (ImportError, AttributeError):
            _GSTRF = False
    return _GSTRF


def factorize(system, data):
    """SuperLU object of the Jacobian ``data`` on ``system``'s pattern (splu's options:
    MMD on A^T + A, diagonal pivot threshold 0.001, symmetric mode, no equilibration).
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

    import scipy.sparse.linalg as sla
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

    import scipy.sparse.linalg as sla
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return sla.splu(system.matrix(data), permc_spec="COLAMD", diag_pivot_thresh=1.0)
