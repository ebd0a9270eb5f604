"""Obstacle corners (netlist/corners.py): notches, the 4-neighbour corner bias in the circuit,
the netlist ngspice runs, mismatch draws and the 8-neighbour chip without it."""

import io

import numpy as np
import pytest

from cnnpath.devices.cell import load_params
from cnnpath.mna import Simulator
from cnnpath.netlist.compile_map import compile_map, make_spec, write_map_netlist
from cnnpath.netlist.corners import CORNER_BIAS_4, notches
from cnnpath.netlist.errors import MapError
from cnnpath.netlist.flatten import flatten
from cnnpath.netlist.maps import from_ascii
from cnnpath.netlist.mismatch import Mismatch
from cnnpath.netlist.reader import read_text
from literal_maps import ROOMLET as ROOMLET_TEXT
from ngspice_crossings import assert_engine_agrees, ngspice_crossings

PARAMS = load_params()
ROOMLET = from_ascii(ROOMLET_TEXT)
# a door at 2,3 in a wall along row 2, a straight wall along row 4 with the edge below it
WALLS = from_ascii(".......\n"
                   ".......\n"
                   "###.###\n"
                   ".......\n"
                   ".......\n", source="walls")


def biases(circuit, shape):
    b = [blk for blk in circuit.blocks if blk.kind == "I"][0]
    return np.asarray(b.values).reshape(shape)


def text(mapdata, target, **kw):
    buf = io.StringIO()
    write_map_netlist(mapdata, target, buf, **kw)
    return buf.getvalue()


def test_notches_count_the_obstacle_corners_between_free_axis_neighbours():
    n = notches(WALLS.free)
    # the cells on each side of the door turn two corners each; the door cell none
    assert n[1, 3] == 2 and n[3, 3] == 2 and n[2, 3] == 0
    # along a straight wall, along the array's edge and on open ground: none
    assert n[1, 1] == n[3, 0] == n[4, 2] == n[0, 3] == 0
    assert n[~WALLS.free].sum() == 0 and n.sum() == 4
    lone = from_ascii("...\n.#.\n...\n")  # the cells diagonal to a lone obstacle: one each
    assert notches(lone.free).tolist() == [[1, 0, 1], [0, 0, 0], [1, 0, 1]]


def test_four_neighbour_cells_are_biased_by_their_notches():
    c = compile_map(WALLS, (0, 0))
    want = PARAMS.ib * (1 + CORNER_BIAS_4 * notches(WALLS.free))
    np.testing.assert_array_equal(biases(c, WALLS.shape), want)
    # each cell starts at its own bias's V_L
    assert c.ic["n1_3"] == pytest.approx(PARAMS.stable_states(want[1, 3])[0], abs=1e-12)
    assert c.ic["n0_0"] == pytest.approx(PARAMS.stable_states()[0], abs=1e-12)
    plain = compile_map(WALLS, (0, 0), corner_bias=0)
    np.testing.assert_array_equal(biases(plain, WALLS.shape), PARAMS.ib)
    doubled = compile_map(WALLS, (0, 0), corner_bias=0.06)
    assert biases(doubled, WALLS.shape)[3, 3] == pytest.approx(PARAMS.ib * 1.12)


def test_the_defaults_and_the_refusals():
    assert make_spec(WALLS, (0, 0)).corner_bias == CORNER_BIAS_4
    assert make_spec(WALLS, (0, 0), neighbours=8).corner_bias == 0
    assert make_spec(WALLS, (0, 0), gates="mos").corner_bias == 0
    assert make_spec(WALLS, (0, 0), params=PARAMS).corner_bias == 0  # a given cell model
    assert make_spec(WALLS, (0, 0), ib=21e-6).corner_bias == CORNER_BIAS_4  # the cell's bias
    assert make_spec(WALLS, (0, 0), ib=22e-6).corner_bias == 0  # chosen at 21 uA only
    assert make_spec(WALLS, (0, 0), ib=22e-6, corner_bias=0.03).corner_bias == 0.03
    eight = compile_map(WALLS, (0, 0), neighbours=8)
    np.testing.assert_array_equal(biases(eight, WALLS.shape), 22e-6)
    with pytest.raises(MapError, match="must not be negative"):
        make_spec(WALLS, (0, 0), corner_bias=-0.01)
    with pytest.raises(MapError, match="2 notches is not bistable at the corner bias 0.2"):
        make_spec(WALLS, (0, 0), corner_bias=0.2)


def test_the_netlist_carries_each_cells_bias_and_reads_back_into_the_same_circuit():
    t = text(ROOMLET, (0, 0))
    assert "* corners (netlist/corners.py): each cell's bias I_B x (1 + 0.03 x its notches)" in t
    n = notches(ROOMLET.free)
    r, c = np.argwhere(n == n.max())[0]
    line = next(x for x in t.splitlines() if x.startswith(f"x{r}_{c} "))
    assert f"ibc={float(PARAMS.ib * (1 + 0.03 * n.max()))!r}" in line
    assert flatten(read_text(t)) == compile_map(ROOMLET, (0, 0)).expanded()
    # without it, the netlist of before: one bias parameter for every cell
    assert "ibc" not in text(ROOMLET, (0, 0), corner_bias=0)


def test_a_mismatch_draw_multiplies_the_corner_bias():
    m = Mismatch(sigma_ib=0.02, seed=3)
    got = biases(compile_map(ROOMLET, (0, 0), mismatch=m), ROOMLET.shape)
    draw = m.draw(ROOMLET.shape).ib_scale
    want = PARAMS.ib * (1 + CORNER_BIAS_4 * notches(ROOMLET.free)) * draw
    np.testing.assert_allclose(got, want, rtol=1e-15)
    back = flatten(read_text(text(ROOMLET, (0, 0), mismatch=m)))
    assert back == compile_map(ROOMLET, (0, 0), mismatch=m).expanded()


@pytest.mark.ngspice
def test_ngspice_agrees_on_a_corner_biased_chip(tmp_path):
    ng = ngspice_crossings(tmp_path, text(ROOMLET, (0, 0), tstop=1.5e-6))
    c = compile_map(ROOMLET, (0, 0), tstop=1.5e-6)
    sim = Simulator(c)
    res = sim.tran(c.tran.tstep, c.tran.tstop, crossing_level=1.2, record=False)
    plain = compile_map(ROOMLET, (0, 0), tstop=1.5e-6, corner_bias=0)
    psim = Simulator(plain)
    pres = psim.tran(plain.tran.tstep, plain.tran.tstop, crossing_level=1.2, record=False)
    crossed = assert_engine_agrees(ng, sim, res)
    assert len(crossed) == int(ROOMLET.free.sum())
    earlier = sum(t < pres.crossings[psim.node_index(n)] - 1e-9 for n, t in crossed.items())
    assert earlier > 0  # ngspice ran the corner bias: fronts round corners arrive sooner
