"""Write a ``netlist.model.Circuit`` as ngspice-compatible text; ``reader`` reads it back equal.

Numbers are written exactly (``format_value``: integers plainly, other floats by repr);
expressions through ``expr.to_text``, in braces for element values and parameters, bare
for B sources (ngspice evaluates those itself, with ``.param`` and subcircuit parameters).
"""

import math
from dataclasses import astuple

from . import expr
from .errors import NetlistError
from .fileio import write_text_atomic
from .model import Exp, Pulse, Pwl, Sin
from .reader import METHODS, OPTION_FLAGS, OPTION_FLOATS, OPTION_INTS
from .units import format_value

_BAD_NAME_CHARS = frozenset(" \t\r\n=(),{};$'\"")


def _name(name, what):
    if not name or any(ch in _BAD_NAME_CHARS for ch in name) or name[0] in "+*.":
        raise NetlistError(f"cannot write {what} name {name!r}")
    return name


def _value(v):
    if isinstance(v, tuple):
        return "{" + expr.to_text(v) + "}"
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise NetlistError(f"cannot write value {v!r}") from None
    if not math.isfinite(f):
        raise NetlistError(f"cannot write the non-finite value {v!r}")
    return format_value(f)


def _assignments(pairs):
    return " ".join(f"{_name(k, 'parameter')}={_value(v)}" for k, v in pairs)


def _wave(w):
    if isinstance(w, Pulse):
        vals = [w.v1, w.v2, w.td, w.tr, w.tf, w.pw, w.per] + ([] if w.np is None else [w.np])
        return " pulse(" + " ".join(_value(v) for v in vals) + ")"
    if isinstance(w, Pwl):
        return " pwl(" + " ".join(f"{_value(t)} {_value(v)}" for t, v in w.points) + ")"
    if isinstance(w, (Sin, Exp)):  # all six values: a 0 means ngspice's default, as omitted
        return f" {type(w).__name__.lower()}(" + " ".join(_value(v) for v in astuple(w)) + ")"
    raise NetlistError(f"cannot write waveform {w!r}")


def element_line(e):
    """One element card."""
    name = _name(e.name, "element")
    if name[0].upper() != e.kind:
        raise NetlistError(f"element {name!r} of kind {e.kind} must start with "
                           f"{e.kind.lower()!r}")
    nodes = " ".join(_name(n, "node") for n in e.nodes)
    k = e.kind
    if k in "RCG":
        return f"{name} {nodes} {_value(e.value)}"
    if k in "IV":
        wave = "" if e.wave is None else _wave(e.wave)
        return f"{name} {nodes} dc {_value(e.value)}{wave}"
    if k == "B":
        if e.btype not in ("I", "V"):
            raise NetlistError(f"{name}: B source type must be I or V, not {e.btype!r}")
        return f"{name} {nodes} {e.btype.lower()}={expr.to_text(e.expr)}"
    if k == "M":
        words = [name, nodes, _name(e.model, "model")]
        if e.params:
            words.append(_assignments(e.params))
        return " ".join(words)
    if k == "X":
        words = [name, *e.nodes, _name(e.subckt, "subcircuit")]
        if e.params:
            words.append(_assignments(e.params))
        return " ".join(words)
    raise NetlistError(f"cannot write element {name!r} of kind {k!r}")


def _options(options):
    words = []
    for k, v in options.items():
        if k in OPTION_FLAGS:
            if v:
                words.append(k)
        elif k in OPTION_FLOATS:
            words.append(f"{k}={_value(v)}")
        elif k in OPTION_INTS:
            words.append(f"{k}={int(v)}")
        elif k == "method" and v in METHODS:
            words.append(f"method={v}")
        else:
            raise NetlistError(f"cannot write option {k}={v!r}")
    return words


def write_text(circuit):
    """The netlist text of ``circuit`` (title, comments, .param, .model, .subckt, elements,
    .ic, .save, .options, .tran, .end); blocks are written as their elements."""
    circuit = circuit.expanded()
    title = str(circuit.title).replace("\r", " ").replace("\n", " ").strip()
    out = [title]
    for line in circuit.comments:  # one comment card each, whatever the line holds
        text = str(line).replace("\r", " ").replace("\n", " ").rstrip()
        out.append(text if text.startswith("*") else f"* {text}")
    for k, v in circuit.params.items():
        out.append(f".param {_name(k, 'parameter')}={_value(v)}")
    for name, m in circuit.models.items():
        words = [f".model {_name(name, 'model')} {m.polarity} (level=1"]
        words += [f"{k}={_value(v)}" for k, v in m.params]
        out.append(" ".join(words) + ")")
    for name, sub in circuit.subckts.items():
        head = f".subckt {_name(name, 'subcircuit')}"
        if sub.ports:
            head += " " + " ".join(_name(p, "port") for p in sub.ports)
        if sub.params:
            head += " params: " + _assignments(sub.params)
        out.append(head)
        out.extend(element_line(e) for e in sub.elements)
        out.append(f".ends {name}")
    out.extend(element_line(e) for e in circuit.elements)
    if circuit.ic:
        out.append(".ic " + " ".join(f"v({_name(n, 'node')})={_value(v)}"
                                     for n, v in circuit.ic.items()))
    if circuit.saves:
        out.append(".save " + " ".join(circuit.saves))
    words = _options(circuit.options)
    if words:
        out.append(".options " + " ".join(words))
    t = circuit.tran
    if t is not None:
        fields = [t.tstep, t.tstop]
        if t.tmax is not None:
            fields += [t.tstart, t.tmax]
        elif t.tstart:
            fields.append(t.tstart)
        out.append(".tran " + " ".join(_value(v) for v in fields) + (" uic" if t.uic else ""))
    out.append(".end")
    return "\n".join(out) + "\n"


def write_file(circuit, path):
    """Write ``circuit`` to ``path`` atomically (temporary name, then rename)."""
    write_text_atomic(path, write_text(circuit))
