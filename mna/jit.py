"""Optional compiled kernels (numba) for the hottest pieces of a time point of the cell array.

``kernels()`` returns the compiled functions (module ``mna.jitkernels``), or None when numba
is not installed or the environment variable ``CNNPATH_JIT`` is ``0`` (read once, at the
first call). Callers keep their NumPy code as the reference and use a kernel only where one
is returned.

Each kernel does the NumPy code's arithmetic in the same order, without fastmath (no fused
multiply-add, no reassociation), so its results are equal bit for bit:

* ``rb_sweeps``: red-black relaxation sweeps over two blocks stored by diagonals, each row
  summed in ascending diagonal order as SciPy's ``dia_matvec`` sums it
  (``mna.dominant``), and max |y_k - y_k-1| of the last sweep;
* ``dia_rows``: out = c + A x for one such block;
* ``pwl_keep``: value and slope of one PWL law over all cells, keeping each cell's segment
  while it stays inside it (``devices.pwl.PwlEvaluator``).

numba's on-disk cache (``cache=True``, in ``mna/__pycache__``, or under
``NUMBA_CACHE_DIR``) makes later processes load the machine code instead of compiling it.
"""

import os

_KERNELS = None  # the kernels' module, False when unavailable, None before the first call


def enabled():
    """True unless ``CNNPATH_JIT`` is set to ``0`` (or ``false``, ``no``, ``off``)."""
    return os.environ.get("CNNPATH_JIT", "1").strip().lower() not in ("0", "false", "no", "off")


def kernels():
    """The compiled kernels (module ``jitkernels``), or None (numba missing or ``CNNPATH_JIT=0``)."""
    global _KERNELS
    if _KERNELS is None:
        _KERNELS = False
        if enabled():
            try:
                import numba  # noqa: F401
            except ImportError:
                pass
            else:
                from . import jitkernels
                _KERNELS = jitkernels
    return _KERNELS or None
