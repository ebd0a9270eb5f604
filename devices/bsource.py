"""Behavioural (B) current sources grouped by expression template.

Elements whose expressions are identical up to their node names form one group; a group is
evaluated with one vectorised call per Newton iteration. Univariate PWL laws that differ only
in their numbers (the cells of a mismatched chip) form one group too, with a law per element
(``devices.pwl.PwlRows``). Current flows from the first node
through the source to the second (``I=`` sources). ``V=`` sources are handled by the
compiler with a branch unknown and reuse the same evaluation.
"""

import numpy as np

from cnnpath.netlist.blocks import as_names
from cnnpath.netlist.templates import law_expr

from .bcompile import compile_template
from .expression import evaluate, make_template, pwl_law, pwl_table
from .pwl import PwlEvaluator, PwlRows


class BGroup:
    """Elements sharing one template: ``pos``, ``neg`` output nodes, ``vin`` (m, k) inputs.

    ``laws``: a ``PwlRows`` of the elements' own univariate laws (then ``template`` is the
    first element's and only names the group's form)."""

    def __init__(self, template, names, pos, neg, vin, laws=None):
        self.template = template
        self.names = as_names(names)
        self.pos = np.asarray(pos, dtype=np.int64)
        self.neg = np.asarray(neg, dtype=np.int64)
        self.vin = np.asarray(vin, dtype=np.int64).reshape(len(self.names), -1)
        if laws is not None:
            self._pwl = laws
        else:
            table = pwl_table(template) if self.vin.shape[1] == 1 else None
            self._pwl = PwlEvaluator(*table) if table is not None else None
        self._window = as_slice(self.vin[:, 0]) if self._pwl is not None else None
        self._der = (None, None)  # (slopes, their (m, 1) view): the same object while unchanged
        self._compiled = None  # the template's compiled function (False: none), on first use

    def __getstate__(self):
        state = dict(self.__dict__)
        state["_compiled"] = None  # built again where it is used (a function made by exec)
        state.pop("_columns", None)
        return state

    @property
    def pwl(self):
        """The group's PWL law (a ``PwlEvaluator``, or ``PwlRows`` of one law per element), or
        None when it evaluates its template."""
        return self._pwl

    @property
    def window(self):
        """The unknowns a PWL group reads as a slice (element k the slice's k-th), or None."""
        return self._window

    def der_of(self, slope):
        """The derivative array (m, 1) of a PWL group with these slopes (``eval``'s: the same
        object while the slopes are the same array)."""
        if self._der[0] is not slope:
            self._der = (slope, slope[:, None])
        return self._der[1]

    def use_kernels(self, kernels):
        """Let a shared PWL law use compiled kernels (``PwlEvaluator.kernels``)."""
        if self._pwl is not None and not isinstance(self._pwl, PwlRows):
            self._pwl.kernels = kernels

    @property
    def nvars(self):
        return self.vin.shape[1]

    def kernel(self):
        """(the compiled template without its own errstate, the input columns), or None for a
        PWL law or a template that is walked: ``kernel[0]([x_ext[c] for c in kernel[1]])``
        is ``eval(x_ext)`` under ``np.errstate(all="ignore")``."""
        if self._pwl is not None:
            return None
        self._compile()
        return (self._compiled.bare, self._columns) if self._compiled else None

    def _compile(self):
        if self._compiled is None:
            self._compiled = compile_template(self.template, self.nvars) or False
            # the input columns, contiguous: each a plain gather (the same values)
            self._columns = [np.ascontiguousarray(self.vin[:, j], np.intp)
                             for j in range(self.nvars)]

    def eval(self, x_ext):
        """Currents (m,) and derivatives (m, k) at the unknown vector ``x_ext`` (ground last).

        A derivative array is never changed once returned, and is a new array whenever its
        values may differ; a PWL group returns the same array again while its slopes are
        unchanged (``PwlEvaluator`` keeps them)."""
        if self._pwl is not None:
            x = x_ext[self._window] if self._window is not None else x_ext[self.vin[:, 0]]
            val, slope = self._pwl(x)
            return val, self.der_of(slope)
        self._compile()
        vals = [x_ext[c] for c in self._columns]
        if self._compiled:
            return self._compiled(vals)
        val, der = evaluate(self.template, vals)
        m = len(self.names)
        d = np.column_stack([np.zeros(m) if x is None else np.broadcast_to(x, (m,)) for x in der]) \
            if der else np.zeros((m, 0))
        return np.broadcast_to(val, (m,)).astype(float), d


def as_slice(idx):
    """``slice(a, b)`` when ``idx`` is ``arange(a, b)`` with a >= 0 (a view instead of a
    gather: every cell of an array reads its own node), else None."""
    if len(idx) and idx[0] >= 0 and np.array_equal(idx, np.arange(idx[0], idx[0] + len(idx))):
        return slice(int(idx[0]), int(idx[0]) + len(idx))
    return None


def group_bsources(elements, index_of):
    """Group B ``I=`` elements by template. ``index_of(node) -> unknown index (-1 ground)``."""
    by_key = {}
    for el in elements:
        tpl, nodes = make_template(el.expr)
        entry = by_key.setdefault(tpl, ([], [], [], []))
        entry[0].append(el.name)
        entry[1].append(index_of(el.nodes[0]))
        entry[2].append(index_of(el.nodes[1]))
        entry[3].append([index_of(n) for n in nodes] or [-1])
    # univariate PWL laws of one form that differ in their numbers: one group, a law each
    forms = {}
    for tpl, entry in by_key.items():
        law = pwl_law(tpl) if len(entry[3][0]) == 1 and entry[3][0] != [-1] else None
        key = law and (law[0], len(law[3]) if law[0] == "abs" else len(law[1]))
        key = key if key and key[1] else None  # a law without kinks: not worth a table
        forms.setdefault(key or ("single", tpl), []).append((tpl, entry, law))
    groups = []
    for key, members in forms.items():
        if len(members) == 1:
            groups.append(BGroup(members[0][0], *members[0][1]))
            continue
        merged = [[v for m in members for v in m[1][j]] for j in range(4)]
        groups.append(BGroup(members[0][0], *merged, laws=_rows(members)))
    return groups


def _rows(members):
    """The ``PwlRows`` of groups of one law form, each group's law repeated per element."""
    count = [len(entry[0]) for _, entry, _ in members]
    laws = [law for _, _, law in members]
    if laws[0][0] == "table":
        xs, ys = (np.repeat(np.array([law[j] for law in laws], float), count, axis=0)
                  for j in (1, 2))
        return PwlRows.from_tables(xs, ys)
    a, b = (np.repeat(np.array([law[j] for law in laws], float), count) for j in (1, 2))
    terms = np.repeat(np.array([law[3] for law in laws], float).reshape(len(laws), -1, 2),
                      count, axis=0)
    return PwlRows.from_abs_sums(a, b, terms[:, :, 0], terms[:, :, 1])


def block_group(block):
    """The ``BGroup`` of a B ``Block`` (``netlist.blocks.Block``): the group
    ``group_bsources`` makes of the same elements. Cell laws: one shared law when every
    element's is the nominal one, else a ``PwlRows`` of each element's own; a ``template``
    block: that template on its ``vin`` nodes, with a ``PwlRows`` of its law ``rows``."""
    if block.template is not None:
        laws = None if block.rows is None else PwlRows.from_abs_sums(*block.rows)
        return BGroup(block.template, block.names, block.a, block.b, block.vin, laws=laws)

    a = np.asarray(block.a, dtype=np.int64)
    template = make_template(law_expr(block.law, "n"))[0]
    own = [v for v, same in ((block.scale, 1.0), (block.shift, 0.0))
           if v is not None and np.any(np.asarray(v) != same)]
    laws = PwlRows.from_abs_sums(*block.law_arrays()) if own else None
    return BGroup(template, block.names, a, block.b, a[:, None], laws=laws)
