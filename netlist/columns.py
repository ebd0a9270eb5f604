"""Simple element lines read into columns instead of one ``Element`` each.

A large netlist is mostly runs of simple lines: ``R``/``C`` with a plain number, ``I`` with a
plain DC value and no wave, ``X`` instances whose parameters are plain numbers. The reader
hands every top-level card to ``Columns.take``, which parses such a line into the columns of
the current run (names, node indices into one node table, values or parameters, line numbers)
and refuses anything else; the reader then makes an ``Element`` of it as before, so errors
keep their messages and lines. Runs become read ``Block``s (``netlist.blocks``, ``lines``
given); ``flatten`` turns them into the engine's blocks.

Netlists with fewer than ``COLUMNS_FROM`` such lines are read into ``Element``s only.
"""

import math
import re
from array import array

import numpy as np

from . import expr
from .blocks import Block
from .errors import NetlistError
from .units import is_number

COLUMNS_FROM = 1000
"""Fewest simple lines for which a netlist keeps them in columns."""

_TOK = re.compile(r"=|[^\s=]+")
_NAME = re.compile(r"[a-z_][a-z0-9_]*\Z")
_SOURCE_MARKS = set("(),")


class _Run:
    """Columns of consecutive simple lines of one kind (and, for X, one subckt and parameter
    names)."""

    def __init__(self, kind, key):
        self.kind, self.key = kind, key
        self.names = []
        self.lines = array("q")
        self.nodes = array("q")
        self.values = array("d")

    def block(self):
        n = len(self.names)
        lines = np.frombuffer(self.lines, np.int64).copy()
        nodes = np.frombuffer(self.nodes, np.int64).reshape(n, -1).copy()
        values = np.frombuffer(self.values, np.float64).reshape(n, -1).copy()
        if self.kind == "X":
            subckt, pnames, _ = self.key
            return Block("X", self.names, lines=lines, subckt=subckt, ports=nodes,
                         pnames=pnames, params=values)
        return Block(self.kind, self.names, nodes[:, 0], nodes[:, 1], values[:, 0],
                     lines=lines)


class Columns:
    """The runs of simple lines of one netlist and their node table."""

    def __init__(self, number):
        self.number = number  # token -> float (the reader's memoised parse_value)
        self.node_ids = {"0": -1, "gnd": -1}
        self.node_names = []
        self.runs = []
        self.run = None
        self.count = 0
        self.checked_names = ()

    def ids(self, names):
        """Node indices of ``names`` (interned in order of first appearance; ground -1)."""
        table = self.node_ids
        out = []
        for n in names:
            k = table.get(n)
            if k is None:
                k = table[n] = len(self.node_names)
                self.node_names.append(n)
            out.append(k)
        return out

    def cut(self):
        """End the current run (a line that is not simple comes between)."""
        self.run = None

    def _run(self, kind, key):
        run = self.run
        if run is None or run.key != key:
            run = self.run = _Run(kind, key)
            self.runs.append(run)
        return run

    def take(self, line, s):
        """Add card ``s`` (at ``line``) to the columns when it is a simple line; else False."""
        kind = s[0]
        try:
            if kind in "rc":
                if "{" in s:
                    return False
                toks = s.split()
                if len(toks) != 4:
                    return False
                value = self.value(toks[3])
            elif kind == "i":
                if "{" in s or not _SOURCE_MARKS.isdisjoint(s):
                    return False
                toks = s.split()
                if len(toks) == 5 and toks[3] == "dc":
                    toks = toks[:3] + toks[4:]
                if len(toks) != 4:
                    return False
                value = self.value(toks[3])
            elif kind == "x":
                return self.instance(line, s)
            else:
                return False
        except NetlistError:
            return False
        run = self._run(kind.upper(), kind)
        run.names.append(toks[0])
        run.lines.append(line)
        run.nodes.extend(self.ids(toks[1:3]))
        run.values.append(value)
        self.count += 1
        return True

    def take_cards(self, cards, i):
        """Take the simple cards of ``cards[i:]`` up to the first other one (a dot card, an
        element that is not simple); return its index (``len(cards)`` at the end). Plain R
        and C lines, most of a grid, are parsed here without a call per line."""
        table, names = self.node_ids, self.node_names
        n = len(cards)
        while i < n:
            line, s = cards[i]
            kind = s[0]
            if kind in "rc" and "{" not in s:
                toks = s.split()
                tok = toks[-1]
                if len(toks) == 4 and tok[-1] in "0123456789." and "_" not in tok and \
                        tok.isascii():
                    try:
                        v = float(tok)
                    except ValueError:
                        v = math.inf
                    if math.isfinite(v):
                        run = self.run
                        if run is None or run.key != kind:
                            run = self._run(kind.upper(), kind)
                        run.names.append(toks[0])
                        run.lines.append(line)
                        a = table.get(toks[1])
                        if a is None:
                            a = table[toks[1]] = len(names)
                            names.append(toks[1])
                        b = table.get(toks[2])
                        if b is None:
                            b = table[toks[2]] = len(names)
                            names.append(toks[2])
                        run.nodes.append(a)
                        run.nodes.append(b)
                        run.values.append(v)
                        self.count += 1
                        i += 1
                        continue
            if kind == "." or not self.take(line, s):
                return i
            i += 1
        return i

    def value(self, tok):
        """A plain SPICE number: ``float`` where it reads the same, else the reader's;
        NetlistError when ``tok`` is not a number."""
        if tok[-1] in "0123456789." and "_" not in tok and tok.isascii():
            try:
                v = float(tok)
            except ValueError:
                v = math.inf
            if math.isfinite(v):
                return v
        if not is_number(tok):
            raise NetlistError(f"not a number: {tok!r}")
        return self.number(tok)

    def instance(self, line, s):
        """An ``X`` line with plain-number parameters (``name=value``) into the columns."""
        if "{" in s or "params:" in s:
            return False
        toks = s.split()
        if "=" not in s:
            k = len(toks)
            pnames, values = (), ()
        else:
            k = next(i for i, t in enumerate(toks) if "=" in t)
            pairs = [t.split("=") for t in toks[k:]]
            if any(len(p) != 2 or not p[0] or not p[1] for p in pairs):
                return self.spaced_instance(line, s)
            pnames = tuple(p[0] for p in pairs)
            if not self.plain_params(pnames):
                return False
            values = [self.value(p[1]) for p in pairs]
        return self.add_instance(line, toks[:k], pnames, values)

    def spaced_instance(self, line, s):
        """An ``X`` line whose parameters may have blanks around ``=``."""
        toks = _TOK.findall(s)
        k = next((i for i in range(1, len(toks)) if i + 1 < len(toks) and toks[i + 1] == "="),
                 None)
        if k is None:
            return False
        rest = toks[k:]
        if len(rest) % 3 or any(rest[i + 1] != "=" for i in range(0, len(rest), 3)):
            return False
        pnames = tuple(rest[0::3])
        if not self.plain_params(pnames):
            return False
        return self.add_instance(line, toks[:k], pnames, [self.value(t) for t in rest[2::3]])

    def plain_params(self, pnames):
        """True for distinct, valid parameter names."""
        if pnames != self.checked_names:
            if len(set(pnames)) != len(pnames) or not all(map(_NAME.match, pnames)) or \
                    any(p in expr.FUNCTIONS or p == "pwl" for p in pnames):
                return False
            self.checked_names = pnames
        return True

    def add_instance(self, line, head, pnames, values):
        """Instance ``head`` = [name, nodes..., subckt] with parameters into the columns."""
        if len(head) < 3:
            return False
        ports = head[1:-1]
        run = self._run("X", (head[-1], pnames, len(ports)))
        run.names.append(head[0])
        run.lines.append(line)
        run.nodes.extend(self.ids(ports))
        run.values.extend(values)
        self.count += 1
        return True

    def blocks(self):
        """The read ``Block``s, in line order."""
        return tuple(run.block() for run in self.runs)


def unique_names(circuit):
    """True when no two elements of ``circuit`` (its blocks' and its own) share a name."""
    names = [e.name for e in circuit.elements]
    for b in circuit.blocks:
        names.extend(b.names)
    return len(set(names)) == len(names)
