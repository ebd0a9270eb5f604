"""Mismatched chips are simulated, never refused: a cell a draw leaves without a low state
fires by itself or is held down by its neighbours, and the solve says what happened
(``outcome``); the winner scan never picks an obstacle (the controller knows its map)."""

import numpy as np
import pytest

from cnnpath.flows.controller import neighbours
from cnnpath.flows.outcomes import OUTCOMES
from cnnpath.flows.solve import read_path, solve
from cnnpath.netlist.compile_map import compile_map, make_spec
from cnnpath.netlist.maps import from_free
from cnnpath.netlist.mismatch import Mismatch

# a corridor (row 1) between two obstacle rows; seed 1 at 21 uA, sigma_j 10 %: every free
# cell bistable, obstacle cells 2,0 and 2,6 without a low state (checked below)
CORRIDOR = np.zeros((3, 9), bool)
CORRIDOR[1] = True
OBSTACLE_CHIP = dict(ib=21e-6, mismatch=Mismatch(sigma_j=0.1, seed=1))
# a free 7 x 9 map at 23 uA, sigma_j 10 %, seed 0: self-firing free cells that fire
FREE = np.ones((7, 9), bool)
FIRING_CHIP = dict(ib=23e-6, mismatch=Mismatch(sigma_j=0.1, seed=0))


def self_firing(free, target, chip):
    m = from_free(free, "map")
    c = make_spec(m, target, ib=chip["ib"], mismatch=chip["mismatch"]).cells(m.free)
    return np.zeros(free.shape, bool) if c.self_firing is None else c.self_firing


def test_the_draws_are_what_the_tests_say():
    f = self_firing(CORRIDOR, (1, 8), OBSTACLE_CHIP)
    assert not (f & CORRIDOR).any() and f[2, 0] and f[2, 6]
    assert (self_firing(FREE, (3, 8), FIRING_CHIP) & FREE).sum() >= 10


def test_a_chip_with_a_self_firing_obstacle_cell_compiles_and_starts_it_at_its_peak():
    m = from_free(CORRIDOR, "corridor")
    c = compile_map(m, (1, 8), **OBSTACLE_CHIP)  # not refused
    spec = make_spec(m, (1, 8), **OBSTACLE_CHIP)
    d = spec.mismatch.draw(m.shape)
    peak = spec.params.peak[0]
    assert c.ic["n2_0"] == pytest.approx(peak + d.v_shift[2, 0])
    vl = spec.cells(m.free).vl
    assert c.ic["n1_3"] == vl[1, 3] < peak


@pytest.mark.parametrize("mode", ["one-wave", "hardware"])
def test_a_high_obstacle_cell_beside_the_path_is_never_the_winner(mode):
    """The obstacle cell 2,0 beside the start sits above V_W from the start of the wave: a
    scan that read it would step into it at once; the controller's does not."""
    m = from_free(CORRIDOR, "corridor")
    res = solve(m, (1, 0), [(1, 8)], mode=mode, **OBSTACLE_CHIP)
    assert res.path == [(1, c) for c in range(9)]
    assert res.outcome == "optimal" and res.spurious_steps == 0
    if mode == "one-wave":
        assert res.crossings[2, 0] == 0.0  # high when the stimulus began
        unmasked, _, _ = read_path(res.crossings, (1, 0), (1, 8), 1e-9, free=None)
        assert unmasked[1] == (2, 0)  # the same wave read without the mask


def test_the_scan_lists_no_obstacle_neighbour():
    free = np.ones((5, 5), bool)
    free[1, 2] = free[2, 3] = free[3, 3] = False
    for n in (4, 8):
        cells, _ = neighbours((2, 2), free.shape, n, free)
        assert cells and all(free[c] for c in cells)
        assert (1, 2) in neighbours((2, 2), free.shape, n)[0]  # listed without the map


@pytest.mark.parametrize("mode", ["one-wave", "hardware"])
def test_a_chip_whose_free_cells_fire_by_themselves_is_simulated_as_a_spurious_wave(mode):
    """Armed (physical: from power-up and after each reset; ideal: from each cell's low state
    or peak), the self-firing cells launch a wave before the stimulus: every winner had
    switched before it, and the outcome says so whether or not the walk ends at the target."""
    m = from_free(FREE, "free")
    res = solve(m, (3, 0), [(3, 8)], mode=mode, **FIRING_CHIP)
    assert res.outcome == "spurious-wave" and res.outcome in OUTCOMES
    assert res.spurious_steps == res.iterations > 0
    assert res.hardware_time["settling"] > 0  # the arming ran, it was not assumed
    doc = res.to_json()
    assert doc["outcome"] == "spurious-wave" and doc["reached"] == res.reached
    if mode == "one-wave":
        assert (res.crossings == 0).all()  # the whole array high when the stimulus began


def test_a_self_firing_cell_its_neighbours_hold_down_does_not_mislead():
    """Seed 2 has self-firing free cells too, but their neighbours hold them below J's peak:
    the arming comes to rest low and the target's wave finds the optimal path."""
    chip = dict(FIRING_CHIP, mismatch=Mismatch(sigma_j=0.1, seed=2))
    assert (self_firing(FREE, (3, 8), chip) & FREE).any()
    res = solve(from_free(FREE, "free"), (3, 0), [(3, 8)], **chip)
    assert res.outcome == "optimal" and res.spurious_steps == 0


def test_the_ideal_reset_of_a_mismatched_chip_arms_to_its_coupled_rest():
    """Set at their own V_L, coupled cells with other laws are not at rest (each neighbour
    pulls a few mV): the ideal reset sets the chip at its coupled rest at once, the state
    the physical arming reaches, at no chip time."""
    from cnnpath.flows.controller import Chip

    m = from_free(FREE, "free")
    chip = dict(ib=21e-6, mismatch=Mismatch(sigma_j=0.03, sigma_v=0.02, seed=0))
    ideal, physical = Chip(m, [(3, 8)], reset="ideal", **chip), Chip(m, [(3, 8)], **chip)
    t_ideal, t_physical = ideal.arm(), physical.arm()
    cells = ideal.nodes.ravel()
    rest = ideal.x[cells]
    assert np.abs(rest - ideal.vl).max() > 1e-3  # the coupled rest is not the own V_L
    assert np.abs(rest - physical.x[cells]).max() < 1e-5
    assert t_ideal == 0.0 < t_physical and ideal.arming_stats["rests_exact"] == 1
    nominal = Chip(m, [(3, 8)], reset="ideal", ib=21e-6)
    assert nominal.arm() == 0.0 and np.all(nominal.x[cells] == nominal.vl)
