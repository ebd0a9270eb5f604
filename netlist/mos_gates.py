"""Pass gates as level-1 NMOS transistors (``compile --gates mos``): model, sizing, program lines.

Each gate between neighbours p and q is an NMOS with drain at p, source at q (the device is
symmetric) and bulk at ground: ``mh<r>_<c>`` / ``mv<r>_<c>`` between 4-neighbours, and with
8 neighbours ``md<r>_<c>`` ((r, c)-(r+1, c+1)) and ``ma<r>_<c>`` ((r, c+1)-(r+1, c)) on the
diagonals, open only where the whole 2x2 block is one level (no corner cutting, as the
resistor diagonals). A MOS gate is a switch, not the template's graded resistor: it is open
only where the template resistance is its on-resistance (k |I_p - I_q| = 0) and blocked
wherever a grey difference raises it.

Program lines (``lines``): ``"shared"`` puts each gate on one of two lines, ``gon`` held at
``vgate`` by ``vgon`` (open) or ``goff`` held at 0 V by ``vgoff`` (blocked); ``"gate"`` gives
every gate its own line ``g<gate>`` held by ``v<gate>``, so re-programming a map (moving
obstacles) changes source values only.

Sizing: the channel width is ``W_GATE``; the length is chosen so that the on-conductance
dI_D/dV_DS at V_DS = 0 with V_S = V_D = V_L (the low state at the cell model's calibration
bias, where the wave must pass its first current) and V_B = 0 equals the gate's wanted
on-conductance: 1/R_on (1/R_on,d on a diagonal), times the gate's factor under device
mismatch and a cost map (``CellArrays.gate_scale``: the cost map's coupling law,
netlist/terrain.py, as a gate size). At V_DS = 0 the level-1 channel conductance is
KP W / (L - 2 LD) * (V_GS - V_th(V_SB)), so the length has a closed form. With 8 neighbours
an axis gate along a wall adds its mirror conductance (netlist/couplings.py): in its length
with shared lines, in a proportionally higher overdrive (``GateDesign.drive``) with one line
per gate, where the map may change.
"""

import functools
import re
import warnings
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .couplings import gate_resistances
from .errors import CnnpathError, CnnpathWarning, NetlistError
from .mos_cards import model_values
from .units import format_value, value_text

GATE_KINDS = ("resistor", "mos")
DEFAULT_VGATE = 5.0  # V; with the default model the gate stays well on up to V_H (docs/mos-gates.md)
W_GATE = 1e-6  # m, every gate's channel width
MODEL_NAME = "nmosgate"
DEFAULT_CARD = (f".model {MODEL_NAME} nmos (level=1 vto=0.6 kp=100u gamma=0.5 phi=0.7 "
                "lambda=0.02)")
"""A plausible 0.35 um-class NMOS without capacitances (docs/mos-gates.md)."""
LINES = (("vgon", "gon"), ("vgoff", "goff"))
"""(source, node) of the open and the blocked program line."""
LAYOUTS = ("shared", "gate")
"""Program lines: two shared ones (``LINES``), or one per gate (re-programmable)."""


@functools.lru_cache(maxsize=1)
def default_model():
    """The ``MosModel`` of ``DEFAULT_CARD`` (read as a netlist would read it, once)."""
    return _models_of(DEFAULT_CARD + "\n", "<default gate model>")[0]


def gate_keywords(kind="resistor", vgate=None, model=None):
    """The ``CompileSpec`` keywords of a gate choice: {} for resistors, else ``gates``,
    ``vgate`` (None: ``DEFAULT_VGATE``) and ``gate_model`` (``model`` a file for ``load_model``
    or None for the default card). CnnpathError for an unknown kind, or for ``vgate`` or
    ``model`` given with resistors."""
    if kind not in GATE_KINDS:
        raise CnnpathError(f"unknown gate kind {kind!r} (choose from {', '.join(GATE_KINDS)})")
    if kind != "mos":
        if vgate is not None or model is not None:
            raise CnnpathError("--vgate and --model need --gates mos")
        return {}
    return {"gates": "mos", "vgate": DEFAULT_VGATE if vgate is None else float(vgate),
            "gate_model": None if model is None else load_model(model)}


def load_model(path):
    """The single NMOS ``.model`` card of the file ``path`` (comments and blank lines allowed).

    NetlistError (naming the file, and the line where one is at fault) when the file cannot be
    read, holds anything but ``.model`` cards, holds none or several, or the model is PMOS."""
    try:
        text = Path(path).read_text(encoding="utf-8", errors="replace")
    except OSError as e:
        raise NetlistError(f"cannot read the gate model: {e.strerror or e}", file=str(path)) \
            from None
    models = _models_of(text, str(path))
    if len(models) != 1:
        raise NetlistError(f"expected one .model card, found {len(models)}", file=str(path))
    if models[0].polarity != "nmos":
        raise NetlistError(f".model {models[0].name}: the pass gates need an NMOS model",
                           file=str(path), line=models[0].line or None)
    return models[0]


def _models_of(text, source):
    """The ``MosModel``s of ``text`` holding only ``.model`` cards, in order."""
    from .reader import read_text

    # an empty title line first, so the file's own first line is read as a card: the
    # reader's line numbers are then one too high
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", CnnpathWarning)
        try:
            c = read_text("\n" + text, source=source)
        except NetlistError as e:
            raise NetlistError(e.message, file=source, line=e.line - 1 if e.line else None) \
                from None
    where = re.compile(re.escape(source) + r":(\d+): ")
    for w in caught:
        msg = where.sub(lambda m: f"{source}:{int(m[1]) - 1}: ", str(w.message), count=1)
        warnings.warn(w.category(msg) if issubclass(w.category, CnnpathWarning) else w.message,
                      stacklevel=3)
    if c.elements or c.blocks or c.subckts or c.tran is not None or c.ic or c.params \
            or c.options:
        raise NetlistError("a gate model file holds .model cards only", file=source)
    return sorted((replace(m, line=m.line - 1) for m in c.models.values()),
                  key=lambda m: m.line)


def model_card(model):
    """The ``.model`` card text of a ``MosModel`` (its parameters as given, LEVEL 1)."""
    pairs = " ".join(f"{k}={format_value(v)}" for k, v in model.params)
    return f".model {model.name} {model.polarity} (level=1{' ' + pairs if pairs else ''})"


@dataclass(frozen=True)
class GateDesign:
    """The MOS gates of one compiled array: model, gate drive and the sizing voltage."""

    model: object  # a netlist.model.MosModel (NMOS)
    vgate: float
    v_size: float  # V_S = V_D of the sizing (V_L at the calibration bias)

    def threshold(self, v_source):
        """V_th (V) at source voltage ``v_source`` with the bulk at 0 V (body effect)."""
        from cnnpath.devices.mosfet import temperature_parameters

        p = model_values(self.model)
        tphi, tvbi, _ = temperature_parameters(1.0, p["vto"], p["gamma"], p["phi"])
        return tvbi + p["gamma"] * np.sqrt(tphi + np.asarray(v_source, float))

    def overdrive(self, v_source):
        """V_GS - V_th (V) of an open gate at source voltage ``v_source``."""
        return self.vgate - np.asarray(v_source, float) - self.threshold(v_source)

    def drive(self, ratio):
        """Gate voltage (V) of an open gate whose on-conductance at V_S = V_D = V_L is
        ``ratio`` times the one it has at ``vgate`` (the overdrive scaled; ``vgate`` at 1)."""
        ratio = np.asarray(ratio, float)
        vth = self.threshold(self.v_size)
        return np.where(ratio == 1.0, self.vgate,
                        self.v_size + vth + ratio * self.overdrive(self.v_size))

    def lengths(self, r_on):
        """Drawn channel length (m) of gates whose on-resistance (Ohm) is ``r_on``."""
        p = model_values(self.model)
        return p["kp"] * W_GATE * self.overdrive(self.v_size) * np.asarray(r_on, float) \
            + 2 * p["ld"]

    def conductance(self, length, v):
        """dI_D/dV_DS (S) of an open gate of drawn ``length`` at V_DS = 0, V_S = V_D = ``v``,
        V_B = 0, from the engine's level-1 equations (devices/mosfet.py)."""
        from cnnpath.devices.mosfet import MosGroup

        p = model_values(self.model)
        grp = MosGroup(["m"], [0], [1], [2], [-1], [1.0], [W_GATE], [float(length)], [1.0],
                       [p["vto"]], [p["kp"]], [p["gamma"]], [p["phi"]], [p["lambda"]],
                       [p["is"]], [p["ld"]])
        e = grp.evaluate(np.array([-float(v)]), np.array([self.vgate - float(v)]),
                         np.array([0.0]))
        return float(e["d_vds"][0])

    def check(self, v_high):
        """Raise CnnpathError unless an open gate conducts from V_L (sizing) up to ``v_high``."""
        for what, v in (("V_L", self.v_size), ("V_H", v_high)):
            od = float(self.overdrive(v))
            if not od > 0:
                raise CnnpathError(
                    f"--vgate {self.vgate:g} V does not turn the gates on at {what} = {v:.3g} V "
                    f"(V_th there is {float(self.threshold(v)):.3g} V)")


def gate_design(params, vgate=DEFAULT_VGATE, model=None):
    """The ``GateDesign`` for a cell model ``params`` (a CellParams): sized at its V_L at the
    calibration bias ``params.ib``; ``model`` None is ``DEFAULT_CARD``'s."""
    model = model if model is not None else default_model()
    return GateDesign(model, float(vgate), float(params.stable_states(params.ib)[0]))


def design(spec):
    """The ``GateDesign`` of a ``CompileSpec`` with ``gates == "mos"``."""
    return gate_design(spec.params, spec.vgate, spec.gate_model)


def gate_element(name, a, b, length, model, line=LINES[0][1]):
    """One pass gate from node ``a`` to ``b`` with its gate on program line ``line``."""
    from .model import GROUND, Element

    return Element(name, "M", (a, line, b, GROUND), params=(("w", W_GATE), ("l", float(length))),
                   model=model.name)


def line_sources(vgate):
    """The program-line voltage sources (open at ``vgate``, blocked at 0 V) as Elements."""
    from .model import GROUND, Element

    return [Element(src, "V", (node, GROUND), v) for (src, node), v in zip(LINES, (vgate, 0.0))]


def check_spec(spec):
    """Raise CnnpathError for an unknown gate kind or a gate drive that cannot open a gate."""
    if spec.gates not in GATE_KINDS:
        raise CnnpathError(f"unknown gate kind {spec.gates!r} (choose from "
                           f"{', '.join(GATE_KINDS)})")
    if spec.gates == "mos":
        if spec.lines not in LAYOUTS:
            raise CnnpathError(f"unknown program-line layout {spec.lines!r} (choose from "
                               f"{', '.join(LAYOUTS)})")
        design(spec).check(spec.vh)


def open_mask(intensity, k):
    """(open_h, open_v): True where the template resistance is R_on (k |dI| = 0)."""
    a = np.asarray(intensity, dtype=np.float64)
    return k * np.abs(a[:, 1:] - a[:, :-1]) == 0, k * np.abs(a[1:, :] - a[:-1, :]) == 0


def diagonal_open_mask(intensity, k):
    """(open_d, open_a) (H-1, W-1): True where a diagonal gate's template resistance is its
    on-resistance (k times the spread of its 2x2 block is 0: the block is one level)."""
    from .couplings import diagonal_resistances

    return tuple(r == 0 for r in diagonal_resistances(intensity, 0.0, k))


DIRECTIONS = (("mh", (0, 0), (0, 1)), ("mv", (0, 0), (1, 0)),
              ("md", (0, 0), (1, 1)), ("ma", (0, 1), (1, 0)))
"""(prefix, drain cell offset, source cell offset) of each gate direction from (r, c)."""


@dataclass(frozen=True, eq=False)
class GateRows:
    """One direction's gates: ``prefix``, cell offsets of drain and source, and per gate
    (arrays (H, W-1), (H-1, W) or (H-1, W-1)) whether it is open, the on-resistance it is
    sized for (``r_size``, Ohm: R_on under mismatch and cost) and the one it must have at
    V_L (``r_on``: with 8 neighbours an axis gate along a wall adds its mirror conductance)."""

    prefix: str
    drain: tuple
    source: tuple
    open: np.ndarray
    r_size: np.ndarray
    r_on: np.ndarray

    def names(self):
        """Gate names in row-major order."""
        return [f"{self.prefix}{r}_{c}" for r, c in np.ndindex(self.open.shape)]

    def nodes(self, r, c):
        """(drain, source) node names of gate (r, c)."""
        (a, b), (p, q) = self.drain, self.source
        return f"n{r + a}_{c + b}", f"n{r + p}_{c + q}"


def gate_rows(mapdata, spec, cells):
    """The ``GateRows`` of every direction: mh, mv, and with 8 neighbours md, ma."""
    from .couplings import diagonal_resistances, mirror_conductance, with_mirror

    rh, rv = gate_resistances(mapdata.intensity, spec.ron, 0.0, cells.gate_scale)  # R_on only
    oh, ov = open_mask(mapdata.intensity, spec.k)
    sized, on, opened = [rh, rv], [rh, rv], [oh, ov]
    if spec.neighbours == 8:
        gh, gv = mirror_conductance(mapdata.free, spec.diag_ron)
        on = [with_mirror(rh, gh), with_mirror(rv, gv)]
        rd = diagonal_resistances(mapdata.intensity, spec.diag_ron, 0.0, cells.diag_scale)
        sized, on = sized + list(rd), on + list(rd)
        opened += list(diagonal_open_mask(mapdata.intensity, spec.k))
    return [GateRows(p, a, b, o, s, r) for (p, a, b), o, s, r
            in zip(DIRECTIONS, opened, sized, on)]


def drives(rows, design_, layout):
    """Per ``GateRows``, (lengths, gate voltages) of its gates. Shared lines: each gate sized
    for its ``r_on`` and driven at ``vgate`` (open) or 0 V. One line per gate: sized for
    ``r_size``, an open gate driven at the voltage giving ``r_on`` (``GateDesign.drive``)."""
    out = []
    for g in rows:
        if layout == "shared":
            out.append((design_.lengths(g.r_on), np.where(g.open, design_.vgate, 0.0)))
        else:
            v = np.where(g.open, design_.drive(g.r_size / g.r_on), 0.0)
            out.append((design_.lengths(g.r_size), v))
    return out


def line_of(prefix, r, c):
    """(source, node) of gate (r, c)'s own program line (``lines="gate"``)."""
    return f"v{prefix}{r}_{c}", f"g{prefix}{r}_{c}"


def program_arrays(mapdata, spec, cells):
    """Per direction (prefix, lengths, gate voltages) of the array programmed for ``mapdata``
    in the spec's layout: what re-programming must set (with ``lines="gate"`` the lengths
    never depend on the map)."""
    rows = gate_rows(mapdata, spec, cells)
    return [(g.prefix, lengths, volts)
            for g, (lengths, volts) in zip(rows, drives(rows, design(spec), spec.lines))]


def gate_elements(mapdata, spec, cells):
    """The program-line sources and the gates as ``Element``s (the streamed text's order)."""
    from .model import GROUND, Element

    d = design(spec)
    rows = gate_rows(mapdata, spec, cells)
    els = line_sources(d.vgate) if spec.lines == "shared" else []
    for g, (lengths, volts) in zip(rows, drives(rows, d, spec.lines)):
        for (r, c), on in np.ndenumerate(g.open):
            if spec.lines == "shared":
                line = LINES[0 if on else 1][1]
            else:
                src, line = line_of(g.prefix, r, c)
                els.append(Element(src, "V", (line, GROUND), float(volts[r, c])))
            els.append(gate_element(f"{g.prefix}{r}_{c}", *g.nodes(r, c), lengths[r, c],
                                    d.model, line))
    return els


def write_gates(mapdata, spec, cells, out):
    """Write the gate model, program lines and MOS gates as SPICE text to ``out``."""
    d = design(spec)
    names = "mh<r>_<c> = (r,c)-(r,c+1), mv<r>_<c> = (r,c)-(r+1,c)"
    if spec.neighbours == 8:
        names += ", md<r>_<c> = (r,c)-(r+1,c+1), ma<r>_<c> = (r,c+1)-(r+1,c)"
    how = ("gate on gon (open) or goff (blocked)" if spec.lines == "shared" else
           "gate on its own program line g<gate>, held by v<gate> (0 V: blocked)")
    out.write(f"\n* pass gates as NMOS: {names}; {how}\n")
    out.write(model_card(d.model) + "\n")
    if spec.lines == "shared":
        for (src, node), v in zip(LINES, (d.vgate, 0.0)):
            out.write(f"{src} {node} 0 {format_value(v)}\n")
    wg = format_value(W_GATE)
    rows = gate_rows(mapdata, spec, cells)
    for g, (lengths, volts) in zip(rows, drives(rows, d, spec.lines)):
        text = value_text(lengths)
        vtext = value_text(volts)
        for r in range(g.open.shape[0]):
            parts = []
            for c in range(g.open.shape[1]):
                a, b = g.nodes(r, c)
                if spec.lines == "shared":
                    line = LINES[0][1] if g.open[r, c] else LINES[1][1]
                else:
                    src, line = line_of(g.prefix, r, c)
                    parts.append(f"{src} {line} 0 {vtext[r, c]}\n")
                parts.append(f"{g.prefix}{r}_{c} {a} {line} {b} 0 {d.model.name} w={wg} "
                             f"l={text[r, c]}\n")
            out.write("".join(parts))


def header_lines(spec):
    """Header comment lines describing the MOS gates."""
    d = design(spec)
    length = float(d.lengths(spec.ron))
    lines = [f"* pass gates: NMOS switches (level 1), model {d.model.name}, gate drive "
             f"{format_value(d.vgate)} V (open) / 0 V (blocked), bulk at 0 V; W = "
             f"{format_value(W_GATE)} m, L = {format_value(length)} m for R_on = "
             f"{format_value(spec.ron)} Ohm at V_S = V_D = {d.v_size:.6g} V"]
    if spec.neighbours == 8:
        wall = ("its mirror conductance from a higher drive" if spec.lines == "gate" else
                "a length sized for its mirror conductance too")
        lines.append(f"*   diagonal gates: L = {format_value(float(d.lengths(spec.diag_ron)))} m "
                     f"for R_on,d = {format_value(spec.diag_ron)} Ohm; an axis gate along a "
                     f"wall gets {wall}")
    if spec.terrain is not None:
        lines.append("*   cost map: the cells' capacitances carry it (docs/terrain.md); the "
                     "gates are those of the map without it")
    if spec.lines == "gate":
        lines.append("*   one program line per gate, g<gate> held by v<gate>: re-programming "
                     "sets source values only")
    return lines
