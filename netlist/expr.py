"""Expressions in netlist values and B sources: parse to the tuple AST, fold, print, evaluate.

The AST format is the one in ``netlist.model``'s docstring. ``parse`` reads text,
``fold`` substitutes parameter values and folds constant subtrees, ``to_text`` prints an
AST so that ``parse(to_text(a)) == a`` exactly and ngspice accepts it, ``evaluate``
computes a scalar, ``nodes_of`` lists the nodes an expression reads.
"""

import bisect
import math
import re

from .errors import NetlistError
from .units import parse_value

FUNCTIONS = {"abs": 1, "exp": 1, "sqrt": 1, "min": 2, "max": 2}
"""Function name -> number of arguments (``pwl`` is separate: it has its own AST node)."""

_BINARY = {"+": "add", "-": "sub", "*": "mul", "/": "div", "^": "pow", "**": "pow"}
_SYMBOL = {"add": "+", "sub": "-", "mul": "*", "div": "/", "pow": "^"}
_TOKEN = re.compile(
    r"\s*(?:(?P<num>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?[a-zA-Z\u00b5]*)"
    r"|(?P<id>[A-Za-z_][A-Za-z0-9_]*)|(?P<op>\*\*|[-+*/^(),]))"
)


# ---------------------------------------------------------------- parsing

def _tokenize(text):
    """Tokens ``(kind, value)``: num, id, op, and ``v`` carrying a tuple of node names."""
    tokens = []
    pos, end = 0, len(text)
    while True:
        while pos < end and text[pos].isspace():
            pos += 1
        if pos == end:
            return tokens
        m = _TOKEN.match(text, pos)
        if not m:
            raise NetlistError(f"unexpected {text[pos:pos + 10]!r} in expression {text!r}")
        pos = m.end()
        if m.lastgroup == "num":
            try:
                tokens.append(("num", parse_value(m.group("num"))))
            except ValueError:
                raise NetlistError(f"malformed number {m.group('num')!r}") from None
            continue
        if m.lastgroup == "id":
            name = m.group("id")
            rest = pos
            while rest < end and text[rest].isspace():
                rest += 1
            if name == "v" and rest < end and text[rest] == "(":
                close = text.find(")", rest)
                if close < 0:
                    raise NetlistError(f"unclosed v( in expression {text!r}")
                nodes = tuple(_node(n.strip()) for n in text[rest + 1:close].split(","))
                if len(nodes) > 2 or not all(nodes):
                    raise NetlistError(f"malformed {text[pos - 1:close + 1]!r}: need v(node) "
                                       "or v(node1,node2)")
                tokens.append(("v", nodes))
                pos = close + 1
                continue
            tokens.append(("id", name))
            continue
        tokens.append(("op", m.group("op")))


def _node(name):
    return "0" if name == "gnd" else name


MAX_DEPTH = 200
"""Deepest expression accepted (a sum of 200 terms, 200 nested parentheses): the folding,
evaluation and compilation passes recurse once per level."""


B_SOURCE = "b"
"""Parse mode of a B-source expression: ngspice's B-source parser (inpptree)."""
PARAM = "param"
"""Parse mode of ``.param`` values and ``{...}`` element values: ngspice's numparam."""


class _Parser:
    """Recursive descent over the tokens, in one of ngspice's two grammars.

    Both: ``+ -`` below ``* /`` below ``^`` (``**``), every binary operator left-associative
    (``2^3^2`` is 64). The modes differ in unary minus only. B sources (``B_SOURCE``): unary
    minus binds looser than ``^`` (``-2^2`` and ``2*-3^2`` are -4 and -18). Parameters
    (``PARAM``): a leading minus negates the term after it (``-2^2`` is -4), but after an
    operator a minus must be followed by a number and negates that number alone
    (``2*-3^2`` is 18); ``2*-x`` is rejected, as numparam rejects it.
    """

    def __init__(self, text, params, mode=B_SOURCE):
        if mode not in (B_SOURCE, PARAM):
            raise ValueError(f"unknown expression mode {mode!r}")
        self.text = text
        self.tokens = _tokenize(text)
        self.pos = 0
        self.params = params
        self.mode = mode

    def peek(self, k=0):
        i = self.pos + k
        return self.tokens[i] if i < len(self.tokens) else (None, None)

    def take_op(self, *ops):
        kind, value = self.peek()
        if kind == "op" and value in ops:
            self.pos += 1
            return value
        return None

    def expect(self, op):
        if not self.take_op(op):
            kind, value = self.peek()
            found = "end of expression" if kind is None else repr(value)
            raise NetlistError(f"expected {op!r}, found {found} in expression {self.text!r}")

    def expression(self):
        if self.mode == PARAM:
            node = self.leading()
        else:
            node = self.term()
        while (op := self.take_op("+", "-")) is not None:
            node = (_BINARY[op], node, self.term())
        return node

    def leading(self):
        """numparam: a sign at the start of a (sub)expression applies to the first term."""
        if self.take_op("+"):
            return self.leading()
        if self.take_op("-"):
            literal = self.negative_literal()
            if literal is not None:
                return self.term(literal)
            return ("neg", self.leading())
        return self.term()

    def negative_literal(self):
        """After a taken ``-``: the negative number when a number follows not raised to a power
        (a literal, as ``to_text`` prints one), else None."""
        kind, value = self.peek()
        nxt = self.peek(1)
        if kind == "num" and not (nxt[0] == "op" and nxt[1] in ("^", "**")):
            self.pos += 1
            return ("num", -value)
        return None

    def term(self, first=None):
        node = self.unary() if first is None else first
        while (op := self.take_op("*", "/")) is not None:
            node = (_BINARY[op], node, self.unary())
        return node

    def unary(self):
        if self.mode == PARAM:
            return self.power(self.operand())
        if self.take_op("+"):
            return self.unary()
        if self.take_op("-"):
            literal = self.negative_literal()
            if literal is not None:
                return literal
            return ("neg", self.unary())
        return self.power(self.primary())

    def operand(self):
        """numparam, after an operator: a primary, or ``-`` and a number (negated alone)."""
        if self.take_op("+"):
            return self.operand()
        if self.take_op("-"):
            kind, value = self.peek()
            if kind != "num":
                raise NetlistError(
                    f"'-' after an operator must be followed by a number in a parameter "
                    f"expression (ngspice rejects it): write (-x) in {self.text!r}")
            self.pos += 1
            return ("num", -value)
        return self.primary()

    def power(self, base):
        node = base
        while self.take_op("^", "**"):
            if self.mode == PARAM:
                node = ("pow", node, self.operand())
            elif self.take_op("-"):
                # B sources: '^ -x' takes the whole unary after it, powers included
                literal = self.negative_literal()
                node = ("pow", node, literal if literal is not None else ("neg", self.unary()))
            elif self.take_op("+"):
                node = ("pow", node, self.unary())
            else:
                node = ("pow", node, self.primary())
        return node

    def primary(self):
        kind, value = self.peek()
        self.pos += 1
        if kind == "num":
            return ("num", value)
        if kind == "v":
            return ("v",) + value
        if kind == "op" and value == "(":
            node = self.expression()
            self.expect(")")
            return node
        if kind == "id":
            if self.take_op("("):
                return self.call(value)
            return ("param", value)
        found = "end of expression" if kind is None else repr(value)
        raise NetlistError(f"unexpected {found} in expression {self.text!r}")

    def call(self, name):
        args = []
        if not self.take_op(")"):
            args.append(self.expression())
            while self.take_op(","):
                args.append(self.expression())
            self.expect(")")
        if name == "pwl":
            return _make_pwl(args, self.params)
        if name not in FUNCTIONS:
            raise NetlistError(f"unknown function {name!r}")
        if len(args) != FUNCTIONS[name]:
            raise NetlistError(f"{name}() takes {FUNCTIONS[name]} argument(s), got {len(args)}")
        return ("call", name, tuple(args))


def _make_pwl(args, params):
    if len(args) < 5 or len(args) % 2 == 0:
        raise NetlistError("pwl() needs pwl(x, x1,y1, x2,y2, ...) with at least two points")
    values = []
    for a in args[1:]:
        folded = fold(a, params)
        if folded[0] != "num":
            raise NetlistError("pwl() points must be constant expressions")
        values.append(float(folded[1]))
    points = tuple(zip(values[0::2], values[1::2]))
    check_increasing([x for x, _ in points], "pwl() abscissas")
    return ("pwl", args[0], points)


def check_increasing(xs, what):
    """Raise NetlistError unless ``xs`` is strictly increasing."""
    for a, b in zip(xs, xs[1:]):
        if not b > a:
            raise NetlistError(f"{what} must be strictly increasing ({a!r} then {b!r})")


def parse(text, params=None, mode=B_SOURCE):
    """Parse ``text`` into an AST; ``params`` (name -> float) folds ``pwl()`` points.

    ``mode`` is ``B_SOURCE`` (a B-source expression) or ``PARAM`` (a ``.param`` or ``{...}``
    value); they differ in unary minus (see ``_Parser``). Raises NetlistError on syntax
    errors, unknown functions, bad ``pwl()`` points.
    """
    p = _Parser(text.lower(), params or {}, mode)
    if not p.tokens:
        raise NetlistError("empty expression")
    try:
        node = p.expression()
    except RecursionError:
        node = None
    if node is None or depth(node) > MAX_DEPTH:
        raise NetlistError(f"expression nested deeper than {MAX_DEPTH} levels")
    if p.pos != len(p.tokens):
        raise NetlistError(f"unexpected {p.tokens[p.pos][1]!r} in expression {text!r}")
    return node


def depth(ast):
    """Nesting depth of an AST (a number or node voltage is 1), computed without recursion."""
    deepest, stack = 0, [(ast, 1)]
    while stack:
        node, d = stack.pop()
        deepest = max(deepest, d)
        for child in node[1:]:
            if isinstance(child, tuple) and child and isinstance(child[0], str):
                stack.append((child, d + 1))
            elif isinstance(child, tuple):  # call arguments
                stack.extend((a, d + 1) for a in child if isinstance(a, tuple) and a
                             and isinstance(a[0], str))
    return deepest


# ---------------------------------------------------------------- arithmetic

def pwl_value(x, points):
    """ngspice ``pwl()``: linear interpolation, linear extrapolation beyond the ends."""
    xs = [p[0] for p in points]
    i = min(max(bisect.bisect_right(xs, x), 1), len(points) - 1)
    (x0, y0), (x1, y1) = points[i - 1], points[i]
    return y0 + (y1 - y0) * (x - x0) / (x1 - x0)


def power(a, b):
    """ngspice's ``a^b`` (B sources and parameters alike): ``|a|`` to the power ``b``.

    ``(-2)^3`` is 8 and ``(-8)^(1/3)`` is 2; ``0^b`` with b < 0 raises NetlistError.
    """
    if a == 0 and b < 0:
        raise NetlistError(f"0 to the negative power {b!r} in expression")
    return abs(a) ** b


def _binary(op, a, b):
    try:
        if op == "add":
            r = a + b
        elif op == "sub":
            r = a - b
        elif op == "mul":
            r = a * b
        elif op == "div":
            r = a / b
        else:
            r = power(a, b)
    except ZeroDivisionError:
        raise NetlistError("division by zero in expression") from None
    except OverflowError:
        raise NetlistError("overflow in expression") from None
    return _finite(r)


def _call(name, args):
    try:
        if name == "abs":
            r = abs(args[0])
        elif name == "exp":
            r = math.exp(args[0])
        elif name == "sqrt":
            r = math.sqrt(args[0])
        elif name == "min":
            r = min(args)
        else:
            r = max(args)
    except OverflowError:
        raise NetlistError(f"overflow in {name}()") from None
    except ValueError:
        raise NetlistError(f"{name}({args[0]!r}) is undefined") from None
    return _finite(r)


def _finite(r):
    if not math.isfinite(r):
        raise NetlistError("expression value is not finite")
    return float(r)


# ---------------------------------------------------------------- folding and evaluation

def fold(ast, params, keep=frozenset()):
    """Substitute ``params`` (name -> float), fold constant subtrees; names in ``keep`` stay.

    Any other parameter name is an unknown parameter (NetlistError).
    """
    tag = ast[0]
    if tag == "num" or tag == "v":
        return ast
    if tag == "param":
        name = ast[1]
        if name in keep:
            return ast
        if name in params:
            return ("num", float(params[name]))
        raise NetlistError(f"unknown parameter {name!r}")
    if tag == "neg":
        a = fold(ast[1], params, keep)
        return ("num", -a[1]) if a[0] == "num" else ("neg", a)
    if tag == "call":
        args = tuple(fold(a, params, keep) for a in ast[2])
        if all(a[0] == "num" for a in args):
            return ("num", _call(ast[1], [a[1] for a in args]))
        return ("call", ast[1], args)
    if tag == "pwl":
        x = fold(ast[1], params, keep)
        if x[0] == "num":
            return ("num", _finite(pwl_value(x[1], ast[2])))
        return ("pwl", x, ast[2])
    a = fold(ast[1], params, keep)
    b = fold(ast[2], params, keep)
    if a[0] == "num" and b[0] == "num":
        return ("num", _binary(tag, a[1], b[1]))
    if tag == "pow" and b[0] == "num" and is_operation(ast[2]):
        b = operation_kept(ast[2], lambda e: fold(e, params, keep))
    return (tag, a, b)


def is_operation(exponent):
    """True when a power's exponent is an operation, not one number or parameter (``(p-1)``,
    ``(1/3)``): ngspice's B-source parser keeps it as an operation node and differentiates
    the power by its general formula even when the operation is constant."""
    return exponent[0] not in ("num", "param")


def operation_kept(ast, fold_):
    """The operation ``ast`` (constant) with its operands folded by ``fold_`` and its root
    kept, so that a power over it keeps ngspice's general derivative."""
    tag = ast[0]
    if tag == "neg":
        return ("neg", fold_(ast[1]))
    if tag == "call":
        return ("call", ast[1], tuple(fold_(a) for a in ast[2]))
    if tag == "pwl":
        return ("pwl", fold_(ast[1]), ast[2])
    return (tag, fold_(ast[1]), fold_(ast[2]))


def evaluate(ast, env=None, voltages=None):
    """Scalar value of ``ast``; ``env`` maps parameter names, ``voltages`` node names to floats.

    Ground ``"0"`` reads 0 V. Unknown names raise NetlistError.
    """
    env = env or {}
    voltages = voltages or {}

    def volt(node):
        if node == "0":
            return 0.0
        if node not in voltages:
            raise NetlistError(f"no voltage given for node {node!r}")
        return voltages[node]

    def ev(a):
        tag = a[0]
        if tag == "num":
            return a[1]
        if tag == "param":
            if a[1] not in env:
                raise NetlistError(f"unknown parameter {a[1]!r}")
            return env[a[1]]
        if tag == "v":
            return volt(a[1]) - (volt(a[2]) if len(a) == 3 else 0.0)
        if tag == "neg":
            return -ev(a[1])
        if tag == "call":
            return _call(a[1], [ev(x) for x in a[2]])
        if tag == "pwl":
            return _finite(pwl_value(ev(a[1]), a[2]))
        return _binary(tag, ev(a[1]), ev(a[2]))

    return float(ev(ast))


# ---------------------------------------------------------------- inspection and printing

def _walk(ast):
    yield ast
    tag = ast[0]
    if tag in ("num", "param", "v"):
        return
    if tag == "call":
        for a in ast[2]:
            yield from _walk(a)
    elif tag in ("neg", "pwl"):
        yield from _walk(ast[1])
    else:
        yield from _walk(ast[1])
        yield from _walk(ast[2])


def nodes_of(ast):
    """Node names read by ``V(...)`` in ``ast``, in order of first appearance, no repeats."""
    seen = {}
    for a in _walk(ast):
        if a[0] == "v":
            for n in a[1:]:
                seen.setdefault(n, None)
    return tuple(seen)


def params_of(ast):
    """Parameter names referenced by ``ast``, in order of first appearance, no repeats."""
    seen = {}
    for a in _walk(ast):
        if a[0] == "param":
            seen.setdefault(a[1], None)
    return tuple(seen)


def map_leaves(ast, leaf):
    """A copy of expression or template ``ast`` with every leaf (a node without operands:
    num, var, v, param, ...) replaced by ``leaf(node)``."""
    tag = ast[0]
    if tag == "neg":
        return ("neg", map_leaves(ast[1], leaf))
    if tag == "call":
        return ("call", ast[1], tuple(map_leaves(a, leaf) for a in ast[2]))
    if tag == "pwl":
        return ("pwl", map_leaves(ast[1], leaf), ast[2])
    if tag in ("add", "sub", "mul", "div", "pow"):
        return (tag, map_leaves(ast[1], leaf), map_leaves(ast[2], leaf))
    return leaf(ast)


def map_nodes(ast, rename):
    """A copy of ``ast`` with every node name ``n`` in ``V(...)`` replaced by ``rename(n)``."""
    return map_leaves(ast, lambda e: ("v",) + tuple(rename(n) for n in e[1:])
                      if e[0] == "v" else e)


def _number(x):
    x = float(x)
    if not math.isfinite(x):
        raise NetlistError(f"cannot write the non-finite number {x!r}")
    return repr(x)


def to_text(ast):
    """Print ``ast`` for ngspice; ``parse(to_text(a)) == a`` exactly (floats via repr)."""
    tag = ast[0]
    if tag == "num":
        s = _number(ast[1])
        return f"({s})" if s.startswith("-") else s
    if tag == "param":
        return ast[1]
    if tag == "v":
        return "v(" + ",".join(ast[1:]) + ")"
    if tag == "neg":
        return f"(-({to_text(ast[1])}))"
    if tag == "call":
        return ast[1] + "(" + ", ".join(to_text(a) for a in ast[2]) + ")"
    if tag == "pwl":
        pts = ", ".join(f"{_number(x)}, {_number(y)}" for x, y in ast[2])
        return f"pwl({to_text(ast[1])}, {pts})"
    if tag in _SYMBOL:
        return f"({to_text(ast[1])} {_SYMBOL[tag]} {to_text(ast[2])})"
    raise NetlistError(f"not an expression node: {tag!r}")
