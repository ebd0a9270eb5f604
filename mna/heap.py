"""Give the heap's free pages back to the system during a long run of a big array.

A run of a big array allocates and frees many arrays of a few MB (NumPy temporaries of the
live rows and of whole-array passes). glibc keeps freed pages of its heap mapped, so the
process's resident set grows past what it holds (200 MB more after the first 20 points of
a 1000 x 1000 one-wave solve). ``Trimmer`` calls glibc's ``malloc_trim(0)``, which returns
them, every ``EVERY`` accepted points of a system of at least ``MIN_UNKNOWNS`` unknowns.
It changes no number: only where the freed memory sits. Elsewhere than glibc (or below the
size) it does nothing.
"""

EVERY = 256  # accepted points between trims (one costs about 20 ms on a 1000 x 1000 array)
MIN_UNKNOWNS = 250_000  # smaller systems: the heap stays small, nothing to give back
_TRIM = []  # [malloc_trim or None], loaded on first use


def _malloc_trim():
    """glibc's ``malloc_trim``, or None (ctypes is imported here: only big runs need it)."""
    if not _TRIM:
        import ctypes
        import ctypes.util

        fn = None
        try:
            name = ctypes.util.find_library("c")
            lib = ctypes.CDLL(name) if name else None
            fn = getattr(lib, "malloc_trim", None)
            if fn is not None:
                fn.argtypes, fn.restype = [ctypes.c_size_t], ctypes.c_int
        except OSError:
            fn = None
        _TRIM.append(fn)
    return _TRIM[0]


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
