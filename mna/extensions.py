"""SciPy's compiled LU modules (SuperLU's ``_superlu``, LAPACK's ``_flapack``) loaded without
their packages, whose first import costs far more than the module the engine calls."""

import importlib
import importlib.machinery
import importlib.util
import os
import sys

_COMPILED = {}  # name -> module loaded by ``compiled_module``


def compiled_module(name):
    """SciPy's compiled module ``name`` (``scipy.linalg._flapack``, say) without its package.

    ``scipy.sparse.linalg`` and ``scipy.linalg`` import nearly all of their subpackages when
    first imported (about 0.1 s of CPU each here, a third of a small RC circuit's engine
    time), where the extension the LU needs loads in a few ms: it is loaded from its file by
    importlib's own loader. It is not left in ``sys.modules``, so a later import of the
    package loads it the usual way (the same compiled functions and types). A module
    already imported is taken as it is; one whose file is not where its name says (another
    SciPy layout) is imported the usual way."""
    module = sys.modules.get(name) or _COMPILED.get(name)
    if module is None:
        module = _COMPILED[name] = _load_compiled(name)
    return module


def _load_compiled(name):
    import scipy

    *parts, leaf = name.split(".")[1:]
    folder = os.path.join(os.path.dirname(scipy.__file__), *parts)
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        path = os.path.join(folder, leaf + suffix)
        if os.path.isfile(path):
            loader = importlib.machinery.ExtensionFileLoader(name, path)
            spec = importlib.util.spec_from_file_location(name, path, loader=loader)
            try:
                module = importlib.util.module_from_spec(spec)
                loader.exec_module(module)
            except ImportError:
                break
            if sys.modules.get(name) is module:
                del sys.modules[name]
            return module
    return importlib.import_module(name)
