"""The invariant between a circuit's forms: blocks and their elements give the same system.

A ``Circuit`` holds ``Element`` objects and array ``Block``s (netlist/blocks.py: the
compiler's, or runs of lines as read); ``Circuit.expanded()`` writes the blocks out as the
elements they stand for. The engine's
``System`` (device groups of arrays) is built from either form, and the two must agree: the
same unknowns in the same order, the same groups with the same element names in the same
order, the same numbers in every array (then a run is the same bit for bit).
``check_block_path`` asserts it, building the element form's system beside the given one;
``Simulator`` runs it on circuits with blocks of up to ``CHECK_MAX`` elements (the element
form costs about 0.1 ms per element to build); larger ones are left to the tests
(tests/netlist/test_blocks.py, tests/netlist/test_read_blocks.py).
"""

from itertools import zip_longest

import numpy as np

CHECK_MAX = 500  # elements: circuits with blocks up to this size are checked when compiled
GROUPS = ("res", "cap", "vccs", "isrc", "vsrc", "mos")


def _arrays(obj):
    """The array attributes of ``obj`` (a group or a PWL law), by name."""
    return {k: v for k, v in vars(obj).items() if isinstance(v, np.ndarray)}


def _group_differences(label, a, b):
    if a is None or b is None:
        return [] if a is None and b is None else [f"{label}: only one form has it"]
    if list(a.names) != list(b.names):
        return [f"{label}: element names or their order differ"]
    out = []
    pairs = [(label, a, b)]
    if getattr(a, "pwl", None) is not None or getattr(b, "pwl", None) is not None:
        if getattr(a, "pwl", None) is None or getattr(b, "pwl", None) is None:
            return [f"{label}: a PWL law in one form only"]
        pairs.append((f"{label}.pwl", a.pwl, b.pwl))
    for name, x, y in pairs:
        xa, ya = _arrays(x), _arrays(y)
        for key in sorted(set(xa) | set(ya)):
            u, v = xa.get(key), ya.get(key)
            if u is None or v is None or u.shape != v.shape or not np.array_equal(u, v):
                out.append(f"{name}.{key} differs")
    return out


def differences(a, b):
    """How the systems ``a`` and ``b`` differ (empty when they agree)."""
    out = []
    if list(a.nodes) != list(b.nodes):
        out.append("the unknowns (nodes) differ")
    if list(a.branch_names) != list(b.branch_names):
        out.append("the branch currents differ")
    for name in GROUPS:
        out += _group_differences(name, getattr(a, name), getattr(b, name))
    for kind in ("bgroups", "bvgroups"):
        for k, (x, y) in enumerate(zip_longest(getattr(a, kind), getattr(b, kind))):
            out += _group_differences(f"{kind}[{k}]", x, y)
    return out


def checkable(circuit):
    """True when ``circuit`` has blocks that ``Circuit.expanded()`` writes out: blocks as
    read, or the compiler's grids (blocks that ``flatten_blocks`` made are checked as the
    read circuit they came from, when that is what the simulator is given)."""
    blocks = circuit.blocks
    return bool(blocks) and (all(b.lines is not None for b in blocks)
                             or all(hasattr(b.names, "shape") for b in blocks))


def check_block_path(circuit, system):
    """Assert that ``system``, built from ``circuit`` (compiled blocks, or blocks as read
    and flattened by ``netlist.flatten_blocks``), equals the system of the element path:
    ``circuit.expanded()``, flattened element by element where it has instances."""
    from cnnpath.netlist.flatten import flatten, needs_flatten

    from .system import System

    elements = circuit.expanded()
    if needs_flatten(elements):
        elements = flatten(elements)
    diff = differences(system, System(elements))
    assert not diff, "the block path differs from the element path: " + "; ".join(diff)
