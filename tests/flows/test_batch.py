"""Many chips at once (flows/batch.py): chips solved side by side as one system have the
path, outcome and winners they have alone, and crossing times within the crossing tolerance
max(0.5 ns, 0.3 % of the crossing time) of them; the stacked circuit is block-diagonal."""

import numpy as np
import pytest

from cnnpath.flows.batch import solve_batch
from cnnpath.flows.solve import solve_one_wave
from cnnpath.mna import Simulator
from cnnpath.netlist.compile_map import compile_map
from cnnpath.netlist.errors import CnnpathError
from cnnpath.netlist.maps import from_ascii, load_map
from cnnpath.netlist.mismatch import Mismatch
from cnnpath.netlist.stack import StackError, stack_circuits
from literal_maps import ROOMLET

# the roomlet with its left column walled off below row 4: 8,0 is cut off from the target
WALLED = ROOMLET.replace("##.#.###.", "######.#.", 1).replace("...#...#.", ".#.#...#.", 1)


def tolerance(t):
    return np.maximum(0.5e-9, 0.003 * np.abs(t))


def agree(alone, batched):
    """Assert that ``batched`` (a SolveResult from a batch) is ``alone``'s solve."""
    assert (batched.path, batched.outcome, batched.reached, batched.reason) == \
        (alone.path, alone.outcome, alone.reached, alone.reason)
    wa = [(it.winner, it.rc) for it in alone.per_iteration]
    assert [(it.winner, it.rc) for it in batched.per_iteration] == wa
    a, b = alone.crossings, batched.crossings
    both = np.isfinite(a) & np.isfinite(b)
    assert both.any()
    assert np.all(np.abs(a[both] - b[both]) <= tolerance(a[both]))
    # a cell crossed in one run only crossed after the last winner was decided: the batch
    # cuts a chip's wave at its own stop, at one of the batch's points
    decided = max((it.wave + it.detection for it in alone.per_iteration
                   if it.winner is not None), default=0.0)
    one = np.isfinite(a) != np.isfinite(b)
    assert np.all(np.where(np.isfinite(a), a, b)[one] > decided)


def problems():
    room, walled = from_ascii(ROOMLET, "roomlet"), from_ascii(WALLED, "walled")
    return [
        dict(mapdata=room, starts=[(8, 0)], target=(0, 0), ib=21e-6),  # nominal
        dict(mapdata=room, starts=[(4, 8)], target=(0, 0), ib=20e-6,
             mismatch=Mismatch(sigma_j=0.03, sigma_g=0.05, seed=1)),
        dict(mapdata=room, starts=[(8, 0), (4, 8)], target=(8, 8), ib=22e-6,
             mismatch=Mismatch(sigma_j=0.03, sigma_v=0.02, seed=2)),
        # cells without a low state fire while the chip is armed (a spurious wave): solved
        # alone beside the batch
        dict(mapdata=room, starts=[(8, 0)], target=(0, 0), ib=23e-6,
             mismatch=Mismatch(sigma_j=0.1, seed=0)),
        dict(mapdata=walled, starts=[(8, 0)], target=(0, 0), ib=21e-6,
             mismatch=Mismatch(sigma_g=0.05, seed=3)),  # no path: the wave dies out
        dict(mapdata=room, starts=[(0, 0)], target=(0, 0), ib=21e-6),  # at the target
    ]


def test_every_chip_of_a_batch_is_solved_as_alone():
    probs = problems()
    alone = [solve_one_wave(**p) for p in probs]
    got = solve_batch(probs)
    outcomes = set()
    for a, b in zip(alone, got):
        assert len(a) == len(b)
        for ra, rb in zip(a, b):
            outcomes.add(ra.outcome)
            if ra.crossings is None:
                assert rb.crossings is None and rb.path == ra.path
                continue
            agree(ra, rb)
            assert rb.engine.get("batch") == (None if ra.outcome == "spurious-wave"
                                              else len(probs) - 1)
            if ra.outcome != "spurious-wave":  # set at their exact rest, no arming charged
                assert rb.engine["rests_exact"] == 1 and rb.engine["rests_simulated"] == 0
                assert rb.hardware_time["settling"] == ra.hardware_time["settling"] == 0.0
    # the batch covers a path, a spurious wave and no path
    assert {"optimal", "spurious-wave", "no-path"} <= outcomes, outcomes
    assert got[4][0].reason == "no path" and not got[4][0].reached


def test_chips_that_fire_as_armed_are_advanced_together_apart_from_the_others():
    """Chips with cells that have no low state (their arming launches a wave) form a system
    of their own, each with its result alone, spurious wave or path; the others another."""
    room = from_ascii(ROOMLET, "roomlet")
    fire = [dict(mapdata=room, starts=[(8, 0)], target=(0, 0), ib=ib,
                 mismatch=Mismatch(sigma_j=0.1, seed=seed))
            for ib, seed in ((23e-6, 1), (22e-6, 2), (21e-6, 5))]
    probs = [fire[0], problems()[1], fire[1], problems()[2], fire[2]]
    got = solve_batch(probs)
    outcomes = []
    for p, b in zip(probs, got):
        a = solve_one_wave(**p)[0]
        agree(a, b[0])
        outcomes.append(a.outcome)
    assert outcomes[0] == "spurious-wave" and outcomes[2] == "optimal"
    assert [b[0].engine["batch"] for b in got] == [3, 2, 3, 2, 3]


def test_identical_chips_of_a_batch_get_identical_numbers():
    p = problems()[1]
    a, b, c = solve_batch([p, problems()[2], p])
    assert a[0].path == c[0].path
    assert np.array_equal(a[0].crossings, c[0].crossings, equal_nan=True)
    assert a[0].hardware_time["total"] == c[0].hardware_time["total"]


def test_a_batch_of_one_is_the_solve_alone_bit_for_bit():
    p = problems()[2]
    (a,), (b,) = solve_one_wave(**p)[:1], solve_batch([p])[0][:1]
    assert np.array_equal(a.crossings, b.crossings, equal_nan=True)
    assert a.hardware_time["total"] == b.hardware_time["total"]


def test_a_chip_that_cannot_be_solved_fails_alone_in_its_batch():
    probs = problems()[:2]
    probs.insert(1, dict(probs[0], starts=[(0, 5)]))  # an obstacle cell
    got = solve_batch(probs)
    assert isinstance(got[1], CnnpathError) and "start" in str(got[1])
    agree(solve_one_wave(**probs[2])[0], got[2][0])


@pytest.mark.slow
def test_chips_of_the_room_in_a_batch_agree_with_alone():
    """Two of the mismatch study's chips on the room (80 x 80: the front's sweeps), one
    self-firing at 22 uA, sigma_j 10 %."""
    room = load_map("examples/room.png")
    probs = [dict(mapdata=room, starts=[(41, 4)], target=(5, 5), ib=21e-6,
                  mismatch=Mismatch(sigma_j=0.03, sigma_g=0.05, seed=5)),
             dict(mapdata=room, starts=[(45, 37)], target=(5, 5), ib=22e-6,
                  mismatch=Mismatch(sigma_j=0.1, seed=6))]
    for a, b in zip([solve_one_wave(**p)[0] for p in probs], solve_batch(probs)):
        agree(a, b[0])


def test_the_stack_is_block_diagonal_and_refuses_other_shapes():
    room = from_ascii(ROOMLET, "roomlet")
    chips = [compile_map(room, (0, 0), ib=21e-6, mismatch=Mismatch(sigma_g=0.05, seed=s))
             for s in (1, 2)]
    s = Simulator(stack_circuits(chips)).system
    n = 81
    assert s.n == 2 * n
    cols = np.repeat(np.arange(s.n), np.diff(s.indptr))
    assert not np.any((s.indices < n) != (cols < n))  # no entry joins the two chips
    for k, c in enumerate(chips):  # chip k's matrix pattern, at its offset
        one = Simulator(c).system
        mine = (cols >= k * n) & (cols < (k + 1) * n)
        assert np.array_equal(s.indices[mine] - k * n, one.indices)
    small = from_ascii(ROOMLET.split("\n", 1)[1], "short")
    with pytest.raises(StackError):
        stack_circuits([chips[0], compile_map(small, (0, 0))])


# ------------------------------------------------------------------ in a sweep

SPEC = """\
seed = 7
samples = 3
mode = "one-wave"
batch = 4

[[maps]]
path = "roomlet.txt"
pairs = [[8, 0, 0, 0], [4, 8, 0, 0]]

[grid]
ib = [21e-6, 22e-6]
sigma_j = [0, 0.03]
sigma_g = 0.05
"""


def test_a_sweep_batches_chips_of_one_pair_and_bias_with_the_rows_of_alone(tmp_path):
    from cnnpath.flows.sweep_run import BATCH_KEYS, case_groups, case_tasks, run_case
    from cnnpath.flows.sweep_spec import read_spec

    (tmp_path / "roomlet.txt").write_text(ROOMLET)
    (tmp_path / "s.toml").write_text(SPEC)
    spec = read_spec(tmp_path / "s.toml", load_map)
    assert spec.batch == 4
    cases = spec.cases()
    groups = case_groups(cases, spec.mode, spec.batch)
    assert [c for g in groups for c in g] == cases  # every case once, in order
    assert all(len(g) <= 4 and len({tuple(c[k] for k in BATCH_KEYS) for c in g}) == 1
               for g in groups)
    assert [len(g) for g in groups] == [4, 2] * 4  # 2 pairs x 2 biases x 6 chips
    m = load_map(tmp_path / "roomlet.txt")
    task, jobs = case_tasks(cases, {"roomlet.txt": m}, spec.mode, spec.batch,
                            lambda c: c["sample"] == 0 or c["ib"] == 22e-6)
    assert len(jobs) == 6  # the 21 uA groups of 2 hold no wanted case
    rows = [r for job in jobs for r in task(*job)]
    assert all(r["sample"] == 0 or r["ib"] == 22e-6 for r in rows) and len(rows) == 16
    for r in rows:
        alone = run_case({k: r[k] for k in cases[0]}, m)
        same = ("reached", "steps", "bfs_optimum", "excess", "outcome", "error")
        assert {k: r[k] for k in same} == {k: alone[k] for k in same}
        assert abs(r["chip_time"] - alone["chip_time"]) <= r["steps"] * r["scan_period"]
        assert r["wall_time"] > 0 and r["compile_time"] > 0 and r["build_time"] > 0


def test_a_chip_slower_than_half_its_batch_runs_apart_and_agrees_with_alone():
    """The roomlet's batch: chip 1's wave outlasts twice the time half the others took;
    it runs again apart (the others do not wait through it), with its result alone."""
    probs = problems()
    got = solve_batch(probs)
    assert [r[0].engine["deferred"] for r in got if r[0].outcome != "spurious-wave"] == \
        [0, 1, 0, 0, 0]
    agree(solve_one_wave(**probs[1])[0], got[1][0])
    assert got[1][0].engine["points"] > got[0][0].engine["points"]
