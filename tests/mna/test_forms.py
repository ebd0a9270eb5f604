"""The check that binds a circuit's forms (mna/forms.py): blocks and their elements."""

import numpy as np
import pytest

import cnnpath
from cnnpath.mna import Simulator, forms
from cnnpath.mna.system import System
from cnnpath.netlist.mismatch import Mismatch


@pytest.mark.parametrize("mismatch", [None, Mismatch(sigma_j=0.02, sigma_v=5e-3, sigma_g=0.05,
                                                     sigma_ib=0.01, seed=3)])
def test_compiled_blocks_give_the_element_system(mismatch):
    free = np.ones((6, 7), bool)
    free[3, 1:5] = False
    circuit = cnnpath.compile_map(free, (0, 0), tstop=50e-9, mismatch=mismatch)
    assert circuit.blocks and circuit.element_count <= forms.CHECK_MAX
    system = System(circuit)
    assert forms.differences(system, System(circuit.expanded())) == []
    Simulator(circuit)  # checks on construction


def test_a_difference_is_named():
    circuit = cnnpath.compile_map(np.ones((4, 4), bool), (0, 0), tstop=50e-9)
    system = System(circuit)
    system.cap.c = system.cap.c.copy()
    system.cap.c[2] *= 1 + 1e-15
    with pytest.raises(AssertionError, match=r"cap\.c differs"):
        forms.check_block_path(circuit, system)
    other = System(circuit)
    other.bgroups[0].names = list(other.bgroups[0].names)[::-1]
    assert forms.differences(other, System(circuit.expanded())) == [
        "bgroups[0]: element names or their order differ"]


def test_blocks_as_read_give_the_element_system(monkeypatch):
    """A compiled netlist read in columns (forced for a small one) and flattened through
    ``flatten_blocks``: the same system as its lines read one element each."""
    import io

    from cnnpath.netlist import columns
    from cnnpath.netlist.compile_map import write_map_netlist
    from cnnpath.netlist.flatten import flatten
    from cnnpath.netlist.maps import from_free
    from cnnpath.netlist.reader import read_text

    out = io.StringIO()
    write_map_netlist(from_free(np.ones((5, 5), bool), "t"), (0, 0), out, tstop=50e-9)
    monkeypatch.setattr(columns, "COLUMNS_FROM", 0)
    circuit = read_text(out.getvalue())
    assert forms.checkable(circuit) and all(b.lines is not None for b in circuit.blocks)
    flat = flatten(circuit)
    assert flat.blocks and not forms.checkable(flat)  # the engine's blocks: checked as read
    forms.check_block_path(circuit, System(flat))
    Simulator(circuit)
