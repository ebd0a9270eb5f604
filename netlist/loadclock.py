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
work spent loading. ``from_file(name)`` loads one compiled module of a package without the
package's ``__init__`` (``mna.scipy_ext``, and numba's BLAS check in ``numba()``).
"""

import contextlib
import importlib
import importlib.machinery
import importlib.util
import os
import sys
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
    ``"jit"`` from then on; raises ImportError when numba is not installed.

    The first compile or cache load of a process imports numba's array implementations,
    whose BLAS check (``numba.np.arraymath``) imports ``scipy.linalg.cython_blas`` and so the
    whole of ``scipy.linalg`` (about 0.2 s of CPU here, of the 0.7 s numba took to start)
    though no kernel of the engine calls BLAS. ``_array_support`` imports that module first with
    ``cython_blas`` taken from its file alone (``from_file``): the same check passes."""
    with counted("jit"):
        import numba as nb

        if not _watching:
            _array_support()
            _watching.append(_lock_listener())
    return nb


BLAS = "scipy.linalg.cython_blas"  # what numba's BLAS check imports


def _array_support():
    """Import ``numba.np.arraymath`` with ``BLAS`` in ``sys.modules`` loaded from its file,
    unless ``scipy.linalg`` is imported already; the entry is removed again, so a later
    ``import scipy.linalg`` runs as usual (the extension's module object is reused)."""
    if "scipy.linalg" in sys.modules or "numba.np.arraymath" in sys.modules:
        return
    blas = from_file(BLAS)
    if blas is not None:
        sys.modules[BLAS] = blas
    try:
        import numba.np.arraymath  # noqa: F401
    finally:
        if blas is not None and sys.modules.get(BLAS) is blas:
            del sys.modules[BLAS]


def from_file(name):
    """The extension module ``name`` (``package.sub.module``) loaded from its package's folder
    without running the ``__init__`` of its packages (not entered in ``sys.modules``); None
    when it is not found there or does not load."""
    top, *sub = name.split(".")
    try:
        spec = importlib.util.find_spec(top)  # a top-level name: nothing is imported
    except (ImportError, ValueError):
        return None
    if spec is None or not spec.submodule_search_locations:
        return None
    for root in spec.submodule_search_locations:
        for suffix in importlib.machinery.EXTENSION_SUFFIXES:
            path = os.path.join(root, *sub[:-1], sub[-1] + suffix)
            if os.path.isfile(path):
                try:
                    ext = importlib.util.spec_from_file_location(name, path)
                    module = importlib.util.module_from_spec(ext)
                    ext.loader.exec_module(module)
                    return module
                except ImportError:
                    return None
    return None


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
