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
import sys

from cnnpath.netlist import loadclock

_LOADED = {}


def load(name):
    """The extension module ``name`` (e.g. ``scipy.sparse._sparsetools``): the imported one
    when its package is loaded already, else loaded from its file alone."""
    got = _LOADED.get(name)
    if got is None:
        with loadclock.counted("import"):
            got = _LOADED[name] = sys.modules.get(name) or loadclock.from_file(name) or \
                importlib.import_module(name)
    return got


def imported(name):
    """The module ``name`` (``import_module``), its first import counted as ``"import"``."""
    got = sys.modules.get(name)
    if got is None:
        with loadclock.counted("import"):
            got = importlib.import_module(name)
    return got
