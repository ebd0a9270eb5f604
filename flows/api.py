"""cnnpath's Python API: what the ``cnnpath`` commands do, as functions (re-exported by cnnpath).

    import cnnpath
    room = cnnpath.load_map("examples/room.png")
    res = cnnpath.solve(room, (45, 37), (5, 5))          # one-wave mode
    res.steps, res.path[:3], res.to_dict()["hardware_time"]["total"]
    fig = cnnpath.plot_path(res)                         # a matplotlib Figure

Maps are given as a file path, a 2-D array or a loaded ``MapData``; cells as (row, col)
pairs (or ``"R,C"`` text). Wrong input raises the project's errors (``CnnpathError`` and its
subclasses ``MapError``, ``NetlistError``, ``SimulationError``) with one-line messages, as the
CLI prints them. Heavy modules (the engine, matplotlib) are imported on first use.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any, Callable, Sequence, Union

import numpy as np

from cnnpath.netlist import maps
from cnnpath.netlist.errors import (ChoiceError, CnnpathError, MapError, NetlistError,
                                    SimulationError)
from cnnpath.netlist.maps import MapData
from cnnpath.netlist.mismatch import Mismatch

# the annotations' types, imported for ``typing.get_type_hints`` (these modules are light;
# matplotlib is not, so its module stands behind a proxy that imports it when asked)
from cnnpath.devices.cell import CellParams
from cnnpath.netlist.model import Circuit

from .grid import CellGrid
from .solve_result import SolveResult

if TYPE_CHECKING:
    import matplotlib.figure as mpl_figure

    import cnnpath.mna.accel as mna_accel
    import cnnpath.mna.rawdata as mna_rawdata
else:
    class _LazyModule:
        """A module imported on its first attribute access (``mpl_figure.Figure``)."""

        def __init__(self, name: str):
            self._name = name

        def __getattr__(self, attr: str) -> Any:
            import importlib

            return getattr(importlib.import_module(self._name), attr)

    mpl_figure = _LazyModule("matplotlib.figure")
    mna_rawdata = _LazyModule("cnnpath.mna.rawdata")  # its package imports the engine
    mna_accel = _LazyModule("cnnpath.mna.accel")


def __getattr__(name: str) -> Any:
    """``RawData``, imported when first asked for (cnnpath.mna's package imports the engine)."""
    if name == "RawData":
        return mna_rawdata.RawData
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

__all__ = [
    "CnnpathError", "MapError", "NetlistError", "SimulationError", "MapData", "Mismatch",
    "SimulationResult", "SolveResult", "ChoiceError", "RawData", "read_raw", "load_map", "example_map", "compile_map", "read_netlist",
    "write_netlist", "simulate", "solve", "speed", "estimate", "plot_path", "plot_paths",
    "plot_frames", "plot_crossings", "animate_wave",
]

PathLike = Union[str, "os.PathLike[str]"]
MapLike = Union[PathLike, np.ndarray, MapData, Sequence[Sequence[float]]]
CellLike = Union[Sequence[int], str]
ParamsLike = Union[PathLike, CellParams, None]
CostLike = Union[PathLike, np.ndarray, Sequence[Sequence[float]]]
MismatchLike = Union[Mismatch, str, None]


# ----------------------------------------------------------------------------- maps

def load_map(source: MapLike, *, threshold: float | None = None,
             k: float | None = None) -> MapData:
    """The obstacle map ``source`` as a ``MapData`` (``free``: bool, ``intensity`` in [0, 1]).

    ``source`` is a file path (any image Pillow reads, .npy, Moving AI .map, ASCII .txt, as
    ``cnnpath`` reads them), ASCII grid text (a string holding a newline: ``.`` free,
    ``# @ T`` blocked), a 2-D array (bool: True = free; numbers: intensities read as a .npy
    file or an image is: uint8 g as g/255 like an 8-bit PNG, uint16 as g/65535, other
    numbers scaled by the maximum when it exceeds 1) or a MapData (returned as is unless
    ``threshold`` or ``k`` is given). Grey levels as ``cnnpath compile`` treats them:
    ``threshold`` binarises there (0 black .. 1 white); ``k`` alone keeps them for the
    couplings; neither binarises a grey map at 0.5 with a ``GreyMapWarning``.
    """
    if isinstance(source, MapData):
        return source if threshold is None and k is None else maps.resolve(source, threshold, k)
    if isinstance(source, (str, os.PathLike)):
        text = os.fspath(source)
        if isinstance(text, str) and "\n" in text:
            if text.lstrip().lower().startswith("type"):
                return maps.resolve(maps.from_movingai(text, "<text>"), threshold, k)
            return maps.resolve(maps.from_ascii(text, "<text>"), threshold, k)
        return maps.load_map(text, threshold, k)
    if not isinstance(source, (np.ndarray, list, tuple)):
        raise MapError(f"cannot use a {type(source).__name__} as a map (give a file path, "
                       "a 2-D array or a MapData)")
    try:
        a = np.asarray(source)
    except ValueError:
        raise MapError("map rows differ in length") from None
    if a.dtype == bool:
        return maps.from_free(a)
    if a.dtype.kind not in "iuf":
        raise MapError(f"a map array must hold bool or numbers, not {a.dtype}")
    return maps.resolve(maps.from_intensity(a), threshold, k)


EXAMPLES = ("room",)


def example_map(name: str = "room") -> MapData:
    """A map shipped with cnnpath: ``"room"``, the 80x80 room of examples/room.png (target
    5,5 in the examples; ``cnnpath demo`` solves it from 45,37)."""
    from importlib import resources

    if name not in EXAMPLES:
        raise MapError(f"no example map {name!r} (choose from {', '.join(EXAMPLES)})")
    with resources.as_file(resources.files("cnnpath.flows") / "data" / f"{name}.png") as p:
        return maps.load_map(p)


# ----------------------------------------------------------------------------- circuits

def compile_map(map: MapLike, target: CellLike, *, params: ParamsLike = None,
                ib: float | None = None, tstop: float | None = None,
                tstep: float | None = None, ron: float | None = None, k: float | None = None,
                stim_amp: float | None = None, stim_width: float | None = None,
                clamp: bool = False, op: bool = False, threshold: float | None = None,
                mismatch: MismatchLike = None, cost: CostLike | None = None,
                neighbours: int = 4, diag_ron: float | None = None, gates: str = "resistor",
                vgate: float | None = None, gate_model: PathLike | None = None,
                corner_bias: float | None = None) -> Circuit:
    """The map's array circuit (a ``netlist.model.Circuit``) with the wave source at ``target``,
    as ``cnnpath compile`` builds it; options left as None take the compiler's defaults
    (docs/compiler.md), ``threshold`` and ``k`` as ``load_map`` reads grey levels,
    ``mismatch`` (a ``Mismatch``, or the CLI's text ``"sigma_j=2%,sigma_g=5%"`` at seed 0)
    draws one chip (docs/mismatch.md), ``cost`` (a cost map:
    a file, or an array of the map's shape in [0, 1]) weights the terrain (docs/terrain.md),
    ``neighbours`` 4 or 8 (diagonal gates of on-resistance ``diag_ron``, docs/diagonal.md),
    ``gates`` ``"resistor"`` or ``"mos"`` (NMOS pass gates driven at ``vgate`` V, their
    ``.model`` card from the file ``gate_model``, docs/mos-gates.md), ``corner_bias`` each
    cell's bias factor per notch, an obstacle corner between two free axis neighbours
    (None: 0.03 with 4 neighbours, resistor gates and the default cell at its 21 uA, else 0;
    0: I_B everywhere; docs/compiler.md).
    ``write_netlist`` gives its SPICE text."""
    from cnnpath.netlist.compile_map import compile_map as compile_array

    from .solve import as_cell

    options = {"ib": ib, "tstop": tstop, "tstep": tstep, "ron": ron, "k": k,
               "stim_amp": stim_amp, "stim_width": stim_width, "diag_ron": diag_ron,
               "corner_bias": corner_bias}
    options = {key: float(v) for key, v in options.items() if v is not None}
    mapdata = load_map(map, threshold=threshold, k=k)
    return compile_array(mapdata, as_cell(target, "target"), params, clamp=bool(clamp),
                         op=bool(op), mismatch=_mismatch(mismatch),
                         cost=_cost(cost, mapdata.shape), neighbours=neighbours, **options,
                         **_gates(gates, vgate, gate_model))


def _mismatch(mismatch: MismatchLike) -> Mismatch | None:
    """A ``Mismatch``, or the CLI's ``--mismatch`` text (``"sigma_j=2%,sigma_g=5%"``, seed
    0), as a ``Mismatch``; CnnpathError for anything else."""
    from cnnpath.netlist.mismatch import parse_mismatch

    if mismatch is None or isinstance(mismatch, Mismatch):
        return mismatch
    if isinstance(mismatch, str):
        return parse_mismatch(mismatch)
    raise CnnpathError(f"mismatch must be a Mismatch or text like 'sigma_j=2%,sigma_g=5%', "
                       f"not a {type(mismatch).__name__}")


def _gates(kind: str, vgate: float | None, model: PathLike | None) -> dict[str, Any]:
    """The compiler keywords of a gate choice (``mos_gates.gate_keywords``)."""
    from cnnpath.netlist.mos_gates import gate_keywords

    return gate_keywords(kind, vgate, model)


def _cost(cost: CostLike | None, shape: tuple) -> Any:
    """A cost map given as a file name or an array, read and checked against ``shape``."""
    from cnnpath.netlist import terrain

    if cost is None:
        return None
    if isinstance(cost, (str, os.PathLike)):
        return terrain.load_cost(cost, shape)
    return terrain.as_cost(cost, shape)


def read_netlist(source: PathLike) -> Circuit:
    """A netlist file, or netlist text (a string holding a newline), as a ``Circuit``."""
    from cnnpath.netlist.reader import read_file, read_text

    if isinstance(source, str) and "\n" in source:
        return read_text(source)
    if not isinstance(source, (str, os.PathLike)):
        raise NetlistError(f"cannot read a netlist from a {type(source).__name__} "
                           "(give a file path or netlist text)")
    return read_file(source)


def write_netlist(circuit: Circuit, path: PathLike | None = None) -> str | None:
    """The SPICE text of ``circuit``; written to ``path`` (atomically) when given, else
    returned."""
    from cnnpath.netlist.writer import write_file, write_text

    if not isinstance(circuit, Circuit):
        raise NetlistError(f"cannot write a {type(circuit).__name__} as a netlist (give a "
                           "Circuit, from compile_map or read_netlist)")
    if path is None:
        return write_text(circuit)
    write_file(circuit, path)
    return None


class SimulationResult:
    """The accepted points of one transient run, in memory.

    ``time`` (P,) s; ``names`` the vectors as ``cnnpath simulate`` names them in its rawfile
    (``time``, ``v(node)``..., ``i(source)``...); ``data`` (P, len(names)) those columns,
    also returned by ``array()``; ``voltages`` node -> (P,) V and ``currents`` voltage source
    -> (P,) A (views into ``data``); ``initial`` the unknowns at t = 0 (UIC values or the
    operating point; like ngspice's rawfile, ``data`` starts at the first step); ``stats``
    the engine's counters.
    """

    def __init__(self, names: list[str], data: np.ndarray, stats: dict,
                 initial: np.ndarray | None = None, title: str = "",
                 source: str = "<simulation>"):
        self.names = list(names)
        self.data = data
        self.initial = np.zeros(len(self.names) - 1) if initial is None else initial
        self.time = data[:, 0]
        self.stats = stats
        self.title = title
        self.source = source
        self.voltages: dict[str, np.ndarray] = {}
        self.currents: dict[str, np.ndarray] = {}
        for k, name in enumerate(self.names[1:], 1):
            kind, inner = name[0], name[2:-1]
            (self.voltages if kind == "v" else self.currents)[inner] = data[:, k]

    def __repr__(self) -> str:
        return (f"<SimulationResult {len(self.time)} points to {self.time[-1]:g} s, "
                f"{len(self.voltages)} nodes>")

    def array(self) -> np.ndarray:
        """``data``: points x vectors, columns named by ``names``."""
        return self.data

    def grid(self) -> CellGrid:
        """The cell voltages ``v(n<r>_<c>)`` of an array circuit as (rows, cols) frames."""
        return CellGrid(self.names, self.data, self.source)

    def crossings(self, level: float | None = None,
                  grid: bool | None = None) -> np.ndarray | dict[str, float]:
        """First upward crossing time (s) of ``level`` (default: the cell model's V_W) by
        every node, linear between points from the state at t = 0 on, as the engine's
        ``crossing_level``: 0 where a node starts above, nan where it never crosses.

        For an array circuit (nodes ``n<r>_<c>`` filling a rectangle, as ``compile_map``
        makes) an (H, W) array; otherwise (or with ``grid=False``) a dict node -> time.
        """
        from .grid import cell_columns, crossings

        if level is None:
            from cnnpath.devices.cell import load_params

            level = load_params().vw
        nodes = list(self.voltages)
        volts = np.column_stack([self.voltages[n] for n in nodes])
        start = self.initial[[self.names.index(f"v({n})") - 1 for n in nodes]]
        cross = crossings(np.concatenate([[0.0], self.time]), np.vstack([start, volts]),
                          float(level))
        cells = cell_columns([f"v({n})" for n in nodes])
        full = cells is not None and bool((cells[1] >= 0).all())
        if grid is None:
            grid = full
        if not grid:
            return {n: float(c) for n, c in zip(nodes, cross)}
        if not full:
            raise NetlistError("the circuit is not a cell array (nodes n<r>_<c> filling a "
                               "rectangle): ask for grid=False", file=self.source)
        return cross[cells[1]]


def simulate(circuit: Circuit | PathLike, *, tstop: float | None = None,
             tstep: float | None = None, uic: bool | None = None,
             max_steps: int | None = None, max_wall: float | None = None,
             progress: Callable[[float, float], Any] | None = None,
             accel: mna_accel.Accel | None = None) -> SimulationResult:
    """Run the transient analysis of ``circuit`` (a Circuit, a netlist path or netlist text),
    as ``cnnpath simulate`` does, keeping every accepted point in memory.

    ``tstop`` / ``tstep`` / ``uic`` replace the netlist's ``.tran`` values (without a
    ``.tran``, ``tstop`` is required, ``tstep`` defaults to tstop/50 and ``uic`` to False);
    ``max_steps`` / ``max_wall`` bound the run (SimulationError past them);
    ``progress(t, tstop)`` after each accepted point. ``accel`` (a ``cnnpath.mna.accel.Accel``)
    sets the accelerations (front, latent rows, compiled kernels) for this run; None: the
    environment's ``CNNPATH_FRONT``, ``CNNPATH_LATENT``, ``CNNPATH_JIT`` (docs/engine.md).
    """
    from cnnpath.mna import Simulator
    from cnnpath.mna.accel import using
    from cnnpath.mna.vectors import all_vectors

    if not isinstance(circuit, Circuit):
        circuit = read_netlist(circuit)
    tr = circuit.tran
    if tr is None and tstop is None:
        raise NetlistError("no .tran analysis in the netlist: give tstop", file=circuit.source)
    tstop = float(tstop if tstop is not None else tr.tstop)
    tstep = float(tstep if tstep is not None else (tr.tstep if tr is not None else tstop / 50))
    if not (tstop > 0 and tstep > 0):
        raise NetlistError(f"tstop and tstep must be positive, got {tstop:g} and {tstep:g}")
    uic = bool(uic if uic is not None else (tr.uic if tr is not None else False))
    tstart = tr.tstart if tr is not None else 0.0
    tmax = tr.tmax if tr is not None else None
    with using(accel):
        sim = Simulator(circuit)
        x0 = sim.initial_state(uic=uic)  # handed over, so it is computed once
        res = sim.tran(tstep, tstop, tstart=tstart, tmax=tmax, uic=uic, max_points=max_steps,
                       max_wall=max_wall, progress=progress, x0=x0)
    vectors = all_vectors(sim)  # the rawfile's vectors, in ngspice's order
    names, _ = vectors.raw_names()
    data = np.empty((len(res.time), len(names)))
    data[:, 0] = res.time
    data[:, 1:] = res.states[:, vectors.columns]
    return SimulationResult(names, data, dict(res.stats), x0[vectors.columns], circuit.title,
                            circuit.source or "<simulation>")


def read_raw(path: PathLike) -> mna_rawdata.RawData:
    """The rawfile at ``path`` (ngspice's or ``cnnpath simulate``'s, binary or ASCII; the
    first plot) as a ``RawData`` (cnnpath.mna.rawdata): ``names``, ``time`` (s), one vector by name
    (``raw["v(n5_5)"]``, ``raw["n5_5"]``, ``raw["i(v1)"]``), ``vectors`` (name -> array),
    ``data`` (points, vectors), and the flags of a run that did not finish: ``partial``
    (the reason cnnpath wrote in the title, else None), ``truncated`` (fewer points than the
    header announces) and ``complete``. CnnpathError when the file is not a rawfile."""
    from cnnpath.mna.rawdata import load_raw

    if not isinstance(path, (str, os.PathLike)):
        raise CnnpathError(f"cannot read a rawfile from a {type(path).__name__} (give a path)")
    return load_raw(path)


# ----------------------------------------------------------------------------- jobs

def _frames(map: MapLike | list[MapLike], threshold: float | None = None,
            k: float | None = None) -> list[MapData]:
    """One map, or a list of maps (hardware mode: frame k for iteration k), grey levels read
    as ``load_map`` reads them."""
    if isinstance(map, list) and map and all(
            isinstance(m, (str, os.PathLike, MapData))
            or (isinstance(m, np.ndarray) and m.ndim == 2) for m in map):
        return [load_map(m, threshold=threshold, k=k) for m in map]
    return [load_map(map, threshold=threshold, k=k)]


def _targets(target: CellLike | list[CellLike]) -> list[CellLike]:
    """One cell, or a list of cells (hardware mode: target k for iteration k)."""
    if isinstance(target, list) and target and all(
            isinstance(t, (tuple, list, str, np.ndarray)) for t in target):
        return list(target)
    return [target]


def solve(map: MapLike | list[MapLike], start: CellLike, target: CellLike | list[CellLike],
          *, mode: str | None = None, reset: str | None = None, params: ParamsLike = None,
          ib: float | None = None, scan_period: float | None = None,
          row_time: float | None = None, max_iterations: int | None = None,
          threshold: float | None = None, k: float | None = None,
          mismatch: MismatchLike = None, cost: CostLike | None = None,
          neighbours: int = 4, diag_ron: float | None = None, diag_delay: float | None = None,
          tie_window: float | None = None,
          gates: str = "resistor", vgate: float | None = None,
          gate_model: PathLike | None = None, corner_bias: float | None = None,
          progress: Callable[[float, float, int], Any] | None = None) -> SolveResult:
    """Find a path from ``start`` to ``target`` with the simulated chip, as ``cnnpath solve``.

    ``mode``: ``"one-wave"`` (every step read from one simulated wave) or ``"hardware"`` (one
    wave per step; there ``map`` may be a list of maps and ``target`` a list of cells, entry k
    for iteration k, the last repeating); None, as ``cnnpath solve``: one-wave for one map and
    one target, hardware when either moves. ``reset``: ``"physical"`` or ``"ideal"`` (default:
    physical in hardware mode, ideal in one-wave mode). ``scan_period`` / ``row_time`` (s)
    default to the controller's. ``threshold``, ``k``: grey levels as ``load_map``;
    ``mismatch``: one chip's device deviations (a ``Mismatch``, or the CLI's text
    ``"sigma_j=2%,sigma_g=5%"`` at seed 0; docs/mismatch.md);
    ``cost``: a cost map as for ``compile_map`` (the result's ``to_dict()`` then has ``cost``
    and ``cost_optimum``, docs/terrain.md).
    ``neighbours``: 4, or 8 with diagonal gates of on-resistance ``diag_ron`` and diagonal
    crossings seen ``diag_delay`` (s) late (None: the defaults, docs/diagonal.md); ``ib``
    None is the cell model's bias, 22 uA with 8 neighbours and the default cell
    (docs/path-quality.md).
    ``tie_window`` (s): neighbours seen this long after the first are ranked by move length
    plus distance to the target (None: 6 ns, 3 ns with 8 neighbours; 0: the first seen wins;
    docs/path-quality.md).
    ``gates``, ``vgate``, ``gate_model``: MOS pass gates as for ``compile_map``;
    ``corner_bias``: the bias per obstacle corner as for ``compile_map``.
    ``progress(done, total, steps)`` after each iteration.

    The result has ``reached``, ``outcome`` (one word, docs/controller.md "Outcomes"; with
    ``spurious_steps``), ``path`` [(r, c), ...], ``steps``, ``iterations`` (their
    count; the records are ``per_iteration``), ``hardware_time``, ``estimate_eq5``, ``bfs_optimum``, ``mode``,
    ``reset``, ``tp``, ``reason``, ``wall_time``, ``map`` (the source), with 8 neighbours
    ``length`` and ``optimum_8``, and ``to_dict()``: the JSON of ``cnnpath solve --json``.
    """
    from .controller import DIAG_DELAY, SCAN_PERIOD, T_ROW, Timing
    from .solve import solve as run_solve

    timing = Timing(t_row=T_ROW if row_time is None else float(row_time),
                    scan_period=SCAN_PERIOD if scan_period is None else float(scan_period),
                    diag_delay=DIAG_DELAY if diag_delay is None else float(diag_delay),
                    tie_window=None if tie_window is None else float(tie_window))
    frames = _frames(map, threshold, k)
    return run_solve(frames, start, _targets(target), mode=mode,
                     params=params, ib=ib,
                     reset=reset, timing=timing, progress=progress,
                     max_iterations=max_iterations, threshold=threshold, k=k,
                     mismatch=_mismatch(mismatch),
                     cost=_cost(cost, frames[0].shape) if frames else None,
                     neighbours=neighbours, diag_ron=diag_ron,
                     gates=_gates(gates, vgate, gate_model) or None,
                     corner_bias=None if corner_bias is None else float(corner_bias))


def speed(ib: float | Sequence[float] = (18e-6, 19e-6, 20e-6, 21e-6, 22e-6, 23e-6), *,
          params: ParamsLike = None, method: str = "trap", tstep: float | None = None,
          reference: bool = False, sweep_g: bool = False) -> dict[str, Any]:
    """The trigger wave's transition time t_p and speed c_p = 1/t_p at each bias ``ib`` (A),
    or with ``sweep_g`` the pinning coupling G_min: the JSON of ``cnnpath speed --json``
    (``VL``, ``VH``, then ``points`` [{ib, tp, cp}] or ``pinning`` [{ib, g_min, r_max}])."""
    from . import speed as measure

    return measure.speed_doc(ib, _params(params), method,
                             measure.TSTEP if tstep is None else float(tstep), reference,
                             sweep_g)


def estimate(steps: int | None = None, array: Sequence[int] | None = None,
             tp: float | None = None, *, ib: float | None = None,
             params: ParamsLike = None) -> dict[str, Any]:
    """The paper's solution time: eq. (5) for a path of ``steps`` steps (``T_S``) or eq. (6)
    for an ``array`` = (rows, cols) (``T_S_max``), in s, at ``tp`` (default: the cell model's
    t_p at ``ib``); the JSON of ``cnnpath estimate --json``."""
    from .estimate import estimate_doc

    return estimate_doc(steps, array, tp, ib, _params(params) if params is not None else None)


def _params(params: ParamsLike) -> CellParams:
    from cnnpath.devices.cell import load_params

    return params if isinstance(params, CellParams) else load_params(params)


# ----------------------------------------------------------------------------- figures

def plot_path(result: SolveResult, map: MapLike | None = None, *,
              cost: CostLike | None = None, title: str | None = None) -> mpl_figure.Figure:
    """The figure ``cnnpath solve --png`` writes: the map, the start (R.pt.), the target
    (T.pt.) and one arrow per step, titled with the map's name and the step count (or
    ``title``); ``map`` defaults to the one the solve ran on; ``cost`` (as for ``solve``) colours the free cells by their cost, as
    ``cnnpath solve --cost ... --png`` does."""
    from .pathplot import path_figure

    mapdata = result.mapdata if map is None else load_map(map)
    values = None if cost is None else _cost(cost, mapdata.shape).values
    fig = path_figure(mapdata, result.path, result.target,
                      f"{result.steps} steps ({result.mode} mode)", values)
    if title is not None:  # a title given replaces the map's name and the step count
        fig.axes[0].set_title(title, fontsize=10)
    return fig


def plot_paths(results: Sequence[SolveResult], *,
               title: str | None = None) -> mpl_figure.Figure:
    """The figure of ``cnnpath plot paths``: several solves' paths to one target on one map
    (the first result's), each start labelled with its step count."""
    from .plots import paths_figure

    if not results:
        raise CnnpathError("no solve results given")
    first = results[0]
    paths = [(r.path[0], list(r.path) if r.reached else [], r.steps) for r in results]
    return paths_figure(first.mapdata.intensity, first.target, paths, title=title)


def plot_frames(result: SimulationResult | PathLike, map: MapLike | None = None, *,
                times: Sequence[float] | None = None, n: int = 8, cols: int | None = None,
                title: str | None = None) -> mpl_figure.Figure:
    """The figure of ``cnnpath plot frames``: the cell voltages of an array run (a
    SimulationResult or a rawfile path) as grey frames at ``times`` (s; default ``n`` evenly
    spaced times ending at the last point); ``map`` draws the obstacle outline."""
    from .grid import GridRaw
    from .plots import frame_times, frames_figure

    grid = result.grid() if isinstance(result, SimulationResult) else GridRaw(result)
    free = None if map is None else load_map(map).free
    ts = frame_times(grid.tstop, None if times is None else [float(t) for t in times], n=n)
    return frames_figure(grid, ts, free=free, cols=cols, title=title)


def plot_crossings(crossings: SimulationResult | np.ndarray, map: MapLike | None = None, *,
                   level: float | None = None, title: str | None = None) -> mpl_figure.Figure:
    """Each cell's first crossing time of ``level`` (an (H, W) array, or taken from an array
    run's SimulationResult) as a colour image in ns, cells never crossed left blank;
    ``map`` draws the obstacle outline."""
    from .plots import crossings_figure

    if isinstance(crossings, SimulationResult):
        crossings = crossings.crossings(level, grid=True)
    cross = np.asarray(crossings, dtype=float)
    if cross.ndim != 2:
        raise CnnpathError(f"crossings must be an (H, W) array, got shape {cross.shape}")
    free = None
    if map is not None:
        free = load_map(map).free
        if free.shape != cross.shape:
            raise MapError(f"map is {free.shape[0]}x{free.shape[1]}, the crossings "
                           f"{cross.shape[0]}x{cross.shape[1]}")
    return crossings_figure(cross, free=free, title=title)


def animate_wave(run: SimulationResult | PathLike, map: MapLike | None = None, *,
                 every: float | None = None, frame_ms: int = 80,
                 path: PathLike | None = None) -> bytes:
    """The animated GIF of ``cnnpath animate wave RAWFILE``: an array run (a SimulationResult
    or a rawfile path) from t = 0, one frame every ``every`` s (default: 60 frames), each
    shown ``frame_ms`` ms; ``map`` draws the obstacle outline. Returns the GIF's bytes
    (``IPython.display.Image(data=...)`` shows them) and writes them to ``path`` if given."""
    from .animate import grid_gif
    from .grid import GridRaw

    grid = run.grid() if isinstance(run, SimulationResult) else GridRaw(run)
    free = None if map is None else load_map(map).free
    gif = grid_gif(grid, free, every, int(frame_ms))
    return gif.gif() if path is None else gif.write(path)
