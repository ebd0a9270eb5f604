"""Compiled arrays of one structure side by side: one circuit of disconnected blocks.

``stack_circuits`` puts K compiled arrays of the same shape (h, w), built by
``compile_map.compile_circuit`` (cells, bias, law and resistor gates in blocks, plain elements
on the cells' nodes), under one another as one (K h, w) array: array k's cell (r, c) is
cell (k h + r, c) of the stack and its element ``name`` of a block is that block's element
at the same offset. The gates that would join array k's last row to array k + 1's first
(the blocks of h - 1 rows: vertical and diagonal gates) are there as filler elements from
ground to ground, which stamp nothing: the stack's matrix is block-diagonal, each block the
matrix of one array. A plain element ``e`` of array k is ``e_k<k>`` on the stacked nodes. The stack keeps the
first array's ``.param`` values (a compiled array's are notes: its elements hold the values)
and the longest ``.tran``.
"""

from dataclasses import replace

import numpy as np

from .blocks import Block, GridNames, NodeValues
from .model import GROUND

FILLER_OHMS = 1.0  # the value of a filler gate (ground to ground: no stamp, no current)


class StackError(ValueError):
    """Circuits that cannot be stacked (a different structure; the message says which)."""


def stacked_name(name, k):
    """The name of array ``k``'s plain element ``name`` in the stack."""
    return f"{name}_k{k}"


def stack_circuits(circuits):
    """One circuit of the compiled arrays ``circuits`` (same shape and blocks) side by side,
    as the module says; raise StackError when they differ in structure."""
    circuits = list(circuits)
    if not circuits:
        raise StackError("no circuit to stack")
    first = circuits[0]
    nodes = first.block_nodes
    if not isinstance(nodes, GridNames):
        raise StackError("only compiled arrays (block nodes on a grid) can be stacked")
    h, w = nodes.shape
    for c in circuits[1:]:
        if c.block_nodes != nodes or len(c.blocks) != len(first.blocks):
            raise StackError("the arrays differ in shape or blocks")
        if c.options != first.options or c.models != first.models:
            raise StackError("the arrays differ in options or models")
    n = h * w
    blocks = tuple(_stack_block([c.blocks[j] for c in circuits], h, n)
                   for j in range(len(first.blocks)))
    grid = GridNames(nodes.fmt, (len(circuits) * h, w))
    elements = tuple(_stack_element(e, k, nodes, h) for k, c in enumerate(circuits)
                     for e in c.elements)
    ic = {}
    if first.ic:
        if not all(isinstance(c.ic, NodeValues) and c.ic.grid == nodes for c in circuits):
            raise StackError("the arrays' initial conditions are not on their cells")
        ic = NodeValues(grid, np.concatenate([c.ic.values for c in circuits]))
    tran = max((c.tran for c in circuits if c.tran is not None), default=None,
               key=lambda a: a.tstop)
    return replace(first, title=f"{len(circuits)} arrays of {h}x{w} side by side",
                   elements=elements, blocks=blocks, block_nodes=grid, ic=ic, tran=tran,
                   comments=())


def _stack_block(parts, h, n):
    """One block of the stack from array k's block ``parts[k]``: K h rows of cells (or K h - 1
    of gates between rows, filler gates between the arrays)."""
    b0 = parts[0]
    names = b0.names
    if not isinstance(names, GridNames) or b0.template is not None or b0.lines is not None:
        raise StackError(f"block {b0.kind} {getattr(names, 'fmt', '')} is not a grid block")
    for b in parts[1:]:
        if (b.kind, b.names, b.law) != (b0.kind, names, b0.law):
            raise StackError(f"the arrays' blocks {names.fmt} differ")
    rows, cols = names.shape
    if rows not in (h, h - 1):
        raise StackError(f"block {names.fmt} has {rows} rows, not {h} or {h - 1}")
    gap = rows == h - 1  # gates between rows: a filler row between two arrays
    if gap and b0.kind != "R":
        raise StackError(f"block {names.fmt} joins rows but is not a resistor block")
    fill = np.full(cols if gap else 0, -1, dtype=np.int64)

    def join(arrays, filler):
        out = []
        for k, x in enumerate(arrays):
            if k and gap:
                out.append(filler)
            out.append(x)
        return np.concatenate(out)

    def nodes(field):
        return join([np.where(getattr(b, field) >= 0, getattr(b, field) + k * n, -1)
                     for k, b in enumerate(parts)], fill)

    def per_element(field, neutral):
        if all(getattr(b, field) is None for b in parts):
            return None
        return join([np.full(len(b), neutral) if getattr(b, field) is None
                     else np.asarray(getattr(b, field), float) for b in parts],
                    np.full(cols if gap else 0, neutral))

    k_rows = len(parts) * h - (1 if gap else 0)
    values = None if b0.values is None else join(
        [np.asarray(b.values, float) for b in parts], np.full(fill.size, FILLER_OHMS))
    return Block(b0.kind, GridNames(names.fmt, (k_rows, cols)), nodes("a"), nodes("b"),
                 values, law=b0.law, scale=per_element("scale", 1.0),
                 shift=per_element("shift", 0.0))


def _stack_element(e, k, nodes, h):
    """Array ``k``'s plain element ``e`` on the stacked nodes (cell nodes or ground only)."""
    out = []
    for nd in e.nodes:
        if nd == GROUND:
            out.append(nd)
            continue
        pos = nodes.position(nd)
        if pos is None:
            raise StackError(f"element {e.name} is on node {nd}, not a cell of the array")
        r, c = divmod(pos, nodes.shape[1])
        out.append(nodes.fmt.format(k * h + r, c))
    return replace(e, name=stacked_name(e.name, k), nodes=tuple(out))

