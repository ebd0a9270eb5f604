"""Give the heap's free pages back to the system during a long run of a big array.

A run of a big array allocates and frees many arrays of a few MB (NumPy temporaries of the
live rows and of whole-array passes). glibc keeps freed pages of its heap mapped, so the
process's resident set grows past what it holds (200 MB more after the first 20 points of
a 1000 x 1000 one-wave solve). ``Trimmer`` calls glibc's ``malloc_trim(0)``, which returns
them, every ``EVERY`` accepted points of a system of at least ``MIN_UNKNOWNS`` unknowns.

Much of it comes from glibc's sliding mmap threshold: an allocation of at least the
threshold gets a mapping of its own, handed back when freed, but each such free raises the
threshold to the freed size (up to 32 MB), so the building of a big system soon leaves
arrays of several MB on the heap, resident once freed. ``map_big_arrays`` fixes the
threshold at ``MMAP_BYTES`` while a circuit of at least ``MIN_ELEMENTS`` elements is built
(its temporaries are made once), and ``heap_big_arrays`` then sets it to the sliding one's
ceiling for the run, whose whole-array temporaries, made at every point, are cheapest
reused on the heap (mapped afresh they cost page faults: twice the CPU time).

None of it changes a number: only where the freed memory sits. Elsewhere than glibc (or
below the sizes) it does nothing.
"""

EVERY = 256  # accepted points between trims (one costs about 20 ms on a 1000 x 1000 array)
MIN_UNKNOWNS = 250_000  # smaller systems: the heap stays small, nothing to give back
MIN_ELEMENTS = 1_000_000  # about a 450 x 450 array: a fixed mmap threshold from here on
MMAP_BYTES = 1 << 20  # while building, arrays of at least this size get a mapping of their own
RUN_MMAP_BYTES = 32 << 20  # during a run: the sliding threshold's ceiling (64-bit glibc)
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # mallopt's parameters (malloc.h)
_LIBC = {}  # glibc's functions by name (None: absent), loaded on first use
_FIXED = []  # [True] once the threshold is fixed in this process


def _libc(name, argtypes):
    """glibc's function ``name`` returning int, or None (ctypes is imported here: only big
    runs need it)."""
    if name not in _LIBC:
        import ctypes
        import ctypes.util

        fn = None
        try:
            lib_name = ctypes.util.find_library("c")
            lib = ctypes.CDLL(lib_name) if lib_name else None
            fn = getattr(lib, name, None)
            if fn is not None:
                fn.argtypes, fn.restype = argtypes, ctypes.c_int
        except OSError:
            fn = None
        _LIBC[name] = fn
    return _LIBC[name]


def _malloc_trim():
    """glibc's ``malloc_trim``, or None."""
    import ctypes

    return _libc("malloc_trim", [ctypes.c_size_t])


def _mallopt(param, value):
    """glibc's ``mallopt(param, value)``; True when it was set."""
    import ctypes

    fn = _libc("mallopt", [ctypes.c_int, ctypes.c_int])
    return fn is not None and fn(param, value) == 1


def _mmap_threshold(size, trim=None):
    """The mmap threshold at ``size`` (and the heap top's trim threshold at ``trim``, when
    given); True when the mmap threshold was set."""
    ok = _mallopt(_M_MMAP_THRESHOLD, size)
    if ok and trim is not None:
        _mallopt(_M_TRIM_THRESHOLD, trim)
    return ok


def map_big_arrays(n_elements):
    """Before building a circuit of at least ``MIN_ELEMENTS`` elements: glibc's mmap
    threshold fixed at ``MMAP_BYTES``. True when it is fixed (then, in this process, for good:
    ``heap_big_arrays`` moves it)."""
    if n_elements >= MIN_ELEMENTS and _mmap_threshold(MMAP_BYTES):
        _FIXED[:] = [True]
    return bool(_FIXED)


def heap_big_arrays():
    """Before a run: the fixed threshold (``map_big_arrays``), if any, at ``RUN_MMAP_BYTES``,
    and the heap top trimmed past twice that, as the sliding threshold leaves them at its
    ceiling (a fixed threshold keeps glibc's 128 kB trim threshold otherwise: the top of
    the heap would be handed back and faulted in again at every point)."""
    if _FIXED:
        heap_run_arrays()


def heap_run_arrays():
    """Before runs whose whole-array temporaries pass glibc's default mmap threshold (128
    kB: 16 000 unknowns) where the threshold does not slide (a trim threshold set by the
    environment, as Dask's workers have it, ``MALLOC_TRIM_THRESHOLD_``, fixes it: every
    such temporary mapped afresh at every point, 2.2x the CPU time of 4 room chips side by
    side, benchmarks/batch.py): the threshold and the heap top's trim threshold as
    ``heap_big_arrays`` sets them, for the process. True when they were set."""
    return _mmap_threshold(RUN_MMAP_BYTES, 2 * RUN_MMAP_BYTES)


class Trimmer:
    """``tick()`` at each accepted point; trims the heap every ``EVERY`` ticks."""

    def __init__(self, n_unknowns, every=EVERY):
        self.trim = _malloc_trim() if n_unknowns >= MIN_UNKNOWNS else None
        self.every = every
        self.count = 0

    def tick(self):
        if self.trim is None:
            return
        self.count += 1
        if self.count % self.every == 0:
            self.trim(0)
