"""The chip's controller: winner scan and tie order, crossing tracking, addressing, bias gating."""

import numpy as np
import pytest

from cnnpath.flows.controller import (SCAN_ORDER, SETTLE_TOL, Chip, Scanner, Timing,
                              detection_instants, neighbours, pick_winner)
from cnnpath.netlist.maps import from_ascii

OPEN6 = from_ascii("\n".join(["......"] * 6), source="open6")


def test_scan_order_is_north_east_south_west():
    assert SCAN_ORDER == ((-1, 0), (0, 1), (1, 0), (0, -1))
    assert neighbours((2, 2), (5, 5)) == ([(1, 2), (2, 3), (3, 2), (2, 1)], [0, 1, 2, 3])
    assert neighbours((0, 0), (5, 5)) == ([(0, 1), (1, 0)], [1, 2])


def test_detection_is_the_next_scan_instant():
    det = detection_instants([0.5e-9, 1.0e-9, 1.2e-9, np.nan], 1e-9)
    assert det[0] == pytest.approx(1e-9) and det[1] == pytest.approx(1e-9)
    assert det[2] == pytest.approx(2e-9) and det[3] == np.inf


def test_tie_within_one_scan_goes_to_the_first_in_order():
    # east crossed earlier than north but both are seen at the same scan instant
    assert pick_winner([1.9e-9, 1.1e-9, np.nan, 5e-9], 1e-9)[0] == 0
    # a finer scan separates them: east wins
    assert pick_winner([1.9e-9, 1.1e-9, np.nan, 5e-9], 0.25e-9)[0] == 1
    assert pick_winner([np.nan, np.nan], 1e-9) is None


def test_scanner_reproduces_the_engine_crossings_exactly():
    chip = Chip(OPEN6, [(0, 0)], reset="ideal")
    chip.arm()
    idx = chip.nodes.ravel()
    scan = Scanner(idx, chip.x, chip.vw)
    x0 = chip.x.copy()
    chip._stim_on((0, 0))
    res = chip.sim.tran(chip.spec.tstep, 400e-9, tmax=chip.spec.tstep, x0=x0, record=False,
                        crossing_level=chip.vw, stop=lambda t, v: scan.update(t, v) or False)
    assert np.isfinite(res.crossings[idx]).all()
    np.testing.assert_array_equal(scan.cross, np.asarray(res.crossings)[idx])


def test_only_changed_rows_are_addressed():
    chip = Chip(OPEN6, [(0, 0)], reset="ideal", corner_bias=0)
    assert chip.program(OPEN6) == 0
    moved = from_ascii("......\n......\n...#..\n......\n......\n......\n")
    assert chip.program(moved) == 2  # rh in row 2, rv between rows 1-2 and 2-3
    assert chip.program(moved) == 0
    assert chip.program(OPEN6) == 2
    # with the corner bias the cells diagonal to the obstacle (rows 1 and 3) get theirs too
    chip = Chip(OPEN6, [(0, 0)], reset="ideal")
    assert chip.program(moved) == 3 and chip.program(moved) == 0
    assert chip.program(OPEN6) == 3 and chip.uniform


def test_the_corner_bias_is_reprogrammed_with_the_map():
    room = from_ascii("......\n......\n.##...\n......\n....#.\n......\n")
    fresh = Chip(room, [(0, 0)], reset="ideal")
    notched = fresh.ib.reshape(6, 6)
    assert notched[1, 0] == pytest.approx(fresh.spec.ib * 1.03)  # one corner: 2,1
    assert notched[3, 3] == pytest.approx(fresh.spec.ib * 1.06)  # two: 2,2 and 4,4
    assert notched[0, 0] == fresh.spec.ib
    chip = Chip(OPEN6, [(0, 0)], reset="ideal")
    assert chip.uniform and chip.ib == chip.spec.ib
    chip.program(room)
    np.testing.assert_array_equal(chip.ib, fresh.ib)
    np.testing.assert_array_equal(chip.vl, fresh.vl)
    waves = []
    for c in (fresh, chip):  # the same bias sources: the same wave
        c.arm()
        waves.append(c.wave((0, 0), (5, 5)))
    assert waves[1].winner == waves[0].winner
    assert waves[1].t_cross == pytest.approx(waves[0].t_cross, rel=1e-9)
    plain = Chip(room, [(0, 0)], reset="ideal", corner_bias=0)
    plain.arm()
    assert plain.wave((0, 0), (5, 5)).t_cross > waves[0].t_cross + 1e-9  # slower round corners


def test_a_reprogrammed_wall_stops_the_wave():
    wall = from_ascii("..#...\n..#...\n..#...\n..#...\n..#...\n..#...\n")
    chip = Chip(OPEN6, [(0, 0)], reset="ideal")
    chip.arm()
    assert chip.wave((0, 0), (0, 5)).winner == (0, 4)
    chip.reset()
    chip.program(wall)
    chip.arm()
    w = chip.wave((0, 0), (0, 5))
    assert w.winner is None and w.t_end < chip.timeout  # died out, not run to the timeout


def test_winner_of_a_straight_line_is_the_cell_towards_the_target():
    chip = Chip(OPEN6, [(0, 0)], reset="ideal")
    chip.arm()
    w = chip.wave((0, 0), (0, 4))
    assert w.winner == (0, 3)
    # decided one tie window after the detection (the next scan instant)
    t = chip.timing
    assert w.t_cross + t.tie_window <= w.t_detect
    assert w.t_detect < w.t_cross + t.scan_period + t.tie_window + 1e-15
    assert w.t_end >= w.t_detect and w.t_end < 0.5 * chip.timeout


def test_physical_reset_and_arming_settle_the_array():
    chip = Chip(OPEN6, [(0, 0)], reset="physical")
    t_arm = chip.arm()
    cells = chip.nodes.ravel()
    assert t_arm > 0 and np.abs(chip.x[cells] - chip.vl).max() <= SETTLE_TOL
    chip.wave((0, 0), (5, 5))
    assert chip.x[cells].max() > 1.6  # the wave has switched cells high
    t_off = chip.reset()
    assert t_off > 0 and chip.x[cells].max() <= chip.vl
    t_on = chip.arm()
    assert t_on > 0 and np.abs(chip.x[cells] - chip.vl).max() <= SETTLE_TOL


def test_ideal_reset_restarts_from_vl_at_no_cost():
    chip = Chip(OPEN6, [(0, 0)], reset="ideal", timing=Timing(scan_period=2e-9))
    assert chip.arm() == 0.0
    chip.wave((0, 0), (3, 3))
    assert chip.reset() == 0.0 and chip.arm() == 0.0
    np.testing.assert_array_equal(chip.x[chip.nodes.ravel()], chip.vl)


def test_quiet_decides_as_the_largest_rate_of_all_nodes():
    from cnnpath.flows.controller import Quiet

    rng = np.random.default_rng(11)
    n, rate, t_min = 200, 1e4, 5e-9
    v = np.zeros(n)
    quiet = Quiet(v, t_min, rate)
    t, prev = 0.0, v
    seen = set()
    for k in range(400):
        dt = 1e-9 * rng.uniform(0.5, 2.0)
        t += dt
        step = rng.uniform(-1, 1, n) * 1e-6  # all far below the rate
        if k < 300:  # a front: a few nodes move fast, which ones changes every few steps
            fast = (k // 7 * 13 + np.arange(3)) % n
            step[fast] = 0.05 * rng.uniform(0.2, 1.0, 3)
        if k == 150:
            step[:] = np.nan  # a non-finite point is never quiet
        v = prev + step if np.isfinite(prev).all() else np.zeros(n)
        expected = t > t_min and bool(np.abs(v - prev).max() <= rate * dt)
        got = quiet.update(t, v)
        assert got == expected
        seen.add(got)
        prev = v
    assert seen == {True, False}


# a room whose obstacles have corners: its cells' corner bias (netlist/corners.py) differs
NOTCHED = from_ascii("........\n.##.....\n.##..#..\n........\n....##..\n.#......\n"
                     "......#.\n........\n", source="notched")


def dc_residual(chip, x):
    """Per unknown, |F / d| of the DC equations G x + I_nl(x) - b at ``x`` (V)."""
    s = chip.sim.system
    fnl, ders = s.nonlinear(x)
    F = s.matrix(s.g_data) @ x + fnl - s.source_vector(None)
    return np.abs(F / (s.g_data[s.diag_slots] + s.nl_jacobian(ders).diag))


def test_the_ideal_reset_sets_a_corner_biased_chip_at_its_exact_rest():
    """The DC rest is a rest: its residual is at rounding, far inside Newton's tolerance
    (reltol |x| + vntol, 1e-6 V and up), a transient from it does not move (every row
    latent from the first point), and the simulated arming ends within SETTLE_TOL of it."""
    from cnnpath.mna import accel

    chip = Chip(NOTCHED, [(0, 0)], reset="ideal")
    assert not chip.uniform and chip.rests
    assert chip.arm() == 0.0 and chip.arming_stats["rests_exact"] == 1
    x = chip.x.copy()
    cells = chip.nodes.ravel()
    assert np.abs(x[cells] - chip.vl).max() > 1e-3  # not every cell at its own V_L
    assert dc_residual(chip, x).max() < 1e-14
    simulated = Chip(NOTCHED, [(0, 0)], reset="ideal")
    plan = simulated.arming(rest=False)  # the arming the ideal reset ran before
    assert simulated._phase(*plan) > 0
    assert np.abs(simulated.x - x).max() < SETTLE_TOL
    assert dc_residual(chip, simulated.x).max() > 1e3 * dc_residual(chip, x).max()
    with accel.using(accel.Accel(front=True, latent=True)):
        res = chip.sim.tran(chip.spec.tstep, 100e-9, tmax=chip.spec.tstep, uic=True,
                            record=False, x0=x)
    assert np.abs(res.final - x).max() <= 1e-12
    assert res.stats["latent_points"] == res.stats["accepted"]


def test_a_uniform_chip_is_armed_at_vl_without_a_dc_solve(monkeypatch):
    """A uniform chip's armed state is every cell at V_L exactly, as before the DC rest; its
    solve never asks for one (its result is the computation it was)."""
    from cnnpath.flows.solve import solve_one_wave
    from cnnpath.mna import Simulator

    def refuse(self, x0, options=None):
        raise AssertionError("a DC rest asked for a uniform chip")

    monkeypatch.setattr(Simulator, "rest", refuse)
    for m, bias in ((OPEN6, None), (NOTCHED, 0)):
        chip = Chip(m, [(0, 0)], reset="ideal", corner_bias=bias)
        assert chip.uniform and not chip.rests
        assert chip.arm() == 0.0
        np.testing.assert_array_equal(chip.x, chip.start_state())
        assert np.all(chip.x[chip.nodes.ravel()] == chip.spec.vl)
        res = solve_one_wave(m, [(5, 5)], (0, 0), corner_bias=bias)[0]
        assert res.reached and not any(k.startswith("rest") for k in res.engine)


def test_without_its_dc_rest_the_ideal_reset_simulates_the_arming(monkeypatch):
    """A DC rest that is not found (Newton fails) or is no low state (a cell above its law's
    peak) is never taken: the arming is simulated, charged as settling, and counted."""
    from cnnpath.mna import Simulator
    from cnnpath.netlist.errors import SimulationError

    exact = Chip(NOTCHED, [(0, 0)], reset="ideal")
    exact.arm()
    high = exact.x.copy()
    high[exact.nodes[3, 3]] = exact.spec.params.peak[0] + 0.01
    assert exact.take_rest(high, {}, 0.0) is False

    def fail(self, x0, options=None):
        raise SimulationError("no convergence in the DC rest")

    monkeypatch.setattr(Simulator, "rest", fail)
    chip = Chip(NOTCHED, [(0, 0)], reset="ideal")
    assert chip.arm() > 0
    assert chip.arming_stats["rests_simulated"] == 1 and chip.arming_stats["rests_exact"] == 0
    assert np.abs(chip.x - exact.x).max() < SETTLE_TOL
