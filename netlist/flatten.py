"""Expand ``X`` instances into plain elements, named the way ngspice names them.

Element ``ci`` of instance ``x3_4`` becomes ``c.x3_4.ci`` (kind letter, instance path, name);
nested: ``r.x1.x2.r5``. Internal node ``m`` of ``x3_4`` becomes ``x3_4.m``; ports map to the
instance's nodes; ground stays ``0``. Parameters resolve as instance overrides, then
subcircuit defaults (in order, each may use the earlier ones), then global ``.param`` values.

Each subcircuit is expanded once per distinct set of parameter values into a template in
its own node names; an instance only renames the template.
"""

import contextlib
import gc
from operator import itemgetter

from . import expr
from .errors import NetlistError
from .model import GROUND, Circuit, Element, renamer

_BLANK = dict(Element("", "R", ()).__dict__)
_new = object.__new__
_set = object.__setattr__


def make_element(name, kind, nodes, value=0.0, wave=None, ex=None, btype="I", subckt=None,
                 params=(), line=0, model=None):
    """``Element(...)`` without the frozen-dataclass ``__init__`` (2-3x faster, same object).

    Used where tens of thousands of elements are built: reading and flattening large grids.
    """
    d = _BLANK.copy()
    d["name"], d["kind"], d["nodes"], d["value"], d["wave"] = name, kind, nodes, value, wave
    d["expr"], d["btype"], d["subckt"], d["params"], d["line"] = ex, btype, subckt, params, line
    d["model"] = model
    obj = _new(Element)
    _set(obj, "__dict__", d)
    return obj


@contextlib.contextmanager
def paused_gc():
    """Pause the cyclic garbage collector while building many acyclic objects.

    Building 10^4-10^5 elements otherwise triggers repeated collections that scan them all.
    """
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()


def check_instances(circuit):
    """Raise NetlistError (with the ``X`` line) for unknown subcircuits, wrong port counts,
    unknown parameter overrides and recursive subcircuits."""
    subckts = circuit.subckts

    def fail(e, message):
        raise NetlistError(f"{e.name}: {message}", file=circuit.source, line=e.line or None)

    known = {name: {k for k, _ in s.params} for name, s in subckts.items()}
    top = circuit.elements
    if any(b.kind == "X" for b in circuit.blocks):  # a run of instances: its first stands
        top = sorted(list(top) + [next(b.elements(circuit.block_nodes))
                                  for b in circuit.blocks if b.kind == "X"],
                     key=lambda e: e.line)
    scopes = [top] + [s.elements for s in subckts.values()]
    for elements in scopes:
        for e in elements:
            if e.kind != "X":
                continue
            sub = subckts.get(e.subckt)
            if sub is None:
                fail(e, f"unknown subcircuit {e.subckt!r}")
            if len(e.nodes) != len(sub.ports):
                fail(e, f"subcircuit {sub.name} has {len(sub.ports)} port(s), "
                        f"{len(e.nodes)} node(s) given")
            for k, _ in e.params:
                if k not in known[e.subckt]:
                    fail(e, f"subcircuit {sub.name} has no parameter {k!r}")

    state = {}

    def visit(name):
        state[name] = "open"
        for e in subckts[name].elements:
            if e.kind == "X":
                if state.get(e.subckt) == "open":
                    fail(e, f"recursive subcircuit: {e.subckt} contains itself")
                if e.subckt not in state:
                    visit(e.subckt)
        state[name] = "done"

    for name in subckts:
        if name not in state:
            visit(name)


def check_models(circuit):
    """Raise NetlistError (with the ``M`` line) for an instance naming no ``.model``."""
    scopes = [circuit.elements] + [s.elements for s in circuit.subckts.values()]
    for elements in scopes:
        for e in elements:
            if e.kind == "M" and e.model not in circuit.models:
                raise NetlistError(f"{e.name}: unknown model {e.model!r} (no .model card)",
                                   file=circuit.source, line=e.line or None)


def _number(value, env):
    return expr.evaluate(value, env) if isinstance(value, tuple) else float(value)


class _Flattener:
    def __init__(self, circuit):
        self.circuit = circuit
        self.globals = dict(circuit.params)
        self.templates = {}
        self.top_envs = {}

    def located(self, e, fn, *args):
        """Run ``fn(*args)``; a NetlistError without a place gets element ``e``'s line."""
        try:
            return fn(*args)
        except NetlistError as err:
            if err.line is None:
                err.file, err.line = self.circuit.source, e.line or None
            raise

    def instance_env(self, e, parent_env):
        """Parameter values seen inside instance ``e`` (evaluated in ``parent_env``)."""
        sub = self.circuit.subckts[e.subckt]
        given = dict(e.params)
        env = dict(self.globals)
        for k, default in sub.params:
            if k in given:
                env[k] = self.located(e, _number, given[k], parent_env)
            else:
                env[k] = self.located(e, _number, default, env)
        key = (sub.name,) + tuple(env[k] for k, _ in sub.params)
        return env, key

    def resolve(self, e, env):
        """``e`` with its value and expression folded to numbers / a param-free AST."""
        value = e.value
        if isinstance(value, tuple):
            value = self.located(e, expr.evaluate, value, env)
        ex = e.expr
        if ex is not None:
            ex = self.located(e, expr.fold, ex, env)
        if e.kind == "M":
            params = tuple((k, self.located(e, _number, v, env)) for k, v in e.params)
            return make_element(e.name, "M", e.nodes, params=params, line=e.line, model=e.model)
        if value is e.value and ex is e.expr:
            return e
        return Element(e.name, e.kind, e.nodes, value, e.wave, ex, e.btype, line=e.line)

    def template(self, e, parent_env):
        """Flat rows ``(letter, relative name, local nodes, element)`` of instance ``e``."""
        env, key = self.instance_env(e, parent_env)
        rows = self.templates.get(key)
        if rows is not None:
            return rows
        rows = []
        for el in self.circuit.subckts[e.subckt].elements:
            if el.kind != "X":
                rows.append((el.name[0], el.name, el.nodes, self.resolve(el, env)))
                continue
            rename = renamer(self.circuit.subckts[el.subckt].ports, el.nodes, el.name)
            for letter, rel, nodes, child in self.template(el, env):
                child_expr = child.expr
                if child_expr is not None:
                    child_expr = expr.map_nodes(child_expr, rename)
                rows.append((letter, f"{el.name}.{rel}", tuple(rename(n) for n in nodes),
                             make_element(child.name, child.kind, (), child.value, child.wave,
                                          child_expr, child.btype, params=child.params,
                                          line=child.line, model=child.model)))
        self.templates[key] = rows
        return rows

    def plan(self, e):
        """Template of top-level instance ``e`` prepared for renaming by index.

        Returns ``(ports, internals, rows)``; a row's ``pick`` selects its nodes from
        ``instance nodes + [ground] + [path.internal ...]``.
        """
        key = (e.subckt, e.params)
        plan = self.top_envs.get(key)
        if plan is not None:
            return plan
        ports = self.circuit.subckts[e.subckt].ports
        slots = {p: i for i, p in enumerate(ports)}
        slots[GROUND] = len(ports)
        internals = []
        rows = []
        for letter, rel, nodes, el in self.template(e, self.globals):
            for n in nodes:
                if n not in slots:
                    slots[n] = len(ports) + 1 + len(internals)
                    internals.append(n)
            idx = [slots[n] for n in nodes]
            pick = itemgetter(*idx) if len(idx) > 1 else (lambda v, i=idx[0]: (v[i],))
            rows.append((letter + ".", "." + rel, pick, el))
        plan = (ports, tuple(internals), rows)
        self.top_envs[key] = plan
        return plan

    def run(self):
        out = []
        c = self.circuit
        for e in c.elements:
            self.expand(e, out)
        return Circuit(title=c.title, elements=tuple(out), subckts={}, params=dict(c.params),
                       tran=c.tran, options=dict(c.options),
                       ic=dict(c.ic) if isinstance(c.ic, dict) else c.ic, saves=c.saves,
                       notes=c.notes, source=c.source, models=dict(c.models), blocks=c.blocks,
                       block_nodes=c.block_nodes)

    def expand(self, e, out):
        """Append top-level element ``e`` to ``out``: resolved, or its instance expanded."""
        if e.kind != "X":
            out.append(self.resolve(e, self.globals))
        else:
            ports, internals, rows = self.plan(e)
            path = e.name
            prefix = path + "."
            names = list(e.nodes)
            names.append(GROUND)
            names.extend([prefix + n for n in internals])
            rename = None
            for letter, rel, pick, el in rows:
                ex = el.expr
                if ex is not None:
                    rename = rename or renamer(ports, e.nodes, path)
                    ex = expr.map_nodes(ex, rename)
                out.append(make_element(letter + path + rel, el.kind, pick(names), el.value,
                                        el.wave, ex, el.btype, params=el.params, line=el.line,
                                        model=el.model))


def needs_flatten(circuit):
    """True when ``circuit`` has subcircuits, instances or blocks as read from text."""
    return bool(circuit.subckts) or any(e.kind == "X" for e in circuit.elements) or any(
        b.lines is not None for b in circuit.blocks)


def flatten(circuit):
    """A copy of ``circuit`` without ``X`` elements or subcircuits, all values numeric.

    Blocks as read from text become blocks of the engine (``flatten_blocks``)."""
    check_instances(circuit)
    check_models(circuit)
    with paused_gc():
        if any(b.lines is not None for b in circuit.blocks):
            from .flatten_blocks import flatten_blocks
            flat = flatten_blocks(circuit, _Flattener(circuit))
            if flat is not None:
                return flat
            circuit = circuit.expanded()  # a part takes the element path: all of it does
        return _Flattener(circuit).run()
