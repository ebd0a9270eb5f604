"""Newton's memo of the last two calls (mna/newton.py ``_Memo``): a MOS-gated array's resting
points, which alternate between two, are returned again only when the transistors' state is
the same bits too, and leave the transistors the state the recomputation would; a stateless
grid alternating between two points reuses both, the same bits."""

from pathlib import Path

import numpy as np
import pytest

from cnnpath.mna import Simulator, linsolve
from cnnpath.mna import newton as newton_mod
from cnnpath.mna import points
from cnnpath.netlist.compile_map import compile_map
from cnnpath.netlist.maps import from_ascii
from cnnpath.netlist.reader import read_file

ROOM8 = "........\n..##....\n..##....\n........\n....#...\n....#...\n........\n........\n"
STATES = ("state0", "state1", "state2")
REF = Path(__file__).resolve().parent.parent / "reference"


def room8(tstop):
    return compile_map(from_ascii(ROOM8), (0, 0), gates="mos", tstop=tstop)


def run(circuit):
    sim = Simulator(circuit)
    return sim, sim.tran(circuit.tran.tstep, circuit.tran.tstop, uic=True)


def device_state(mos):
    """Copies of the transistors' three states and their limiting flags."""
    return {w: {k: v.copy() for k, v in getattr(mos, w).items()} for w in STATES}, \
        mos.limited.copy()


def set_state(mos, state):
    for w in STATES:
        setattr(mos, w, {k: v.copy() for k, v in state[0][w].items()})
    mos.limited = state[1].copy()


def same_state(a, b):
    """Bit for bit (signed zeros included)."""
    return all(a[0][w][k].tobytes() == b[0][w][k].tobytes() for w in STATES for k in a[0][w]) \
        and a[1].tobytes() == b[1].tobytes()


def test_resting_mos_points_are_reused_with_the_numbers_of_recomputing_them(monkeypatch):
    c = room8(1e-6)
    sim, reused = run(c)
    # the resting array alternates between two points: the call before last repeats
    assert reused.stats["newton_reused"] > 500
    left = device_state(sim.system.mos)
    monkeypatch.setattr(newton_mod, "MEMO_CALLS", 1)
    assert run(c)[1].stats["newton_reused"] == 0
    monkeypatch.setattr(newton_mod._Memo, "entry_of", staticmethod(lambda system, solver: None))
    sim_full, full = run(c)
    assert full.stats["newton_reused"] == 0
    assert full.stats["newton_iterations"] > 1.5 * reused.stats["newton_iterations"]
    assert np.array_equal(reused.time, full.time)
    assert reused.states.tobytes() == full.states.tobytes()
    assert same_state(left, device_state(sim_full.system.mos))


@pytest.fixture(scope="module")
def moving_call():
    """(system, solver, args, kwargs) of the Newton call of a MOS array's run whose load
    moved the transistors' state the most (the wave passing), and that state at its entry."""
    calls = []
    original = points.newton

    def record(system, solver, *args, **kwargs):
        entry = device_state(system.mos)
        out = original(system, solver, *args, **kwargs)
        moved = float(np.abs(system.mos.state0["vgs"] - entry[0]["state0"]["vgs"]).max())
        calls.append((moved, entry, args, kwargs))
        return out

    points.newton = record
    try:
        sim, _ = run(room8(200e-9))
    finally:
        points.newton = original
    moved, entry, args, kwargs = max(calls, key=lambda c: c[0])
    assert moved > 1e-3
    return sim.system, sim._solver, entry, args, kwargs


def call(case, state, stats):
    system, solver, _, args, kwargs = case
    set_state(system.mos, state)
    x, it = newton_mod.newton(system, solver, *args, **dict(kwargs, stats=stats))
    return x, it, device_state(system.mos)


def test_a_repeated_call_is_reused_and_leaves_the_state_of_its_run(moving_call):
    entry = moving_call[2]
    solver = moving_call[1]
    solver.newton_memo = None
    stats = {"newton_iterations": 0}
    x1, it1, left1 = call(moving_call, entry, stats)
    assert not same_state(left1, entry)  # the call moves the transistors' state
    x2, it2, left2 = call(moving_call, entry, stats)
    assert stats.get("newton_reused") == 1
    assert x2.tobytes() == x1.tobytes() and it2 == it1
    assert same_state(left2, left1)


def test_a_call_whose_device_state_changed_is_recomputed(moving_call):
    """One ulp of one transistor's remembered voltage, or a -0.0 for a 0.0: not the same
    entry, so Newton runs again and gives what a run without the memo gives."""
    system, solver, entry, _, _ = moving_call
    changed = []
    bumped = device_state(system.mos)
    v = bumped[0]["state1"]["vbs"]
    v[3] = np.nextafter(v[3], np.inf)
    changed.append(bumped)
    signed = device_state(system.mos)
    s2 = signed[0]["state2"]["vds"]
    zero = np.flatnonzero(s2 == 0.0)
    if zero.size:
        s2[zero[0]] = -s2[zero[0]]
        changed.append(signed)
    for state in changed:
        solver.newton_memo = None
        stats = {"newton_iterations": 0}
        call(moving_call, entry, stats)
        x, it, left = call(moving_call, state, stats)
        assert stats.get("newton_reused", 0) == 0
        solver.newton_memo = None
        fresh = call(moving_call, state, {"newton_iterations": 0})
        assert x.tobytes() == fresh[0].tobytes() and it == fresh[1]
        assert same_state(left, fresh[2])


def test_a_stateless_grid_alternating_between_two_points_reuses_both(monkeypatch):
    """The trapezoidal 9 x 9 grid at rest alternates between two points: the call two back is
    returned again, the same bits as with one remembered call or none."""
    c = read_file(REF / "grid9_trap.cir")
    t = c.tran

    def grid():
        return Simulator(c).tran(t.tstep, t.tstop, tstart=t.tstart, tmax=t.tmax, uic=t.uic)
    two = grid()
    monkeypatch.setattr(newton_mod, "MEMO_CALLS", 1)
    one = grid()
    monkeypatch.setattr(linsolve.LinearSolver, "state_token", lambda self: None)
    none = grid()
    assert two.stats["newton_reused"] > 400 > one.stats["newton_reused"] + 300
    assert none.stats["newton_reused"] == 0
    for r in (one, none):
        assert np.array_equal(two.time, r.time)
        assert two.states.tobytes() == r.states.tobytes()
