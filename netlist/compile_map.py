"""Compile an obstacle map into the chip's array circuit: in memory or as a streamed netlist.

One cell per pixel, node ``n<r>_<c>``, instance ``x<r>_<c>`` of ``.subckt cell n`` holding
C_I (``ci n 0 {ci}``), the gated bias (``ib 0 n {ib}``, current into the node) and the sink
``bj n 0 I={J(V(n))}`` written as the closed abs() sum of the cell's PWL law. 4-neighbours
are joined by pass gates (``netlist/couplings.py``); with ``neighbours=8`` so are diagonal
neighbours (``rd``/``ra``, resistance ``diag_ron`` when their 2x2 block is all free). The
target cell gets a current pulse ``istim`` (or, with ``clamp``, a voltage source ``vclamp``
at V_H through ``rclamp``).

``compile_map`` returns the flat ``Circuit`` (element names as ``flatten`` gives them:
``c.x3_4.ci``, ``i.x3_4.ib``, ``b.x3_4.bj``); ``write_map_netlist`` writes the same circuit
as SPICE text row by row without building it, so a 10^6-cell map costs a few arrays.
See docs/compiler.md for every default and why.
"""

import functools
import re
from dataclasses import dataclass, replace

import numpy as np

from cnnpath.devices.cell import CellParams, load_params
from cnnpath.devices.chain import reference_tp

from . import mos_gates
from .blocks import Block, GridNames, NodeValues
from .couplings import (DIAG_RON, K_OPEN, R_ON, bfs_distances, diagonal_resistances,
                        gate_resistances, mirror_conductance, with_mirror)
from .corners import CORNER_BIAS_4, bias_scale
from .doors import DOOR_GAIN_8, combined_scale, door_scale
from .errors import CnnpathError, MapError
from .limits import check_memory, map_bytes
from .maps import resolve
from .mismatch import KEYS as MISMATCH_KEYS
from .mismatch import Mismatch
from .model import GROUND, Circuit, Element, Pulse, Tran
from .templates import law_expr, scaled_law  # noqa: F401 (law_expr: the compiler's names)
from .terrain import COST_ALPHA, Terrain, max_factor, resolve_terrain
from .units import format_value, value_text

# Defaults; docs/compiler.md shows the measurements behind them.
STIM_AMP = 400e-6  # A
STIM_WIDTH = 200e-9  # s, pulse top
STIM_DELAY = 1e-9  # s
STIM_EDGE = 1e-9  # s, rise and fall
R_CLAMP = 1e3  # Ohm
TSTEP = 1e-9  # s
TSTOP_MARGIN = 1.5  # default TSTOP: this many t_p per BFS step of the eccentricity ...
TSTOP_EXTRA = 10  # ... plus this many steps (the front starts slower in 2D)
TSTOP_GRAIN = 100e-9  # s, the default TSTOP is rounded up to this
IC_PER_LINE = 8
# default bias with 8 neighbours and the default cell: at 21 uA fronts stop in one-cell doors
# (docs/path-quality.md, "The 8-neighbour operating point")
IB_8 = 22e-6  # A


@dataclass(frozen=True)
class CompileSpec:
    """Everything that determines the emitted circuit, SI units, defaults resolved."""

    target: tuple
    params: CellParams
    params_file: str
    ib: float
    vl: float
    vh: float
    ron: float = R_ON
    k: float = K_OPEN
    stim_amp: float = STIM_AMP
    stim_width: float = STIM_WIDTH
    stim_delay: float = STIM_DELAY
    stim_edge: float = STIM_EDGE
    clamp: bool = False
    op: bool = False
    tstep: float = TSTEP
    tstop: float = 0.0
    eccentricity: int = 0
    mismatch: Mismatch | None = None  # None or all sigmas 0: the nominal chip
    terrain: Terrain | None = None  # a cost map's cell capacitance factors (netlist/terrain.py)
    neighbours: int = 4  # 8: diagonal pass gates too
    diag_ron: float = DIAG_RON
    door_gain: float = 1.0  # on-conductance factor of the axis gates through doors (doors.py)
    corner_bias: float = 0.0  # bias factor per notch of a cell (corners.py); 0: I_B everywhere
    gates: str = "resistor"  # or "mos": NMOS pass gates (netlist/mos_gates.py)
    vgate: float = mos_gates.DEFAULT_VGATE  # V, an open MOS gate's drive
    gate_model: object = None  # the MOS gates' MosModel; None: mos_gates.DEFAULT_CARD
    lines: str = "shared"  # MOS program lines: "shared" (gon, goff) or "gate" (one per gate)

    @property
    def mismatched(self):
        return self.mismatch is not None and not self.mismatch.nominal

    def cells(self, free):
        """The chip's ``CellArrays`` for the programmed map ``free`` ((H, W) bool: the
        corner bias reads it; nominal values broadcast when every cell has them)."""
        return CellArrays.of(self, free)

    @property
    def pulse(self):
        """The stimulus wave (a single pulse; PER 0 = TSTOP as in ngspice)."""
        return Pulse(0.0, self.stim_amp, self.stim_delay, self.stim_edge, self.stim_edge,
                     self.stim_width, 0.0)


@dataclass(frozen=True, eq=False)
class CellArrays:
    """Per-cell bias ``ib``, stable states ``vl``, ``vh``, law scale and shift (H, W), the
    pass gates' on-conductance factors ``gate_scale`` ((H, W-1), (H-1, W)) or None,
    ``diag_scale`` ((H-1, W-1) twice) for the diagonal gates of 8 neighbours, or None, and the
    cells' capacitance factors ``c_scale`` (H, W) of a cost map, or None. ``bias_scale``
    (H, W) holds the corner bias's factors of the programmed map (netlist/corners.py), or None;
    a mismatch draw multiplies the bias it gives.

    A mismatch draw may leave a cell with one equilibrium only (``CellParams.rest_states_of``);
    it is simulated all the same. ``vl`` is each cell's armed state: V_L, or for a cell with
    no low state (``self_firing``: alone, it would switch by itself) the voltage of its law's
    peak, where that state vanished (its coupled neighbours may hold it there or not: the
    simulation decides); ``vh`` of a cell with no high state is its V_L. Without mismatch and
    corner bias (``uniform``) the five per-cell arrays are read-only broadcast views of one
    value each; with the corner bias alone the bias and states are per cell."""

    ib: np.ndarray
    vl: np.ndarray
    vh: np.ndarray
    j_scale: np.ndarray
    v_shift: np.ndarray
    gate_scale: tuple | None
    diag_scale: tuple | None = None
    c_scale: np.ndarray | None = None
    self_firing: np.ndarray | None = None  # (H, W) bool: no low state; None: no such cell
    bias_scale: np.ndarray | None = None  # (H, W) corner bias factors; None: I_B everywhere
    uniform: bool = False  # every cell the nominal one (broadcast views)

    @classmethod
    def of(cls, spec, free):
        shape = np.shape(free)
        cap = None if spec.terrain is None else spec.terrain.factor
        corner = bias_scale(free, spec.corner_bias)
        # one value for every cell: a read-only broadcast view, no array per cell
        full = lambda v: np.broadcast_to(np.asarray(v), shape)  # noqa: E731
        if not spec.mismatched and corner is None:
            return cls(full(spec.ib), full(spec.vl), full(spec.vh), full(1.0), full(0.0), None,
                       c_scale=cap, uniform=True)
        if not spec.mismatched:
            ib = spec.ib * corner
            vl, vh = spec.params.stable_states_of(ib)
            return cls(ib, vl, vh, full(1.0), full(0.0), None, c_scale=cap, bias_scale=corner)
        d = spec.mismatch.draw(shape)
        ib = spec.ib * d.ib_scale * (1.0 if corner is None else corner)
        vl, vh = spec.params.rest_states_of(ib, d.j_scale, d.v_shift)
        fires = np.isnan(vl)
        vl = np.where(fires, spec.params.peak[0] + d.v_shift, vl)
        vh = np.where(np.isnan(vh), vl, vh)
        diag = spec.mismatch.draw_diagonal(shape) if spec.neighbours == 8 else None
        return cls(ib, vl, vh, d.j_scale, d.v_shift, (d.gh_scale, d.gv_scale), diag, cap,
                   fires if fires.any() else None, corner)

    @property
    def capacitance_factor(self):
        """The cells' capacitance factors (H, W): ``c_scale``, or ones."""
        return np.ones(self.ib.shape) if self.c_scale is None else self.c_scale

    def terms(self, nominal, r, c):
        """The law of cell (r, c), J_i(v) = s J(v - d), from the nominal ``law_terms``."""
        return scaled_law(nominal, float(self.j_scale[r, c]), float(self.v_shift[r, c]))


def check_target(mapdata, target):
    """Raise MapError unless ``target`` (r, c) is a free cell inside the map."""
    r, c = target
    h, w = mapdata.shape
    if not (0 <= r < h and 0 <= c < w):
        raise MapError(f"target {r},{c} is outside the {h}x{w} array", file=mapdata.source)
    if not mapdata.free[r, c]:
        raise MapError(f"target {r},{c} is on an obstacle", file=mapdata.source)


def default_ib(params, neighbours):
    """The bias when none is given: ``IB_8`` with 8 neighbours and the default cell
    (``params`` None); None (the cell model's) otherwise."""
    return IB_8 if neighbours == 8 and params is None else None


def default_door_gain(neighbours, gates="resistor"):
    """The door gain when none is given: ``DOOR_GAIN_8`` with 8 neighbours and resistor
    gates, 1 (no correction) otherwise."""
    return DOOR_GAIN_8 if neighbours == 8 and gates == "resistor" else 1.0


def default_corner_bias(neighbours, gates="resistor", params=None, ib=None):
    """The corner bias when none is given: ``CORNER_BIAS_4`` with 4 neighbours, resistor
    gates and the default cell (``params`` None) at its own bias (``ib`` None or that bias:
    where it was chosen; near J_P a corner cell biased higher has no low state), 0 (no
    correction) otherwise."""
    if neighbours != 4 or gates != "resistor" or params is not None:
        return 0.0
    return CORNER_BIAS_4 if ib is None or float(ib) == load_params().ib else 0.0


def make_spec(mapdata, target, params=None, ib=None, tstop=None, cost=None,
              cost_alpha=COST_ALPHA, door_gain=None, corner_bias=None, **kw):
    """Validate the target and resolve defaults (``params`` a path, a CellParams or None;
    ``k=None`` is the default k; ``cost`` a cost map, ``terrain.as_cost``; ``door_gain``
    None: ``default_door_gain``; ``corner_bias`` None: ``default_corner_bias``).

    The default TSTOP is the end of the stimulus plus TSTOP_MARGIN * t_p per BFS step for
    the target's eccentricity over free cells plus TSTOP_EXTRA steps, rounded up to
    TSTOP_GRAIN; t_p is the cell model's transition time at ``ib`` (``estimate_tp``), times
    the largest travel-time factor of a cost map.
    """
    target = (int(target[0]), int(target[1]))
    check_target(mapdata, target)
    if "k" in kw and kw["k"] is None:
        del kw["k"]
    if isinstance(params, CellParams):
        p, pfile = params, "<given>"
    else:
        p = load_params(params)
        pfile = str(params) if params is not None else "devices/cell_params.json (default)"
    if ib is None:
        ib = default_ib(params, kw.get("neighbours", 4))
    ib = p.ib if ib is None else float(ib)
    vl, vh = p.stable_states(ib)
    if "neighbours" in kw:
        kw["neighbours"] = check_neighbours(kw["neighbours"])
    for name in ("ron", "diag_ron", "stim_amp", "stim_width", "tstep"):
        if name in kw and not kw[name] > 0:
            raise MapError(f"{name} must be positive, got {kw[name]:g}")
    if "k" in kw and not kw["k"] >= 0:
        raise MapError(f"k must not be negative, got {kw['k']:g}")
    gates = kw.get("gates", "resistor")
    if door_gain is None:
        door_gain = default_door_gain(kw.get("neighbours", 4), gates)
    if not door_gain > 0:
        raise MapError(f"door gain must be positive, got {door_gain:g}")
    if door_gain != 1 and gates != "resistor":
        raise MapError("a door gain applies to resistor gates only")
    if corner_bias is None:
        corner_bias = default_corner_bias(kw.get("neighbours", 4), gates, params, ib)
    check_corner_bias(p, ib, corner_bias, mapdata.free)
    ecc = int(bfs_distances(mapdata.free, target).max())
    spec = CompileSpec(target, p, pfile, ib, vl, vh, eccentricity=ecc,
                       door_gain=float(door_gain), corner_bias=float(corner_bias), **kw)
    if spec.gates != "resistor":
        mos_gates.check_spec(spec)
    if cost is not None:
        spec = replace(spec, terrain=resolve_terrain(cost, mapdata.shape, cost_alpha))
    if tstop is None:
        end = spec.stim_delay + 2 * spec.stim_edge + spec.stim_width
        run = (TSTOP_MARGIN * estimate_tp(p, ib) * max_factor(spec.terrain)
               * (ecc + TSTOP_EXTRA))
        grains = np.ceil((end + run) / TSTOP_GRAIN - 1e-9)
        tstop = float(f"{grains * TSTOP_GRAIN:.12g}")  # 5e-06, not 4.9999999999999996e-06
    if not tstop > spec.tstep:
        raise MapError(f"tstop ({tstop:g} s) must exceed tstep ({spec.tstep:g} s)")
    return replace(spec, tstop=float(tstop))


def check_corner_bias(params, ib, factor, free):
    """MapError unless ``factor`` is at least 0 and every cell of ``free`` stays bistable at
    its corner bias."""
    if not factor >= 0:
        raise MapError(f"corner bias must not be negative, got {factor:g}")
    scale = bias_scale(free, factor)
    if scale is not None and len(params.equilibria(ib * scale.max())) != 3:
        raise MapError(f"a cell with {int(round((scale.max() - 1) / factor))} notches is not "
                       f"bistable at the corner bias {factor:g} (I_B = {ib * scale.max():.4g} A); "
                       "give a smaller corner bias, or 0")


def check_neighbours(n):
    """``n`` as 4 or 8 (the couplings of a cell); MapError for anything else."""
    if isinstance(n, (bool, np.bool_)) or n not in (4, 8):
        raise MapError(f"neighbours must be 4 or 8, got {n!r}")
    return int(n)


@functools.lru_cache(maxsize=64)
def estimate_tp(params, ib):
    """Transition time per cell (s) of a straight front at bias ``ib`` (coarse 1D chain);
    the same numbers give the same answer, so it is computed once per (params, ib).

    Raise CnnpathError when no wave travels at that bias (then TSTOP must be given).
    """
    tp = float(reference_tp([params], [ib], n_cells=20, first=6, last=14, h=1e-9)[0, 0])
    if not np.isfinite(tp):
        raise CnnpathError(f"no trigger wave travels at I_B = {ib:g} A with this cell model; "
                           "give tstop explicitly")
    return tp


# ----------------------------------------------------------------------------- cell law

def law_terms(params):
    """(a, b, ((c_k, v_k), ...)) of J(v) = a + b v + sum c_k |v - v_k|."""
    a, b, terms = params.table.abs_sum()
    return float(a), float(b), tuple((float(c), float(v)) for c, v in terms)


def law_text(params, node="n", names=None):
    """The cell current J(V(node)) as SPICE expression text (closed abs() sum): the law's
    numbers, or with ``names`` (``law_names``) the parameters holding them."""
    a, b, terms = law_terms(params) if names is None else names
    num = format_value if names is None else str
    v = f"V({node})"
    parts = [f"{num(a)} + {num(b)}*{v}"]
    parts += [f" + {num(c)}*abs({v}-{num(x)})" for c, x in terms]
    return "".join(parts)


def law_names(params):
    """Subcircuit parameter names of a per-cell law: ("a", "b", (("c1", "x1"), ...))."""
    return ("a", "b", tuple((f"c{k}", f"x{k}") for k in range(1, len(law_terms(params)[2]) + 1)))


def _law_values(names, terms):
    """``name=value`` text of a law's numbers under ``law_names``."""
    (na, nb, nt), (a, b, t) = names, terms
    pairs = [(na, a), (nb, b)] + [p for (nc, nx), (c, x) in zip(nt, t) for p in ((nc, c), (nx, x))]
    return " ".join(f"{k}={format_value(v)}" for k, v in pairs)


# ----------------------------------------------------------------------------- in memory

def compile_map(mapdata, target, params=None, threshold=None, k=None, **kw):
    """The flat array circuit for ``mapdata`` as a ``Circuit`` (keywords as ``make_spec``).

    ``threshold`` and ``k`` choose how grey levels are treated (``maps.resolve``)."""
    mapdata = resolve(mapdata, threshold, k)
    return compile_circuit(mapdata, make_spec(mapdata, target, params, k=k, **kw))


def compile_circuit(mapdata, spec):
    """The flat array circuit for ``mapdata`` under a resolved ``CompileSpec``, its cells
    and pass gates held in arrays (``Circuit.blocks``; ``Circuit.expanded`` writes them out).

    Node k of ``block_nodes`` is cell (k // W, k % W); element names and order are those of
    the flattened netlist."""
    h, w = mapdata.shape
    check_memory(map_bytes(mapdata.shape), f"the {h}x{w} array circuit")
    cells = spec.cells(mapdata.free)
    nodes = GridNames("n{}_{}", (h, w))
    idx = np.arange(h * w, dtype=np.int64)
    ground = np.full(h * w, -1, dtype=np.int64)
    grid = (lambda fmt: GridNames(fmt, (h, w)))  # noqa: E731
    mm = spec.mismatched
    cap = float(spec.params.c_i) * cells.capacitance_factor.ravel()
    blocks = [Block("C", grid("c.x{}_{}.ci"), idx, ground, cap),
              Block("I", grid("i.x{}_{}.ib"), ground, idx, cells.ib.astype(float).ravel()),
              Block("B", grid("b.x{}_{}.bj"), idx, ground, law=law_terms(spec.params),
                    scale=cells.j_scale.ravel() if mm else None,
                    shift=cells.v_shift.ravel() if mm else None)]
    els = tuple(Element(name, kind, nodes_, value, wave=spec.pulse if name == "istim" else None)
                for name, kind, nodes_, value in _stimulus(spec))
    models = {}
    if spec.gates == "mos":
        els = tuple(mos_gates.gate_elements(mapdata, spec, cells)) + els
        model = mos_gates.design(spec).model
        models = {model.name: model}
    else:
        rh, rv = axis_gates(mapdata, spec, cells)
        left = idx.reshape(h, w)[:, :-1].ravel()
        top = idx[: (h - 1) * w]
        blocks += [Block("R", GridNames("rh{}_{}", (h, w - 1)), left, left + 1,
                         np.asarray(rh, float).ravel()),
                   Block("R", GridNames("rv{}_{}", (h - 1, w)), top, top + w,
                         np.asarray(rv, float).ravel())]
        diag = diagonal_gates(mapdata, spec, cells)
        if diag is not None:
            corner = idx.reshape(h, w)[:-1, :-1].ravel()  # top left cell of each 2x2 block
            blocks += [Block("R", GridNames("rd{}_{}", (h - 1, w - 1)), corner,
                             corner + w + 1, diag[0].ravel()),
                       Block("R", GridNames("ra{}_{}", (h - 1, w - 1)), corner + 1,
                             corner + w, diag[1].ravel())]
    ic = {} if spec.op else NodeValues(nodes, cells.vl.astype(float).ravel())
    return Circuit(title=_title(mapdata), elements=els, params=_params(spec),
                   tran=Tran(spec.tstep, spec.tstop, uic=not spec.op),
                   options={"method": "gear", "maxord": 1}, ic=ic, models=models,
                   source=mapdata.source, blocks=tuple(blocks), block_nodes=nodes,
                   comments=tuple(line for line in _header(mapdata, spec) if line))


def axis_gates(mapdata, spec, cells):
    """(rh, rv) resistances of the axis gates, the gates through doors ``spec.door_gain``
    times as conductive (netlist/doors.py); with 8 neighbours each in parallel with its
    ``mirror_conductance`` (the grey levels and diagonal draws of the removed gates)."""
    scale = combined_scale(cells.gate_scale, door_scale(mapdata.free, spec.door_gain))
    rh, rv = gate_resistances(mapdata.intensity, spec.ron, spec.k, scale)
    if spec.neighbours != 8:
        return rh, rv
    gh, gv = mirror_conductance(mapdata.free, spec.diag_ron, mapdata.intensity, spec.k,
                                cells.diag_scale)
    return with_mirror(rh, gh), with_mirror(rv, gv)


def diagonal_gates(mapdata, spec, cells):
    """(rd, ra) resistances (H-1, W-1) of the diagonal gates; None with 4 neighbours."""
    if spec.neighbours != 8:
        return None
    return diagonal_resistances(mapdata.intensity, spec.diag_ron, spec.k, cells.diag_scale)


def _params(spec):
    return {"ci": float(spec.params.c_i), "ib": float(spec.ib)}


def _title(mapdata):
    h, w = mapdata.shape
    return f"cnnpath array circuit for {mapdata.source} ({h}x{w})"


def _stimulus(spec):
    """(name, kind, nodes, value) of the stimulus elements."""
    t = f"n{spec.target[0]}_{spec.target[1]}"
    if spec.clamp:
        return [("vclamp", "V", ("nclamp", GROUND), spec.vh),
                ("rclamp", "R", ("nclamp", t), R_CLAMP)]
    return [("istim", "I", (GROUND, t), 0.0)]


# ----------------------------------------------------------------------------- streamed text

def write_map_netlist(mapdata, target, out, params=None, threshold=None, k=None, **kw):
    """Write the array circuit as SPICE text to the open text file ``out``; return the spec.

    Streams row by row: memory is a few arrays of the map's size, never the Circuit.
    ``threshold`` and ``k`` as for ``compile_map``.
    """
    mapdata = resolve(mapdata, threshold, k)
    spec = make_spec(mapdata, target, params, k=k, **kw)
    write_netlist(mapdata, spec, out)
    return spec


def write_netlist(mapdata, spec, out):
    """Write the array circuit for a resolved ``CompileSpec`` to the text file ``out``."""
    h, w = mapdata.shape
    out.write(_title(mapdata) + "\n")
    out.writelines(line + "\n" for line in _header(mapdata, spec))
    p = _params(spec)
    out.write(f".param ci={format_value(p['ci'])} ib={format_value(p['ib'])}\n\n")
    cols = [str(c) for c in range(w)]
    cells = spec.cells(mapdata.free)
    # a cost map gives each instance its own capacitance cc (netlist/terrain.py)
    cap = None
    if cells.c_scale is not None:
        cap = value_text(float(spec.params.c_i) * cells.c_scale)
    cc_param, cc_node = ((f" cc={format_value(spec.params.c_i)}", "{cc}") if cap is not None
                         else ("", "{ci}"))
    cc = (lambda r, c: f" cc={cap[r, c]}") if cap is not None else (lambda r, c: "")  # noqa: E731
    if spec.mismatched:  # each instance passes its own bias and law
        names, terms = law_names(spec.params), law_terms(spec.params)
        nominal = _law_values(names, terms)
        out.write(f".subckt cell n ibc={format_value(spec.ib)} {nominal}{cc_param}\n"
                  f"ci n 0 {cc_node}\nib 0 n {{ibc}}\n")
        out.write(f"bj n 0 I={{{law_text(spec.params, names=names)}}}\n.ends cell\n\n")
        out.write("* cells, each with its own mismatch draw\n")
        for r in range(h):
            out.write("".join([f"x{r}_{c} n{r}_{c} cell ibc={format_value(cells.ib[r, c])} "
                               f"{_law_values(names, cells.terms(terms, r, c))}{cc(r, c)}\n"
                               for c in range(w)]))
    elif cells.bias_scale is not None:  # the cells at obstacle corners pass their own bias
        out.write(f".subckt cell n ibc={format_value(spec.ib)}{cc_param}\n"
                  f"ci n 0 {cc_node}\nib 0 n {{ibc}}\n")
        out.write(f"bj n 0 I={{{law_text(spec.params)}}}\n.ends cell\n\n")
        out.write("* cells; those at obstacle corners with their corner bias\n")
        ibc = value_text(cells.ib)
        own = cells.bias_scale != 1
        for r in range(h):
            out.write("".join([f"x{r}_{c} n{r}_{c} cell" + (f" ibc={ibc[r, c]}" if own[r, c]
                                                              else "") + f"{cc(r, c)}\n"
                               for c in range(w)]))
    else:
        out.write(f".subckt cell n{cc_param}\nci n 0 {cc_node}\nib 0 n {{ib}}\n")
        out.write(f"bj n 0 I={{{law_text(spec.params)}}}\n.ends cell\n\n")
        out.write("* cells\n" if cap is None else "* cells, each with its cost's capacitance\n")
        for r in range(h):
            out.write("".join([f"x{r}_{c} n{r}_{c} cell{cc(r, c)}\n" for c in range(w)]))
    if spec.gates == "mos":
        mos_gates.write_gates(mapdata, spec, cells, out)
    else:
        _write_resistor_gates(mapdata, spec, cells, out)
    out.write("\n* stimulus at the target\n")
    t = f"n{spec.target[0]}_{spec.target[1]}"
    if spec.clamp:
        out.write(f"vclamp nclamp 0 {format_value(spec.vh)}\n"
                  f"rclamp nclamp {t} {format_value(R_CLAMP)}\n")
    else:
        q = spec.pulse
        vals = " ".join(format_value(x) for x in (q.v1, q.v2, q.td, q.tr, q.tf, q.pw, q.per))
        out.write(f"istim 0 {t} PULSE({vals})\n")
    if not spec.op:
        out.write("\n* initial state: every cell at V_L"
                  + (" (J's peak where a cell has no low state)" if cells.self_firing is not None
                     else "") + "\n")
        vl = value_text(cells.vl)
        for r in range(h):
            items = [f"V(n{r}_{c})={v}" for c, v in zip(cols, vl[r])]
            chunks = [" ".join(items[i:i + IC_PER_LINE]) for i in range(0, w, IC_PER_LINE)]
            out.write(".ic " + "\n+ ".join(chunks) + "\n")
    out.write("\n.options method=gear maxord=1\n")
    uic = "" if spec.op else " uic"
    out.write(f".tran {format_value(spec.tstep)} {format_value(spec.tstop)}{uic}\n.end\n")


def _write_resistor_gates(mapdata, spec, cells, out):
    """The pass gates as template resistors, row by row; then the diagonal ones, if any."""
    h, w = mapdata.shape
    cols = [str(c) for c in range(w)]
    rh, rv = axis_gates(mapdata, spec, cells)
    out.write("\n* pass gates: rh<r>_<c> = (r,c)-(r,c+1), rv<r>_<c> = (r,c)-(r+1,c)\n")
    for r, row in enumerate(value_text(rh)):
        out.write("".join([f"rh{r}_{c} n{r}_{c} n{r}_{c1} {v}\n"
                           for c, c1, v in zip(cols, cols[1:], row)]))
    for r, row in enumerate(value_text(rv)):
        out.write("".join([f"rv{r}_{c} n{r}_{c} n{r + 1}_{c} {v}\n"
                           for c, v in zip(cols, row)]))
    diag = diagonal_gates(mapdata, spec, cells)
    if diag is not None:
        out.write("\n* diagonal pass gates: rd<r>_<c> = (r,c)-(r+1,c+1), "
                  "ra<r>_<c> = (r,c+1)-(r+1,c)\n")
        # every rd gate, then every ra gate: the blocks' order, which the engine's device
        # group keeps (Circuit.expanded, mna/forms.py)
        for r, row in enumerate(value_text(diag[0])):
            out.write("".join([f"rd{r}_{c} n{r}_{c} n{r + 1}_{c1} {v}\n"
                               for c, c1, v in zip(cols, cols[1:], row)]))
        for r, row in enumerate(value_text(diag[1])):
            out.write("".join([f"ra{r}_{c} n{r}_{c1} n{r + 1}_{c} {v}\n"
                               for c, c1, v in zip(cols, cols[1:], row)]))


_SHAPE_LINE = re.compile(r"\* source map: .* \((\d+) rows x (\d+) columns, ")


def header_shape(lines):
    """(rows, cols) of the map a netlist written by ``write_netlist`` was compiled from, read
    from its header among ``lines`` (the first lines of the text); None for other netlists."""
    for line in lines:
        m = _SHAPE_LINE.match(line)
        if m:
            return int(m[1]), int(m[2])
    return None


def _header(mapdata, spec):
    """Comment lines naming the source map, its size and every parameter."""
    h, w = mapdata.shape
    p = spec.params
    r, c = spec.target
    a, b, terms = law_terms(p)
    kind = "binary" if mapdata.binary else "greyscale"
    if mapdata.threshold is not None:
        kind += f", binarised at {mapdata.threshold:g} from {mapdata.levels} grey levels"
    lines = [
        f"* source map: {mapdata.source} ({h} rows x {w} columns, {h * w} cells, "
        f"{int(mapdata.free.sum())} free, {kind})",
        f"* target: {r},{c} (node n{r}_{c}); BFS eccentricity {spec.eccentricity} steps",
        f"* cell model: {spec.params_file}" + (" (PROVISIONAL)" if p.provisional else ""),
    ]
    if p.note:
        lines.append(f"*   note: {p.note}")
    lines += [
        f"*   C_I = {format_value(p.c_i)} F, I_B = {format_value(spec.ib)} A, "
        f"V_L = {format_value(spec.vl)} V, V_H = {format_value(spec.vh)} V",
        "*   J(v) breakpoints (V, A): " + " ".join(
            f"({format_value(v)}, {format_value(i)})" for v, i in zip(p.j_v, p.j_i)),
        f"*   J(v) = a + b*v + sum c_k*|v - v_k|: a = {format_value(a)}, b = "
        f"{format_value(b)}, " + ", ".join(
            f"(c, v) = ({format_value(ck)}, {format_value(vk)})" for ck, vk in terms),
        f"* pass gates (template image method): R = R_on + k*|I_p - I_q|, "
        f"R_on = {format_value(spec.ron)} Ohm, k = {format_value(spec.k)} Ohm",
    ]
    if spec.terrain is not None:
        t = spec.terrain
        lines.append(f"* terrain: cost map {t.cost.source}, each cell's capacitance C_I x (1 + "
                     f"{t.alpha:g} * its cost), {format_value(p.c_i * float(t.factor.min()))} .. "
                     f"{format_value(p.c_i * t.max_factor)} F: travel time x the same")
    if spec.neighbours == 8:
        lines.append(f"* diagonal pass gates (8 neighbours, no corner cutting): R = R_on,d + "
                     f"k*(max - min of the 2x2 block), R_on,d = {format_value(spec.diag_ron)} Ohm")
    if spec.door_gain != 1:
        lines.append(f"* doors (netlist/doors.py): the axis gates through each one-cell door "
                     f"{spec.door_gain:g} times as conductive")
    if bias_scale(mapdata.free, spec.corner_bias) is not None:  # a map with obstacle corners
        lines.append(f"* corners (netlist/corners.py): each cell's bias I_B x (1 + "
                     f"{spec.corner_bias:g} x its notches); a notch: two free axis neighbours "
                     "whose diagonal cell is an obstacle")
    if spec.gates == "mos":
        lines += mos_gates.header_lines(spec)
    if spec.mismatched:
        m = spec.mismatch
        lines.append("* device mismatch (truncated Gaussian, one draw per cell and gate): " +
                     ", ".join(f"{k} = {format_value(getattr(m, k))}" for k in MISMATCH_KEYS)
                     + f", seed {m.seed}")
    if spec.clamp:
        lines.append(f"* stimulus: clamp, vclamp = V_H through rclamp = "
                     f"{format_value(R_CLAMP)} Ohm")
    else:
        lines.append(f"* stimulus: current pulse {format_value(spec.stim_amp)} A, width "
                     f"{format_value(spec.stim_width)} s, delay {format_value(spec.stim_delay)}"
                     f" s, edges {format_value(spec.stim_edge)} s")
    init = "DC operating point" if spec.op else "every cell at V_L (.ic, uic)"
    lines += [f"* initial state: {init}",
              f"* transient: tstep {format_value(spec.tstep)} s, tstop "
              f"{format_value(spec.tstop)} s", ""]
    return lines
