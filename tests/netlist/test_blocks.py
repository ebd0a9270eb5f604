"""Elements held in arrays (netlist/blocks.py): names, lookups, and the same simulation."""

import numpy as np
import pytest

from cnnpath.mna import Simulator
from cnnpath.netlist.blocks import GridCells, GridNames, Names, NameIndex
from cnnpath.netlist.compile_map import compile_map
from cnnpath.netlist.maps import from_free
from cnnpath.netlist.mismatch import Mismatch


def test_grid_names_format_and_parse_back():
    g = GridNames("rh{}_{}", (3, 4))
    assert len(g) == 12 and g[0] == "rh0_0" and g[5] == "rh1_1" and g[-1] == "rh2_3"
    assert list(g)[7] == g[7] and g[2:4] == ["rh0_2", "rh0_3"]
    assert [g.position(n) for n in ("rh2_3", "rh1_1", "rh3_0", "rh0_4", "rh01_1", "x0_0")] == \
        [11, 5, None, None, None, None]
    with pytest.raises(IndexError):
        g[12]


def test_names_look_up_every_part_without_a_table_for_grids():
    n = Names([GridNames("n{}_{}", (2, 2)), [], ["nclamp", "x"]])
    idx = NameIndex(n)
    assert len(idx) == 6 and list(n) == ["n0_0", "n0_1", "n1_0", "n1_1", "nclamp", "x"]
    assert idx["n1_0"] == 2 and idx["x"] == 5 and "n2_0" not in idx and idx.get("y") is None
    assert idx.positions(["x", "n0_1"]).tolist() == [5, 1]
    cells = GridCells.of_rows(GridNames("n{}_{}", (2, 2)), [1])
    assert idx.positions(cells).tolist() == [2, 3]
    with pytest.raises(KeyError):
        idx.positions(["n0_0", "nope"])


@pytest.mark.parametrize("mismatch", [None, Mismatch(sigma_j=0.02, sigma_v=5e-3, sigma_g=0.05,
                                                     sigma_ib=0.01, seed=4)])
def test_a_block_circuit_simulates_exactly_as_its_elements(mismatch):
    free = np.ones((6, 7), bool)
    free[2, 1:5] = False
    c = compile_map(from_free(free, "t"), (0, 0), tstop=400e-9, mismatch=mismatch)
    flat = c.expanded()
    assert c.blocks and not flat.blocks and c == flat
    assert c.element_count == len(flat.elements)
    runs = []
    for circuit in (c, flat):
        sim = Simulator(circuit)
        res = sim.tran(circuit.tran.tstep, circuit.tran.tstop, uic=True, crossing_level=1.2)
        runs.append((list(sim.nodes), res.time, res.states, res.crossings))
    (n1, t1, x1, c1), (n2, t2, x2, c2) = runs
    assert n1 == n2
    np.testing.assert_array_equal(t1, t2)
    np.testing.assert_array_equal(x1, x2)  # bit for bit: the same unknowns, groups and order
    np.testing.assert_array_equal(c1, c2)
    assert np.isfinite(c1).sum() > 30  # the wave went somewhere
