"""Optional compiled (numba) load of the level-1 MOSFETs, the NumPy code's numbers bit for bit.

``load_kernel(loads, setting)`` returns the compiled ``load`` (module ``devices.mos_jit``), or
None: numba missing, ``setting`` False (``CNNPATH_JIT=0``), or, unless ``setting`` is True
(``CNNPATH_JIT=1``), fewer than ``START_LOADS`` loads done by the NumPy code in this process
(``loads``: the caller's since its last call; one load of k instances counts
``load_size(k) = 1 + k / PER_LOAD``, as a
NumPy load costs about 1 ms plus 0.5 us per instance here). Importing numba and the first
call of the cached kernel cost about 0.5 s of CPU on the project's busy 2-core machine
(``netlist.loadclock.numba``), and the kernel's load takes microseconds, so it is taken up
once the NumPy code has spent about what it costs (a NumPy Newton iteration of 70 to 80
transistors costs 0.3 to 0.4 ms more than a compiled one: docs/engine.md).
``devices.mosfet.MosGroup.eval`` keeps its NumPy code as the reference; the engine hands
the group its loader with the switch of ``mna.accel`` (``mna.jit.mos_kernel``), so this
module reads no environment.

The kernel does, element by element, what the NumPy code does over arrays, in the same
order of operations and without fastmath; branches taken by ``np.where`` are computed only
where selected (the same values). exp, log and sqrt are the C library's in both (checked
by tests/devices/test_mos_kernels.py on this machine's NumPy).
"""

from cnnpath.netlist import loadclock

START_LOADS = 1000  # MOSFET loads by the NumPy code before the kernel is loaded
PER_LOAD = 2000  # instances that cost a NumPy load as much again as its fixed overhead
# the rows of the compiled load's parameter array: ``devices.mosfet.MosGroup``'s attributes
PARAMETERS = ("type", "tvto", "vcrit", "sat_cur", "beta", "lam", "gamma", "tphi", "tvbi")
_KERNEL = None  # the compiled load, False when unavailable, None before loading
_STAMP = None  # with it, the compiled load with the rows' residual and Jacobian data
_loads = 0


def load_size(k):
    """What one NumPy load of ``k`` instances counts towards ``START_LOADS``."""
    return 1.0 + k / PER_LOAD


def load_kernel(loads=0, setting=None, ahead=0.0):
    """The compiled load, or None (see the module's docstring); ``setting``: True (at once),
    False (never) or None (after ``START_LOADS``). ``ahead``: what the loads the caller will
    surely still do count (a lower bound, not added to the count): the kernel is loaded as
    soon as those and the loads done reach ``START_LOADS``, since the NumPy code would spend
    that much before the rule loaded it anyway. A None may become the kernel later."""
    global _KERNEL, _STAMP, _loads
    if setting is False:
        return None
    if _KERNEL is None:
        if setting is not True:
            _loads += loads
            if _loads + ahead < START_LOADS:
                return None
        _KERNEL = False
        try:
            loadclock.numba()
        except ImportError:
            pass
        else:
            with loadclock.counted("jit"):
                from . import mos_jit
            _KERNEL, _STAMP = mos_jit.load, mos_jit.load_stamp
    return _KERNEL or None


def stamp_kernel():
    """``mos_jit.load_stamp`` once ``load_kernel`` has loaded the compiled load, else None."""
    return _STAMP
