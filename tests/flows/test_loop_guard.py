"""The loop guard: a walk that comes back to a cell in the same controller state (RC, the map
programmed, the target) would repeat its cycle until the iteration limit; the solve stops
there with ``reason`` "loop" and says where (``loop`` in the JSON). Sweeps and bench store
it (outcome ``loop``, or ``spurious-wave`` when a spurious wave led the walk)."""

import numpy as np
import pytest

from cnnpath.flows.bench_run import run_instance
from cnnpath.flows.cmd_solve import summary
from cnnpath.flows.controller import Timing
from cnnpath.flows.outcomes import OUTCOMES, outcome
from cnnpath.flows.solve import solve
from cnnpath.flows.sweep_report import outcome_table, summarise
from cnnpath.flows.sweep_run import run_case
from cnnpath.netlist.maps import from_free
from cnnpath.netlist.mismatch import Mismatch

# a wall (column 4, rows 1-5) between start 3,0 and target 3,8 on a 7 x 9 map
WALL = np.ones((7, 9), bool)
WALL[1:6, 4] = False
START, TARGET = (3, 0), (3, 8)
# the free cells fire by themselves (tests/flows/test_self_firing.py's FIRING_CHIP): the
# spurious wave leaves every neighbour high, the near-tie ranks lead the robot into the wall
FIRING_CHIP = dict(ib=23e-6, mismatch=Mismatch(sigma_j=0.1, seed=0))
# a nominal chip scanned every 50 ns (about 3 t_p): every neighbour is seen at once and the
# ranks alone choose, the same way
SLOW_SCAN = Timing(scan_period=50e-9)
# the walk both chips take: east to the wall, then back and forth between 3,3 and 2,3
CYCLE = [(3, 0), (3, 1), (3, 2), (3, 3), (2, 3), (3, 3)]


def wall():
    return from_free(WALL, "wall")


@pytest.mark.parametrize("mode", ["hardware", "one-wave"])
def test_a_spurious_wave_that_circles_stops_at_the_first_revisit(mode):
    """Without the guard this solve runs the 63 iterations of the limit, each re-arming the
    chip and its spurious wave; with it, 5."""
    res = solve(wall(), START, [TARGET], mode=mode, **FIRING_CHIP)
    assert res.path == CYCLE and res.iterations == 5 and not res.reached
    assert res.reason == "loop" and res.outcome == "spurious-wave"  # the wave led the walk
    assert res.to_json()["loop"] == {"cell": [3, 3], "first": 3, "again": 5}


@pytest.mark.parametrize("reset", ["ideal", "physical"])
def test_a_nominal_chip_that_circles_has_the_outcome_loop(reset):
    res = solve(wall(), START, [TARGET], mode="hardware", reset=reset, timing=SLOW_SCAN)
    assert res.spurious_steps == 0
    assert (res.path, res.reason, res.outcome) == (CYCLE, "loop", "loop")
    assert "loop" in OUTCOMES and outcome(False, "loop") == "loop"
    assert summary(res)[1] == ("the robot came back to 3,3 (path steps 3 and 5) in the same "
                               "controller state: the walk repeats a cycle, stopped there")


def test_one_wave_mode_decides_after_its_wave_died_out_as_hardware_does():
    """A scan period longer than the wave: the flood stops once the array is at rest, before
    the decision instant; nothing crosses later, so one-wave mode reads the hardware path."""
    one = solve(wall(), START, [TARGET], mode="one-wave", timing=SLOW_SCAN)
    hw = solve(wall(), START, [TARGET], mode="hardware", reset="ideal", timing=SLOW_SCAN)
    assert (one.path, one.reason) == (hw.path, hw.reason) == (CYCLE, "loop")


def test_with_moving_obstacles_the_frame_is_part_of_the_state():
    """Five frames (the same map): 3,3 at iterations 3 and 5 is met under frames 3 and 4, not
    a loop; 2,3 at iterations 4 and 6, both under the last frame, is."""
    res = solve([wall()] * 5, START, [TARGET], mode="hardware", reset="ideal",
                timing=SLOW_SCAN)
    assert res.path == CYCLE + [(2, 3)] and res.reason == "loop"
    assert res.extra["loop"] == {"cell": [2, 3], "first": 4, "again": 6}


def test_sweeps_and_bench_store_the_loop():
    case = dict(map="wall", start_row=3, start_col=0, target_row=3, target_col=8, ib=21e-6,
                sigma_j=0.0, sigma_v=0.0, sigma_g=0.0, sigma_ib=0.0, scan_period=50e-9,
                sample=0, seed=0)
    row = run_case(case, wall(), mode="hardware")
    assert (row["outcome"], row["error"], row["reached"]) == ("loop", "loop", 0)
    assert summarise([row])[0]["errors"] == 0  # a reason, not a failure
    assert "| loop |" in outcome_table([row]).splitlines()[0]
    inst = dict(scen="wall.scen", map="wall", index=0, bucket=0, start_row=3, start_col=0,
                target_row=3, target_col=8, height=7, width=9, scen_optimal=12.0)
    options = dict(mode="hardware", neighbours=4, ib=None, params=None, reset="ideal",
                   timing=dict(scan_period=50e-9), mismatch=None, diag_ron=None, gates=None)
    out = run_instance(inst, WALL, options)
    assert (out["outcome"], out["error"], out["reached"]) == ("loop", "loop", 0)
