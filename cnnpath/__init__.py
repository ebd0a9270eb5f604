"""cnnpath: circuit-level simulation of the excitable single-layer CNN path solver.

The subpackages are the repository's top-level folders, installed under this name:
``cnnpath.netlist`` (text and data), ``cnnpath.devices`` (device groups), ``cnnpath.mna``
(the transient engine) and ``cnnpath.flows`` (the controller, jobs and CLI).

The Python API (``cnnpath.load_map``, ``solve``, ``compile_map``, ``simulate``, ``read_raw``,
``plot_path``, ...; docs/api.md) lives in ``cnnpath.flows.api``; its names are loaded on first use, so
``import cnnpath`` stays cheap.
"""

from pathlib import Path as _Path
from typing import TYPE_CHECKING

from .version import __version__  # noqa: F401 (defined below every layer)

# In a source checkout (not installed, or installed in editable mode) the subpackages are
# the folders beside this one; an installed wheel has them inside this folder.
_root = _Path(__file__).resolve().parent.parent
if (_root / "pyproject.toml").is_file() and (_root / "mna" / "__init__.py").is_file():
    __path__.append(str(_root))  # noqa: F821 (a package's own __path__)
del _Path, _root

__all__ = [
    "CnnpathError", "MapError", "NetlistError", "SimulationError", "MapData", "Mismatch",
    "SimulationResult", "SolveResult", "ChoiceError", "RawData", "read_raw", "load_map", "example_map", "compile_map", "read_netlist",
    "write_netlist", "simulate", "solve", "speed", "estimate", "plot_path", "plot_paths",
    "plot_frames", "plot_crossings", "animate_wave",
]

if TYPE_CHECKING:
    from .flows.api import (ChoiceError, CnnpathError, MapData, MapError,  # noqa: F401
                            Mismatch, NetlistError, SimulationError, SimulationResult,
                            SolveResult, animate_wave, compile_map, estimate, example_map,
                            load_map, plot_crossings, plot_frames, plot_path, plot_paths,
                            read_netlist, read_raw, simulate, solve, speed, write_netlist)
    from .mna.rawdata import RawData  # noqa: F401


def __getattr__(name):
    """Load the API's names from ``cnnpath.flows.api`` when first asked for."""
    if name in __all__:
        from .flows import api

        value = getattr(api, name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'cnnpath' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
