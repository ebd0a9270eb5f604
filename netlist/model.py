"""The circuit data model: plain frozen dataclasses, no text and no matrices.

Conventions
-----------
* Names (elements, nodes, subcircuits, parameters) are lower case; ground is ``"0"``.
* Values are SI floats. Inside a ``Subckt`` body a value may instead be an expression
  (see below) that refers to the subcircuit's parameters; ``flatten`` resolves it.
* Expressions are nested tuples:
  ``("num", x)``, ``("param", name)``, ``("v", node)``, ``("v", node_a, node_b)``,
  ``("neg", a)``, ``("add"|"sub"|"mul"|"div"|"pow", a, b)``,
  ``("call", fname, (arg, ...))`` with fname in abs min max exp sqrt,
  ``("pwl", x_expr, ((x1, y1), (x2, y2), ...))`` with numeric, ascending abscissas.
* Element kinds: ``R`` (value ohm), ``C`` (value farad), ``I``/``V`` (value = DC level,
  optional ``wave``), ``G`` (nodes out+, out-, ctl+, ctl-; value = transconductance),
  ``B`` (``expr``, ``btype`` "I" or "V"), ``X`` (``subckt`` name, ``params`` overrides),
  ``M`` (nodes d, g, s, b; ``model`` name; ``params`` the instance's W, L, M as given).
  Current sources follow SPICE: positive current flows from the first node through the
  source to the second node.
"""

from dataclasses import dataclass, field, fields
from functools import cached_property


@dataclass(frozen=True)
class Pulse:
    """SPICE ``PULSE(v1 v2 td tr tf pw per [np])``; ``np`` None or 0 means unlimited."""

    v1: float
    v2: float
    td: float = 0.0
    tr: float = 0.0
    tf: float = 0.0
    pw: float = 0.0
    per: float = 0.0
    np: float | None = None


@dataclass(frozen=True)
class Pwl:
    """SPICE ``PWL(t1 v1 t2 v2 ...)``: strictly increasing times, held after the last."""

    points: tuple  # ((t1, v1), (t2, v2), ...)

    @cached_property
    def times(self):
        """The corner times (t1, t2, ...)."""
        return tuple(t for t, _ in self.points)


@dataclass(frozen=True)
class Sin:
    """SPICE ``SIN(vo va [freq [td [theta [phase]]]])``; freq 0 means 1/TSTOP, phase in
    degrees."""

    vo: float
    va: float
    freq: float = 0.0
    td: float = 0.0
    theta: float = 0.0
    phase: float = 0.0


@dataclass(frozen=True)
class Exp:
    """SPICE ``EXP(v1 v2 [td1 [tau1 [td2 [tau2]]]])``; td1, tau1, tau2 0 mean TSTEP, td2 0
    means td1 + TSTEP."""

    v1: float
    v2: float
    td1: float = 0.0
    tau1: float = 0.0
    td2: float = 0.0
    tau2: float = 0.0


@dataclass(frozen=True)
class Element:
    """One circuit element. ``line`` is where it was read (not part of equality)."""

    name: str
    kind: str
    nodes: tuple
    value: object = 0.0
    wave: Pulse | Pwl | Sin | Exp | None = None
    expr: tuple | None = None
    btype: str = "I"
    subckt: str | None = None
    params: tuple = ()  # ((name, value), ...) for X and M instances
    line: int = field(default=0, compare=False)
    model: str | None = None  # the .model an M instance names


@dataclass(frozen=True)
class MosModel:
    """A ``.model NAME NMOS|PMOS (...)`` card: ``params`` the values given, canonical names
    (``vt0`` is ``vto``, ``uo`` is ``u0``), without LEVEL."""

    name: str
    polarity: str  # "nmos" or "pmos"
    params: tuple = ()  # ((name, value), ...)
    line: int = field(default=0, compare=False)


@dataclass(frozen=True)
class Subckt:
    """A ``.subckt`` definition; ``params`` are the defaults after ``params:``."""

    name: str
    ports: tuple
    elements: tuple
    params: tuple = ()  # ((name, value), ...)


@dataclass(frozen=True)
class Tran:
    """``.tran TSTEP TSTOP [TSTART [TMAX]] [UIC]``."""

    tstep: float
    tstop: float
    tstart: float = 0.0
    tmax: float | None = None
    uic: bool = False


@dataclass(frozen=True)
class Circuit:
    """A whole netlist. ``subckts`` maps name -> Subckt; ``options`` name -> value;
    ``saves`` the vectors of its ``.save`` cards (empty: every vector is written).

    ``blocks``: elements held in arrays (``netlist.blocks.Block``), whose node indices refer
    to ``block_nodes`` (a sequence of node names); they come before ``elements``.
    ``comments``: lines written as ``*`` comments under the title (a compiled map's header:
    its source, shape and parameters); not compared."""

    title: str = ""
    elements: tuple = ()
    subckts: dict = field(default_factory=dict)
    params: dict = field(default_factory=dict)
    tran: Tran | None = None
    options: dict = field(default_factory=dict)
    ic: dict = field(default_factory=dict)
    saves: tuple = ()  # vector names of the .save cards ("v(a)", "i(v1)", "all"), in order
    models: dict = field(default_factory=dict)  # name -> MosModel (those of .subckt bodies too)
    notes: tuple = field(default=(), compare=False)  # skipped cards etc., for the user
    source: str | None = field(default=None, compare=False)  # file name, for messages
    blocks: tuple = ()
    block_nodes: object = None
    comments: tuple = field(default=(), compare=False)

    def __eq__(self, other):
        """Equal circuits: the same fields, blocks compared as the elements they hold."""
        if not isinstance(other, Circuit):
            return NotImplemented
        a, b = self.expanded(), other.expanded()
        return all(getattr(a, f.name) == getattr(b, f.name) for f in fields(a) if f.compare)

    @property
    def element_count(self):
        """Elements in ``blocks`` and ``elements``."""
        return sum(len(b) for b in self.blocks) + len(self.elements)

    def expanded(self):
        """The same circuit with every block written out as ``elements``."""
        if not self.blocks:
            return self
        from dataclasses import replace

        return replace(self, elements=expanded_elements(self), blocks=(), block_nodes=None)


GROUND = "0"


def expanded_elements(circuit):
    """Every element of ``circuit``: its blocks' expanded, then its plain elements.

    Consecutive blocks of different kinds over grids of one shape are written element by
    element in turn (a cell's capacitor, bias and law together, as a subcircuit instance
    expands); a block of a kind already in the run starts a new run, so that each kind's
    elements keep the blocks' order, as the engine's device groups do (mna/forms.py). Blocks
    as read (``lines`` given) and the plain elements are in line order, as in the text."""
    if any(b.lines is not None for b in circuit.blocks):
        out = [e for b in circuit.blocks for e in b.elements(circuit.block_nodes)]
        out.extend(circuit.elements)
        return tuple(sorted(out, key=lambda e: e.line))
    out, run = [], []
    for blk in circuit.blocks + (None,):
        if run and (blk is None or blk.names.shape != run[0].names.shape
                    or any(b.kind == blk.kind for b in run)):
            parts = [list(b.elements(circuit.block_nodes)) for b in run]
            out.extend(e for row in zip(*parts) for e in row)
            run = []
        if blk is not None:
            run.append(blk)
    return tuple(out) + tuple(circuit.elements)


def renamer(ports, nodes, path):
    """Node name inside an instance -> name outside: ports map, ground stays, others prefix."""
    mapping = dict(zip(ports, nodes))
    mapping[GROUND] = GROUND
    prefix = path + "."

    def rename(n):
        m = mapping.get(n)
        return m if m is not None else prefix + n

    return rename
