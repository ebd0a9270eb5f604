"""CPU time spent loading libraries on first use, apart from the computation that needed them.

The engine imports SciPy's compiled modules, numba and its kernels only when a run first
needs them (docs/engine.md, "Start-up"), so that time falls inside the run. ``counted(kind)``
around such an import adds the CPU time of the calling thread (``time.thread_time``: not the
rawfile writer's) to ``CPU[kind]``: ``"import"`` for a library's modules, ``"jit"`` for
numba's import and for loading (or compiling) its machine code. ``numba()`` imports numba
under ``"jit"`` and from then counts every acquisition of numba's compiler lock, inside which
numba loads a cached kernel's machine code or compiles it at the kernel's first call with new
argument types. Nested counts add once, to the outermost kind; each thread counts its own.
``snapshot()`` is the totals so far; a caller subtracts two snapshots to get what a stretch of
work spent loading.
"""

import contextlib
import threading
import time

CPU = {"import": 0.0, "jit": 0.0}  # thread CPU seconds spent loading, by kind
_local = threading.local()  # per thread: its outermost count's start, its depth in numba's lock
_watching = []  # numba's lock listener once installed


@contextlib.contextmanager
def counted(kind):
    """Add the calling thread's CPU time inside the block to ``CPU[kind]`` (once, when
    blocks nest: to the outermost)."""
    outer = _start()
    try:
        yield
    finally:
        _stop(kind, outer)


def _start():
    """Open a count in this thread; True when it is the outermost (the one that adds)."""
    if getattr(_local, "start", None) is not None:
        return False
    _local.start = time.thread_time()
    return True


def _stop(kind, outer):
    if outer:
        CPU[kind] += time.thread_time() - _local.start
        _local.start = None


def snapshot():
    """The totals so far, ``{kind: CPU seconds}`` (a copy)."""
    return dict(CPU)


def since(before):
    """``{kind: CPU seconds}`` spent loading since ``before`` (a ``snapshot()``)."""
    return {k: v - before.get(k, 0.0) for k, v in CPU.items()}


def numba():
    """numba, imported under ``counted("jit")``, with its compiles and cache loads counted as
    ``"jit"`` from then on; raises ImportError when numba is not installed."""
    with counted("jit"):
        import numba as nb

        if not _watching:
            _watching.append(_lock_listener())
    return nb


def _lock_listener():
    """A listener counting the time numba holds its (reentrant) compiler lock as ``"jit"``."""
    from numba.core import event

    class Lock(event.Listener):  # the events come from the thread taking the lock
        def on_start(self, ev):
            depth = getattr(_local, "depth", 0) + 1
            _local.depth = depth
            if depth == 1:
                _local.outer = _start()

        def on_end(self, ev):
            _local.depth -= 1
            if _local.depth == 0:
                _stop("jit", _local.outer)

    listener = Lock()
    event.register("numba:compiler_lock", listener)
    return listener
