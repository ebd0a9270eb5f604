"""cnnpath: circuit-level simulation of the excitable single-layer CNN path solver.

The subpackages are the repository's top-level folders, installed under this name:
``cnnpath.netlist`` (text and data), ``cnnpath.devices`` (device groups), ``cnnpath.mna``
(the transient engine) and ``cnnpath.flows`` (the controller, jobs and CLI).
"""

from pathlib import Path as _Path

# In a source checkout (not installed, or installed in editable mode) the subpackages are
# the folders beside this one; an installed wheel has them inside this folder.
_root = _Path(__file__).resolve().parent.parent
if (_root / "pyproject.toml").is_file() and (_root / "mna" / "__init__.py").is_file():
    __path__.append(str(_root))  # noqa: F821 (a package's own __path__)
del _Path, _root

__version__ = "0.1.0"
