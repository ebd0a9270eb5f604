"""Pass gates as level-1 NMOS transistors (``compile --gates mos``): model, sizing, program lines.

Each gate between 4-neighbours p and q is an NMOS ``mh<r>_<c>`` / ``mv<r>_<c>`` with drain at
p, source at q (the device is symmetric), bulk at ground and its gate on one of two program
lines: ``gon``, held at ``vgate`` by ``vgon`` (an open gate), or ``goff``, held at 0 V by
``vgoff`` (a blocked gate). A MOS gate is a switch, not the template's graded resistor: it is
open only where the template resistance is R_on (k |I_p - I_q| = 0) and blocked wherever a
grey difference raises it.

Sizing: the channel width is ``W_GATE``; the length is chosen so that the on-conductance
dI_D/dV_DS at V_DS = 0 with V_S = V_D = V_L (the low state at the cell model's calibration
bias, where the wave must pass its first current) and V_B = 0 equals 1/R_on of that gate
(R_on / gate_scale under device mismatch). At V_DS = 0 the level-1 channel conductance is
KP W / (L - 2 LD) * (V_GS - V_th(V_SB)), so the length has a closed form.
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
        design(spec).check(spec.vh)


def open_mask(intensity, k):
    """(open_h, open_v): True where the template resistance is R_on (k |dI| = 0)."""
    a = np.asarray(intensity, dtype=np.float64)
    return k * np.abs(a[:, 1:] - a[:, :-1]) == 0, k * np.abs(a[1:, :] - a[:-1, :]) == 0


def gate_rows(mapdata, spec, cells):
    """Per direction (prefix, (H, W-1) or (H-1, W) open mask, lengths): the gate arrays."""
    d = design(spec)
    rh, rv = gate_resistances(mapdata.intensity, spec.ron, 0.0, cells.gate_scale)  # R_on only
    oh, ov = open_mask(mapdata.intensity, spec.k)
    return (("mh", oh, d.lengths(rh)), ("mv", ov, d.lengths(rv)))


def gate_elements(mapdata, spec, cells):
    """The program-line sources and the gates as ``Element``s (the streamed text's order)."""
    d = design(spec)
    els = line_sources(d.vgate)
    for prefix, mask, lengths in gate_rows(mapdata, spec, cells):
        dr, dc = (0, 1) if prefix == "mh" else (1, 0)
        els += [gate_element(f"{prefix}{r}_{c}", f"n{r}_{c}", f"n{r + dr}_{c + dc}",
                             lengths[r, c], d.model, LINES[0 if on else 1][1])
                for (r, c), on in np.ndenumerate(mask)]
    return els


def write_gates(mapdata, spec, cells, out):
    """Write the gate model, program lines and MOS gates as SPICE text to ``out``."""
    d = design(spec)
    out.write("\n* pass gates as NMOS: mh<r>_<c> = (r,c)-(r,c+1), mv<r>_<c> = (r,c)-(r+1,c); "
              "gate on gon (open) or goff (blocked)\n")
    out.write(model_card(d.model) + "\n")
    for (src, node), v in zip(LINES, (d.vgate, 0.0)):
        out.write(f"{src} {node} 0 {format_value(v)}\n")
    wg = format_value(W_GATE)
    for prefix, mask, lengths in gate_rows(mapdata, spec, cells):
        dr, dc = (0, 1) if prefix == "mh" else (1, 0)
        text = value_text(lengths)
        line = LINES[0][1], LINES[1][1]
        for r in range(mask.shape[0]):
            out.write("".join([f"{prefix}{r}_{c} n{r}_{c} {line[0] if mask[r, c] else line[1]} "
                               f"n{r + dr}_{c + dc} 0 {d.model.name} w={wg} l={text[r, c]}\n"
                               for c in range(mask.shape[1])]))


def header_lines(spec):
    """Header comment lines describing the MOS gates."""
    d = design(spec)
    length = float(d.lengths(spec.ron))
    return [f"* pass gates: NMOS switches (level 1), model {d.model.name}, gate drive "
            f"{format_value(d.vgate)} V (open) / 0 V (blocked), bulk at 0 V; W = "
            f"{format_value(W_GATE)} m, L = {format_value(length)} m for R_on = "
            f"{format_value(spec.ron)} Ohm at V_S = V_D = {d.v_size:.6g} V"]
