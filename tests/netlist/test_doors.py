"""Doors in walls (netlist/doors.py): found in walls, not in clutter or corridors; their gates."""

import io

import numpy as np
import pytest

from cnnpath.netlist.compile_map import compile_map, make_spec, write_map_netlist
from cnnpath.netlist.couplings import DIAG_RON, R_ON, mirror_conductance, with_mirror
from cnnpath.netlist.doors import DOOR_GAIN_8, doors
from cnnpath.netlist.errors import MapError
from cnnpath.netlist.maps import from_ascii

# two rooms joined by a door at 3,4 in a wall along column 4 (passed east-west), and a
# door at 6,2 in a wall along row 6 (passed north-south)
ROOMS = from_ascii("....#....\n"
                   "....#....\n"
                   "....#....\n"
                   ".........\n"
                   "....#....\n"
                   "....#....\n"
                   "##.######\n"
                   ".........\n"
                   ".........\n", source="rooms")
# scattered obstacles: 2,3 passes between the lone obstacles 2,2 and 2,4 (north-south);
# 6,6 between 5,6 and 7,6 (east-west): one-cell openings, none in a wall
CLUTTER = from_ascii(".........\n"
                     ".........\n"
                     "..#.#....\n"
                     ".........\n"
                     ".........\n"
                     "......#..\n"
                     ".........\n"
                     "......#..\n"
                     ".........\n"
                     ".........\n", source="clutter")
# a one-cell corridor between long walls: every cell is an opening, none opens into a room
CORRIDOR = from_ascii("#######\n"
                      ".......\n"
                      "#######\n", source="corridor")


def test_a_door_in_a_wall_is_found_and_its_orientation_told():
    ns, ew = doors(ROOMS.free)
    assert np.argwhere(ew).tolist() == [[3, 4]]
    assert np.argwhere(ns).tolist() == [[6, 2]]


def test_a_gap_in_clutter_and_a_corridor_are_not_doors():
    for m in (CLUTTER, CORRIDOR):
        ns, ew = doors(m.free)
        assert not ns.any() and not ew.any(), m.source
    # the openings are there: with walls only one cell long each side the clutter's gaps pass
    ns, ew = doors(CLUTTER.free, run=1)
    assert np.argwhere(ns).tolist() == [[2, 3]] and np.argwhere(ew).tolist() == [[6, 6]]


def test_eight_neighbours_strengthen_the_gates_through_doors_only():
    c = compile_map(ROOMS, (0, 0), neighbours=8)
    got = {e.name: e.value for e in c.expanded().elements if e.kind == "R"}
    plain = compile_map(ROOMS, (0, 0), neighbours=8, door_gain=1.0)
    base = {e.name: e.value for e in plain.expanded().elements if e.kind == "R"}
    gh, gv = mirror_conductance(ROOMS.free, DIAG_RON)
    through = {"rh3_3", "rh3_4", "rv5_2", "rv6_2"}
    for name in through:  # the door's two axis gates: R_on / gain (no wall mirror beside them)
        assert got[name] == pytest.approx(R_ON / DOOR_GAIN_8)
        assert base[name] == pytest.approx(R_ON)
    assert {n for n in got if got[n] != base[n]} == through
    assert base["rh0_0"] == pytest.approx(with_mirror(np.array(R_ON), gh[0, 0]))


def test_four_neighbours_and_mos_gates_have_no_door_gain():
    assert make_spec(ROOMS, (0, 0)).door_gain == 1.0
    assert make_spec(ROOMS, (0, 0), neighbours=8).door_gain == DOOR_GAIN_8
    assert make_spec(ROOMS, (0, 0), neighbours=8, gates="mos").door_gain == 1.0
    four = compile_map(ROOMS, (0, 0))
    assert all(e.value == R_ON for e in four.expanded().elements
               if e.kind == "R" and e.name[:2] in ("rh", "rv") and e.value < 1e6)
    with pytest.raises(MapError, match="resistor gates only"):
        make_spec(ROOMS, (0, 0), neighbours=8, gates="mos", door_gain=2.0)
    with pytest.raises(MapError, match="door gain must be positive"):
        make_spec(ROOMS, (0, 0), neighbours=8, door_gain=0.0)


def test_the_netlist_names_the_door_gain_and_writes_the_compiled_values():
    buf = io.StringIO()
    write_map_netlist(ROOMS, (0, 0), buf, neighbours=8)
    text = buf.getvalue()
    assert f"through each one-cell door {DOOR_GAIN_8:g} times as conductive" in text
    line = next(x for x in text.splitlines() if x.startswith("rh3_3 "))
    assert float(line.split()[-1]) == pytest.approx(R_ON / DOOR_GAIN_8)
    buf = io.StringIO()
    write_map_netlist(ROOMS, (0, 0), buf)
    assert "one-cell door" not in buf.getvalue()
