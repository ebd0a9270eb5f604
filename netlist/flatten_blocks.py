"""Flatten a circuit read in columns (``netlist.columns``) into the engine's blocks.

The element path (``flatten._Flattener``) lists every element of the flat circuit in order:
top-level lines in line order, an instance's body rows in turn. The engine numbers the nodes
in order of first appearance in that list and keeps each device group in list order; B
sources are grouped as ``devices.bsource.group_bsources`` groups them. This module builds
the same unknowns and groups from arrays: a run of instances of one subcircuit gives, per
body element, node indices (ports, per-instance internal nodes) and values evaluated on the
instances' parameter columns, so the engine's results are bit for bit those of the element
path. What does not fit (waves in a body, V or G sources inside instances, expressions it
cannot evaluate on arrays, node names that may meet internal ones) takes the element path.
"""

import numpy as np

from . import expr
from .blocks import Block, Names, PathNames, Picked
from .expr import map_leaves
from .errors import NetlistError
from .model import GROUND, Circuit, Element, renamer
from .templates import make_template, on_nodes, pwl_law


class _Fallback(Exception):
    """This part takes the element path."""


def flatten_blocks(circuit, flattener):
    """``circuit`` (read with columns) flattened; ``flattener`` is its element-path flattener
    (``flatten._Flattener``). None when a part takes the element path (``flatten`` then
    flattens the expanded circuit)."""
    try:
        return _Builder(circuit, flattener).run()
    except _Fallback:
        return None


# --------------------------------------------------------------- values on parameter columns

def _is_col(v):
    return isinstance(v, np.ndarray)


def colfold(ast, env):
    """``expr.fold(ast, env)`` where parameter values may be arrays (one per instance): the
    same AST with array numbers, computed with the same floating-point operations. Raises
    _Fallback for what is not computed on arrays (pow, exp, sqrt, pwl of a column) and for
    any error (the element path then reports it)."""
    tag = ast[0]
    if tag in ("num", "v"):
        return ast
    if tag == "param":
        v = env.get(ast[1])
        if v is None:
            raise _Fallback
        return ("num", v if _is_col(v) else float(v))
    if tag == "neg":
        a = colfold(ast[1], env)
        return ("num", -a[1]) if a[0] == "num" else ("neg", a)
    if tag == "call":
        args = tuple(colfold(a, env) for a in ast[2])
        if not all(a[0] == "num" for a in args):
            return ("call", ast[1], args)
        if not any(_is_col(a[1]) for a in args):
            return _scalar(("call", ast[1], args))
        if ast[1] == "abs":
            return ("num", np.abs(args[0][1]))
        if ast[1] in ("min", "max") and len(args) == 2:
            a, b = np.broadcast_arrays(args[0][1], args[1][1])
            pick_b = b < a if ast[1] == "min" else b > a  # Python's min and max
            return ("num", np.where(pick_b, b, a))
        raise _Fallback
    if tag == "pwl":
        x = colfold(ast[1], env)
        if x[0] != "num":
            return ("pwl", x, ast[2])
        if _is_col(x[1]):
            raise _Fallback
        return _scalar(("pwl", x, ast[2]))
    a, b = colfold(ast[1], env), colfold(ast[2], env)
    if a[0] != "num" or b[0] != "num":
        if tag == "pow" and b[0] == "num" and expr.is_operation(ast[2]):
            b = expr.operation_kept(ast[2], lambda e: colfold(e, env))
        return (tag, a, b)
    if not (_is_col(a[1]) or _is_col(b[1])):
        return _scalar((tag, a, b))
    if tag == "pow":
        raise _Fallback
    x, y = a[1], b[1]
    with np.errstate(all="ignore"):
        r = x + y if tag == "add" else x - y if tag == "sub" else x * y if tag == "mul" \
            else x / y
    if not np.all(np.isfinite(r)):
        raise _Fallback
    return ("num", r)


def _scalar(ast):
    """``ast`` (numbers only) folded as ``expr.fold`` folds it; errors take the element
    path."""
    try:
        return expr.fold(ast, {})
    except NetlistError:
        raise _Fallback from None


def _value(v, env):
    """An element value (a float or a parameter AST) on the parameter columns ``env``."""
    if not isinstance(v, tuple):
        return float(v)
    r = colfold(v, env)
    if r[0] != "num":
        raise _Fallback
    return r[1]


def _leaves(ast, out, every=False):
    """The AST with each array number (``every``: each number) replaced by ("col", k), the
    numbers appended to out."""
    def leaf(e):
        if e[0] == "num" and (every or _is_col(e[1])):
            out.append(e[1])
            return ("col", len(out) - 1)
        return e

    return map_leaves(ast, leaf)


def _filled(shape, values):
    """Structure ``shape`` (from ``_leaves``) with ("col", k) replaced by ("num", values[k])."""
    return map_leaves(shape, lambda e: ("num", float(values[e[1]])) if e[0] == "col" else e)


# --------------------------------------------------------------- the builder

class _Part:
    """Some elements of one kind in flat order: names, provisional node ids, values; B:
    ``brows`` (one entry per body row, see ``_Builder.b_rows``)."""

    def __init__(self, kind, names, a, b, values=None, brows=None):
        self.kind, self.names, self.a, self.b = kind, names, a, b
        self.values, self.brows = values, brows


class _Builder:
    def __init__(self, circuit, flattener):
        self.c = circuit
        self.fl = flattener
        self.table = circuit.block_nodes
        self.name_parts = [self.table]
        self.next_id = len(self.table)
        self.ids = None  # node name -> provisional id, built when a plain element needs it
        self.internal = False  # some instance has internal nodes

    def node_id(self, name):
        if name == GROUND:
            return -1
        if self.ids is None:
            self.ids = {n: i for i, n in enumerate(self.table)}
        k = self.ids.get(name)
        if k is None:
            k = self.ids[name] = self.next_id
            self.next_id += 1
            self.name_parts.append([name])
        return k

    # ----------------------------------------------------------- instances

    def body_rows(self, sub, env):
        """Flat rows (kind, relative name, local nodes, value or folded B expression) of
        subcircuit ``sub`` with parameter columns ``env``; _Fallback for what has no
        block."""
        rows = []
        subckts = self.c.subckts
        for el in sub.elements:
            if el.kind == "X":
                child = subckts[el.subckt]
                given = dict(el.params)
                cenv = dict(self.fl.globals)
                for k, default in child.params:
                    cenv[k] = _value(given[k], env) if k in given else _value(default, cenv)
                rename = renamer(child.ports, el.nodes, el.name)
                for kind, rel, nodes, payload in self.body_rows(child, cenv):
                    if kind == "B":
                        payload = expr.map_nodes(payload, rename)
                    rows.append((kind, f"{el.name}.{rel}", tuple(rename(n) for n in nodes),
                                 payload))
            elif el.kind in "RC" or (el.kind == "I" and el.wave is None):
                rows.append((el.kind, el.name, el.nodes, _value(el.value, env)))
            elif el.kind == "B" and el.btype == "I":
                rows.append(("B", el.name, el.nodes, colfold(el.expr, env)))
            else:
                raise _Fallback
        return rows

    def instances(self, blk):
        """The parts of a run of instances and its node references, in flat order."""
        sub = self.c.subckts[blk.subckt]
        n = len(blk)
        env = dict(self.fl.globals)
        given = {p: blk.params[:, j] for j, p in enumerate(blk.pnames)}
        for k, default in sub.params:
            env[k] = given[k] if k in given else _value(default, env)
        rows = self.body_rows(sub, env)
        slots = {p: i for i, p in enumerate(sub.ports)}
        slots[GROUND] = len(sub.ports)
        internals = []
        for _, _, nodes, _ in rows:
            for nd in nodes:
                if nd not in slots:
                    slots[nd] = len(sub.ports) + 1 + len(internals)
                    internals.append(nd)
        cols = [np.asarray(blk.ports, np.int64), np.full((n, 1), -1, np.int64)]
        if internals:
            self.internal = True
            base = self.next_id
            self.next_id += n * len(internals)
            cols.append(base + np.arange(n * len(internals), dtype=np.int64).reshape(n, -1))
            self.name_parts.append(PathNames(blk.names, ["." + m for m in internals]))
        table = np.concatenate(cols, axis=1)
        pair = np.array([[slots[nd] for nd in nodes] for _, _, nodes, _ in rows], np.int64)
        ids = table[:, pair] if len(rows) else np.zeros((n, 0, 2), np.int64)  # (n, R, 2)
        parts = []
        for kind in "RCIB":
            js = [j for j, r in enumerate(rows) if r[0] == kind]
            if not js:
                continue
            names = PathNames(blk.names, ["." + rows[j][1] for j in js], kind.lower() + ".")
            a, b = ids[:, js, 0].ravel(), ids[:, js, 1].ravel()
            if kind != "B":
                values = np.column_stack([np.broadcast_to(rows[j][3], (n,)) for j in js])
                parts.append(_Part(kind, names, a, b, values.ravel().astype(float)))
                continue
            brows = []
            for j in js:
                shape, nodes_local = make_template(rows[j][3])
                if any(nd not in slots for nd in nodes_local):
                    raise _Fallback
                vin = table[:, [slots[nd] for nd in nodes_local]] if nodes_local else \
                    np.full((n, 1), -1, np.int64)
                brows.append((rows[j][3], shape, vin))
            parts.append(_Part("B", names, a, b, brows=brows))
        return parts, ids.ravel()

    # ----------------------------------------------------------- the whole circuit

    def run(self):
        c, fl = self.c, self.fl
        items = sorted([(e.line, 1, k) for k, e in enumerate(c.elements)]
                       + [(int(b.lines[0]), 0, k) for k, b in enumerate(c.blocks)])
        seq, refs = [], []  # parts and plain elements in flat order; node references
        for _, is_element, k in items:
            if is_element or c.blocks[k].kind != "X":
                if is_element:
                    out = []
                    fl.expand(c.elements[k], out)
                    seq.extend(out)
                    refs.append(self.refs_of(out))
                else:
                    blk = c.blocks[k]
                    seq.append(_Part(blk.kind, blk.names, blk.a, blk.b, blk.values))
                    refs.append(np.column_stack((blk.a, blk.b)).ravel())
                continue
            blk = c.blocks[k]
            try:
                parts, ids = self.instances(blk)
            except _Fallback:
                out = []
                for e in blk.elements(self.table):
                    fl.expand(e, out)
                seq.extend(out)
                refs.append(self.refs_of(out))
                continue
            seq.extend(parts)
            refs.append(ids)
        if self.internal and not self.distinct_names():
            raise _Fallback  # a named node is also an instance's internal node
        self.renumber(refs)
        return self.assemble(seq)

    def renumber(self, refs):
        """Final node numbers: order of first appearance in ``refs`` (ground stays -1)."""
        allrefs = np.concatenate(refs) if refs else np.zeros(0, np.int64)
        allrefs = allrefs[allrefs >= 0]
        uniq, first = np.unique(allrefs, return_index=True)
        order = uniq[np.argsort(first, kind="stable")]
        self.new = np.full(self.next_id + 1, -1, np.int64)  # [-1] stays -1: ground
        self.new[order] = np.arange(len(order))
        if len(order) == len(self.table) and np.array_equal(order, np.arange(len(order))):
            self.nodes = self.table
        else:
            names = [nm for part in self.name_parts for nm in part]
            self.nodes = [names[k] for k in order.tolist()]

    def distinct_names(self):
        """True when no node name has two provisional ids (an instance's internal node
        named in the netlist, ``x1.m``, is the same node)."""
        dotted = [n for part in self.name_parts if not isinstance(part, PathNames)
                  for n in part if "." in n]
        if not dotted:
            return True
        names = [n for part in self.name_parts for n in part]
        return len(set(names)) == len(names)

    def refs_of(self, elements):
        """Provisional ids of the plain ``elements``' nodes, in order."""
        return np.array([self.node_id(nd) for e in elements for nd in e.nodes], np.int64)

    def ids_of(self, e):
        """Final node numbers of plain element ``e``'s two nodes."""
        return [int(self.new[self.node_id(nd)]) for nd in e.nodes[:2]]

    def assemble(self, seq):
        c = self.c
        blocks, plain = [], []
        for kind in "RCI":
            part_block, rest = self.linear(kind, [p for p in seq if p.kind == kind])
            if part_block is not None:
                blocks.append(part_block)
            plain.extend(rest)
        bparts = [p for p in seq if p.kind == "B" and (isinstance(p, _Part) or p.btype == "I")]
        try:
            if any(not isinstance(p, _Part) for p in bparts):
                raise _Fallback
            if bparts:
                blocks.extend(self.bsources(bparts))
        except _Fallback:
            plain.extend(e for p in bparts for e in self.as_elements(p))
        plain.extend(p for p in seq if p.kind not in "RCI" and not (
            p.kind == "B" and (isinstance(p, _Part) or p.btype == "I")))
        for b in blocks:
            if b.kind == "R" and not np.all(b.values != 0):
                raise _Fallback  # the element path names the resistor and its line
        return Circuit(title=c.title, elements=tuple(plain), subckts={},
                       params=dict(c.params), tran=c.tran, options=dict(c.options),
                       ic=dict(c.ic), saves=c.saves, notes=c.notes, source=c.source,
                       models=dict(c.models), blocks=tuple(blocks), block_nodes=self.nodes)

    def as_elements(self, p):
        """Part or element ``p`` as elements (final node names), in flat order."""
        if not isinstance(p, _Part):
            return [p]
        if p.kind != "B":
            return list(Block(p.kind, p.names, self.new[p.a], self.new[p.b],
                              p.values).elements(self.nodes))
        name = (lambda k: GROUND if k < 0 else self.nodes[k])  # noqa: E731
        nb = len(p.brows)
        rows = []
        for _, tpl, vin in p.brows:
            cols = []
            rows.append((_leaves(tpl, cols), cols, self.new[vin]))
        out = []
        for k in range(len(p.a)):
            i, j = divmod(k, nb)
            shape, cols, vin = rows[j]
            ex = on_nodes(_filled(shape, [np.broadcast_to(c, (i + 1,))[i] for c in cols]),
                           [name(int(v)) for v in vin[i]])
            out.append(Element(p.names[k], "B", (name(int(self.new[p.a[k]])),
                                                 name(int(self.new[p.b[k]]))), expr=ex))
        return out

    def linear(self, kind, parts):
        """One block of ``kind`` (R, C, I) over ``parts`` in flat order, and the elements
        left out: for I, those from the first wave source on (the group keeps list
        order)."""
        if not parts:
            return None, []
        cut = len(parts)
        if kind == "I":
            cut = next((k for k, p in enumerate(parts)
                        if not isinstance(p, _Part) and p.wave is not None), len(parts))
        rest = [e for p in parts[cut:] for e in self.as_elements(p)]
        head = parts[:cut]
        if not head:
            return None, rest
        names, a, b, values = [], [], [], []
        for p in head:
            if isinstance(p, _Part):
                names.append(p.names)
                a.append(self.new[p.a])
                b.append(self.new[p.b])
                values.append(np.asarray(p.values, float))
            else:
                names.append([p.name])
                ia, ib = self.ids_of(p)
                a.append(np.array([ia], np.int64))
                b.append(np.array([ib], np.int64))
                values.append(np.array([float(p.value)]))
        names = names[0] if len(names) == 1 else Names(names)
        return Block(kind, names, np.concatenate(a), np.concatenate(b),
                     np.concatenate(values)), rest

    def bsources(self, parts):
        """B blocks over the B parts (flat order), grouped as ``group_bsources`` groups the
        same elements: one group per template (in order of first appearance), univariate
        abs-sum laws of one form (from one body row shape) merged with a law per element."""
        names, pos, neg = [], [], []
        segs = {}  # shape -> [(flat positions, number columns, vin, folded template)]
        offset = 0
        for p in parts:
            nb = len(p.brows)
            m = len(p.a) // nb
            for j, (_, tpl, vin) in enumerate(p.brows):
                cols = []
                shape = _leaves(tpl, cols, every=True)
                fpos = offset + np.arange(m, dtype=np.int64) * nb + j
                segs.setdefault(shape, []).append((fpos, cols, self.new[vin], tpl))
            names.append(p.names)
            pos.append(self.new[p.a])
            neg.append(self.new[p.b])
            offset += len(p.a)
        names = names[0] if len(names) == 1 else Names(names)
        pos, neg = np.concatenate(pos), np.concatenate(neg)
        # per shape: its elements' flat positions, their template groups (equal numbers:
        # one template; -0.0 is 0.0 as for dict keys), each group's earliest element and
        # its form (group_bsources' key: the law form, or the template alone)
        gfirst, gform, gshape, grep = [], [], [], []  # per group
        eflat, egroup = [], []  # per element
        shapes, form_ids = [], {}
        for shape, ss in segs.items():
            fpos = np.concatenate([s[0] for s in ss])
            m = len(fpos)
            ncol = len(ss[0][1])
            leaf = np.column_stack([np.concatenate([np.broadcast_to(s[1][k], (len(s[0]),))
                                                    for s in ss]) for k in range(ncol)]) \
                if ncol else np.zeros((m, 0))
            vin = np.concatenate([s[2] for s in ss])
            varying = [k for k in range(ncol) if not np.all(leaf[:, k] == leaf[0, k])]
            if varying:
                key = np.ascontiguousarray(leaf[:, varying] + 0.0).view(
                    np.dtype((np.void, 8 * len(varying)))).ravel()
                inv = np.unique(key, return_inverse=True)[1].ravel().astype(np.int64)
            else:
                inv = np.zeros(m, np.int64)
            count = int(inv.max()) + 1
            by = np.lexsort((fpos, inv))
            rep = by[np.searchsorted(inv[by], np.arange(count))]
            law = pwl_law(ss[0][3]) if vin.shape[1] == 1 else None
            lkey = law and (law[0], len(law[3]) if law[0] == "abs" else len(law[1]))
            forms = np.full(count, form_ids.setdefault(lkey, len(form_ids))) \
                if lkey and lkey[1] else np.full(count, -1)
            single = np.flatnonzero((forms < 0) | (vin[rep, 0] == -1))
            for g in single.tolist():  # a template of its own
                forms[g] = form_ids.setdefault(("single", len(form_ids)), len(form_ids))
            egroup.append(inv + len(gfirst))
            eflat.append(fpos)
            gfirst.extend(fpos[rep].tolist())
            gform.extend(forms.tolist())
            gshape.extend([len(shapes)] * count)
            grep.extend(rep.tolist())
            shapes.append((shape, leaf, vin, ss))
        eflat, egroup = np.concatenate(eflat), np.concatenate(egroup)
        gfirst, gform = np.array(gfirst, np.int64), np.array(gform, np.int64)
        gshape, grep = np.array(gshape, np.int64), np.array(grep, np.int64)
        ffirst = np.full(len(form_ids), np.iinfo(np.int64).max)
        np.minimum.at(ffirst, gform, gfirst)
        frank = np.empty(len(ffirst), np.int64)
        frank[np.argsort(ffirst, kind="stable")] = np.arange(len(ffirst))
        fkey = {v: k for k, v in form_ids.items()}
        gby = np.lexsort((gfirst, frank[gform]))  # groups by form, then first appearance
        gbounds = np.searchsorted(frank[gform][gby], np.arange(len(ffirst) + 1))
        eorder = np.lexsort((eflat, gfirst[egroup], frank[gform[egroup]]))
        ebounds = np.searchsorted(frank[gform[egroup]][eorder], np.arange(len(ffirst) + 1))
        starts = np.cumsum([0] + [len(s[1]) for s in shapes])
        out = []
        for k in range(len(ffirst)):
            groups = gby[gbounds[k]:gbounds[k + 1]]
            if not len(groups):
                continue
            sel = eorder[ebounds[k]:ebounds[k + 1]]  # indices into the element concatenation
            g0 = int(groups[0])
            si = int(gshape[g0])
            shape, leaf, vin, ss = shapes[si]
            template = _filled(shape, leaf[grep[g0]])
            rows, evin = None, vin[sel - starts[si]] if len(groups) == 1 else None
            if len(groups) > 1:
                if fkey[int(gform[g0])][0] != "abs":
                    raise _Fallback  # PWL tables of one form: not held in law rows
                reps = egroup[sel]
                which = np.unique(gshape[groups])
                rows = self.law_rows(shapes, starts, which, starts[gshape[reps]] + grep[reps])
                evin = np.full((starts[-1], 1), -1, np.int64)
                for w in which.tolist():
                    evin[starts[w]:starts[w + 1]] = shapes[w][2]
                evin = evin[sel]
            flat = eflat[sel]
            ordered = names if np.array_equal(flat, np.arange(len(pos))) else Picked(names, flat)
            out.append(Block("B", ordered, pos[flat], neg[flat], template=template,
                             vin=evin, rows=rows))
        return out

    @staticmethod
    def law_rows(shapes, starts, which, reps):
        """(a, b, c, x) of the laws of the elements ``reps`` (indices into the element
        concatenation of ``shapes``, all of the shapes ``which``), in that order."""
        flat = None
        for si in which.tolist():
            ss = shapes[si][3]
            laws = [pwl_law(seg[3]) for seg in ss]
            if flat is None:
                flat = [np.zeros(starts[-1]) for _ in range(2 + 2 * len(laws[0][3]))]
            for k, col in enumerate(flat):
                col[starts[si]:starts[si + 1]] = np.concatenate([np.broadcast_to(
                    law[1 + k] if k < 2 else law[3][(k - 2) // 2][(k - 2) % 2],
                    (len(seg[0]),)) for seg, law in zip(ss, laws)])
        flat = [col[reps] for col in flat]
        return (flat[0], flat[1], np.column_stack(flat[2::2]), np.column_stack(flat[3::2]))
