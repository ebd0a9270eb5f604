"""Expression templates and the cell law as trees: pure transforms of expression trees
(netlist/model.py), shared by the blocks, the flatteners and the device groups.

A template is an expression tree whose node references are variables ``("var", k)``; one
template serves every element that differs only in its nodes. A law tuple
``(a, b, ((c_k, x_k), ...))`` is the PWL law a + b v + sum c_k |v - x_k| of a cell.
"""

from .expr import map_leaves


def make_template(expr):
    """Return (template AST, list of node names in variable order)."""
    nodes = []

    def walk(e):
        tag = e[0]
        if tag == "v":
            if len(e) == 3:
                return ("sub", walk(("v", e[1])), walk(("v", e[2])))
            name = e[1]
            if name not in nodes:
                nodes.append(name)
            return ("var", nodes.index(name))
        if tag == "num":
            return e
        if tag == "neg":
            return ("neg", walk(e[1]))
        if tag in ("add", "sub", "mul", "div", "pow"):
            return (tag, walk(e[1]), walk(e[2]))
        if tag == "call":
            return ("call", e[1], tuple(walk(a) for a in e[2]))
        if tag == "pwl":
            return ("pwl", walk(e[1]), tuple(e[2]))
        raise ValueError(f"cannot evaluate expression node {tag!r}")

    return walk(expr), nodes


def on_nodes(tpl, nodes):
    """Template ``tpl`` as an expression on node names (variable k reads ``nodes[k]``)."""
    return map_leaves(tpl, lambda e: ("v", nodes[e[1]]) if e[0] == "var" else e)


def law_expr(terms, node):
    """The law ``law_terms`` gives as a model expression tree on node ``node``."""
    a, b, terms = terms
    v = ("v", node)
    e = ("add", ("num", a), ("mul", ("num", b), v))
    for c, x in terms:
        e = ("add", e, ("mul", ("num", c), ("call", "abs", (("sub", v, ("num", x)),))))
    return e


def scaled_law(nominal, s, d):
    """The law s J(v - d) from the nominal ``law_terms`` (the nominal tuple when s = 1, d = 0)."""
    a, b, terms = nominal
    if s == 1.0 and d == 0.0:
        return a, b, terms
    return (s * (a - b * d), s * b, tuple((s * ck, xk + d) for ck, xk in terms))


def pwl_law(tpl):
    """A univariate template written as a PWL law, read off without resampling: ("abs", a, b,
    ((c_k, x_k), ...)) for a + b v + sum c_k |v - x_k| (the compiler's cell law), ("table",
    xs, ys) for s * pwl(v, table); None for any other form (then ``pwl_table`` decides)."""
    if tpl[0] == "pwl" and tpl[1] == ("var", 0):
        return ("table", tuple(p[0] for p in tpl[2]), tuple(p[1] for p in tpl[2]))
    if tpl[0] == "mul" and tpl[1][0] == "num" and tpl[2][0] == "pwl":
        law = pwl_law(tpl[2])
        return law and ("table", law[1], tuple(tpl[1][1] * y for y in law[2]))
    acc = [0.0, 0.0, []]
    return ("abs", acc[0], acc[1], tuple(acc[2])) if _abs_sum(tpl, 1.0, acc) else None


def _num(e):
    """The value of a number node (or a negated one), else None."""
    if e[0] == "num":
        return e[1]
    if e[0] == "neg" and e[1][0] == "num":
        return -e[1][1]
    return None


def _abs_sum(e, s, acc):
    """Add ``s * e`` into acc = [a, b, terms] when e is a sum of a + b v + c |v - x| terms."""
    tag = e[0]
    if tag in ("add", "sub"):
        return _abs_sum(e[1], s, acc) and _abs_sum(e[2], s if tag == "add" else -s, acc)
    if tag == "neg":
        return _abs_sum(e[1], -s, acc)
    if _num(e) is not None:
        acc[0] += s * _num(e)
        return True
    if e == ("var", 0):
        acc[1] += s
        return True
    if tag == "mul":
        for k, f in ((e[1], e[2]), (e[2], e[1])):
            if _num(k) is not None:
                return _abs_sum(f, s * _num(k), acc)
        return False
    if tag == "call" and e[1] == "abs" and e[2][0][0] == "sub" and e[2][0][1] == ("var", 0):
        x = _num(e[2][0][2])
        if x is not None:
            acc[2].append((s, x))
            return True
    return False
