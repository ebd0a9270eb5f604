"""SciPy's compiled kernels without their packages' imports.

``import scipy.sparse`` or ``import scipy.linalg`` costs about 0.3 s of CPU (SciPy's array-API
layer loads numpy.testing, ``numpy.ma``, ``numpy.random`` ...), several times a small
circuit's whole run. The engine calls only a few compiled functions of theirs on a small
circuit (``csr_matvec``, ``dia_matvec``, LAPACK's ``dgetrf``, ``dgetrs`` and ``dgecon``);
``load`` takes the extension module holding them straight from SciPy's folder (a few ms): the
same functions, the same numbers. Where that fails (another SciPy layout) the package is
imported as usual. The time of either, and of a package that ``imported`` imports, counts as
``netlist.loadclock``'s ``"import"``: the engine's statistics keep it apart.
"""

import importlib
import importlib.machinery
import importlib.util
import os
import sys

from cnnpath.netlist import loadclock

_LOADED = {}


def load(name):
    """The extension module ``name`` (e.g. ``scipy.sparse._sparsetools``): the imported one
    when its package is loaded already, else loaded from its file alone."""
    got = _LOADED.get(name)
    if got is None:
        with loadclock.counted("import"):
            got = _LOADED[name] = sys.modules.get(name) or _from_file(name) or \
                importlib.import_module(name)
    return got


def imported(name):
    """The module ``name`` (``import_module``), its first import counted as ``"import"``."""
    got = sys.modules.get(name)
    if got is None:
        with loadclock.counted("import"):
            got = importlib.import_module(name)
    return got


def _from_file(name):
    """The extension module ``name`` loaded from SciPy's folder without running the
    ``__init__`` of its packages; None when it is not found there or does not load."""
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
