"""Optional compiled kernels (numba) for the hottest pieces of a time point of the cell array.

``kernels()`` returns the compiled functions (module ``mna.jitkernels``), or None when numba
is not installed or the switch is off (``CNNPATH_JIT=0``, ``mna.accel``). Unless ``CNNPATH_JIT``
is ``1`` they are also withheld from arrays of fewer than ``MIN_SIZE`` elements, and from all
until the process has done ``START_WORK`` element-passes (a sweep over n unknowns, a PWL
evaluation of n cells: n each; a row of ``mna.latent``'s: ``latent.ROW_WEIGHT``) in the
NumPy code: a process pays about 1.5 s of CPU on the
project's busy 2-core machine to import numba and make its first call of a cached kernel,
and the kernels save about 10 ns per element-pass of the 80 x 80 array's whole-array point
there (docs/engine.md), so loading them once
the NumPy code has spent what they cost keeps a short run as fast as before and a long one
at most that much slower than with them from the start. Once numba is imported in the
process (the compiled MOS load imports it for a MOS-gated array) only the kernels' own
import (0.13 to 0.20 s of CPU here) and first calls are left to pay, and they wait for
``START_WORK_IMPORTED`` element-passes instead, what the NumPy sweeps of the MOS-gated
room spend in about that time (docs/mos-gates.md). The results are the same either
way, bit for bit, so the switch mid-run changes nothing but time. Callers keep their NumPy
code as the reference and use a kernel only where one is returned.

Each kernel does the NumPy code's arithmetic in the same order, without fastmath (no fused
multiply-add, no reassociation), so its results are equal bit for bit:

* ``rb_solve``: a whole red-black solve (``mna.dominant``) in one call: the relaxation
  sweeps over two blocks stored by diagonals, each row summed in ascending diagonal order
  as SciPy's ``dia_matvec`` sums it, stopped where the Python code's bound stops them, and
  the solution scattered into system order; ``rb_solve_rhs``: the same with the scaled
  right-hand side and the front's count of its sources before it, one call a solve;
* ``dia_rows``: out = c + A x for one such block (on 5 diagonals row after row, each row's
  products still added in diagonal order);
* ``front_solve``: the same over the rows of the active set only (``mna.front``), each
  summed as ``front.GatheredRows.apply`` sums it (``gathered_rows``);
* ``pwl_keep``: value and slope of one PWL law over all cells, keeping each cell's segment
  while it stays inside it (``devices.pwl.PwlEvaluator``);
* the rest of a whole-array Newton iteration and time point: ``newton_residual`` (F, |x|
  and its extremes, ``mna.newton``), ``within_bound`` and ``diagonal_margin`` (Varah's bound
  of ``DominantJacobian.within`` and its diagonal statistics), ``converged`` (Newton's test),
  ``scaled_rhs`` (the solve's D^-1 F and its magnitudes), ``row_ratios`` and ``refill_rows``
  (a diagonal changed at a few rows; ``row_ratios_bound`` the same taken up by bounds,
  ``DominantJacobian.update_rows``), ``charges_currents`` (the trial's charges and
  currents, ``points.FullPoints.trial``), ``lte_differences``, ``lte_differences2`` and
  ``lte_steps`` (the order-1 and order-2 truncation error, ``mna.integration``); ``newton_step``: Newton's update x - y with its
  finiteness and Newton's test in one call; ``plus_zero``: a cell array's B-source diagonal
  with its finiteness (``system.NlJacobian.finite``); ``law_residual``: a cell array's B
  sources (one PWL law on every row, ``pwl_keep``), their diagonal where a cell changed
  segment (``plus_zero``) and the residual (``newton_residual``) in one call
  (``System.law_residual``); ``equal``: the memos' comparison (``same``);
* ``fused()``: a latent-rows Newton iteration in two passes over the live rows
  (``jitkernels.live_rows``, ``live_sources``), built from the latent kernels
  (``residual_rows``, ``pwl_rows``, ``f0_rows``); around them ``scaled_rows`` (the active
  set's right-hand sides), ``newton_update``, ``reading_rows``, ``within_reach`` (the kept
  active set's test), ``gathered_refresh`` (the gathered rows after a refill), and per
  accepted point ``settle_rows`` and ``set_flags`` (the rest test and its marks),
  ``trial_charges`` (the trial's charges) and ``keep_trial`` (the accepted trial's kept
  charges, currents and flags).

numba's on-disk cache (``cache=True``, in ``mna/__pycache__``, or under
``NUMBA_CACHE_DIR``) makes later processes load the machine code instead of compiling it.
"""

import sys
import time

import numpy as np

from cnnpath.devices import mos_kernels
from cnnpath.netlist import loadclock

from . import accel

MIN_SIZE = 2500  # unknowns (or cells) of an array below which the NumPy code is used
START_WORK = 1.5e8  # element-passes in the NumPy code before the kernels are loaded
START_WORK_IMPORTED = 1.5e7  # ... when numba is imported already (its import is paid)
_KERNELS = None  # the kernels' module, False when unavailable, None before loading
_work = 0.0  # element-passes reported so far
LOAD_TIME = [0.0]  # wall time (s) this process spent importing numba and the kernels


def enabled():
    """True unless ``CNNPATH_JIT`` is set to ``0`` (or ``false``, ``no``, ``off``; the switch
    of ``accel.current()``)."""
    return accel.current().jit is not False


def forced():
    """True when ``CNNPATH_JIT`` is ``1`` (or ``true``, ``yes``, ``on``): kernels at any size."""
    return accel.current().jit is True


def kernels(size=None, work=0.0):
    """The compiled kernels (module ``jitkernels``), or None: numba missing, ``CNNPATH_JIT=0``,
    or, not ``forced()``, ``size`` (the caller's array) below ``MIN_SIZE`` or, with ``size``,
    fewer than ``START_WORK`` (numba imported already: ``START_WORK_IMPORTED``)
    element-passes reported (``work``: the caller's since its last call) before they are
    loaded; numba is not imported then. A None with ``size`` may become the kernels at a
    later call."""
    global _KERNELS, _work
    switch = accel.current().jit  # read once: the engine asks at every solve
    if switch is False:
        return None
    if size is not None and switch is not True:
        if size < MIN_SIZE:
            return None
        if _KERNELS is None:
            _work += work
            if _work < (START_WORK_IMPORTED if "numba" in sys.modules else START_WORK):
                return None
    if _KERNELS is None:
        _KERNELS = False
        t0 = time.perf_counter()
        try:
            loadclock.numba()
        except ImportError:
            pass
        else:
            with loadclock.counted("jit"):
                from . import jitkernels
            _KERNELS = jitkernels
        LOAD_TIME[0] += time.perf_counter() - t0
    return _KERNELS or None


def mos_kernel(loads=0.0, ahead=0.0):
    """The compiled level-1 MOSFET load (``devices.mos_kernels``) under this run's switch, or
    None; ``loads``: the NumPy loads done since the last call (``mos_kernels.load_size``),
    ``ahead``: those the run will surely still do (``load_kernel``)."""
    return mos_kernels.load_kernel(loads, accel.current().jit, ahead)


def same(a, b):
    """``np.array_equal(a, b)`` (the memos' comparison): for two 1-d float arrays by the
    compiled ``equal`` (it stops at the first difference) once ``kernels()`` has loaded the
    kernels, else by NumPy."""
    if _KERNELS and isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and \
            a.dtype == b.dtype == np.float64 and a.ndim == b.ndim == 1:
        return _KERNELS.equal(a, b)
    return bool(np.array_equal(a, b))


def fused():
    """The kernels with the latent rows' fused passes (``jitkernels.live_rows``,
    ``live_sources``) once ``kernels()`` has loaded them, else None."""
    return _KERNELS or None
