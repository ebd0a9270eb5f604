"""Latent rows (mna/latent.py): time points that read only the live rows of a cell array.

Against the full computation with the front on (mna/front.py), whose active sets and
updates the latent points reproduce: the same accepted points and Newton iterations, and
crossings within 1e-18 s; the switch to the full computation and back changes nothing; the
rows at rest are most of a large array once the wave has passed them.
"""

import importlib.util

import numpy as np
import pytest

import cnnpath
from cnnpath.flows.solve import solve_one_wave
from cnnpath.mna import Simulator, jit, latent
from cnnpath.netlist.maps import from_free
from cnnpath.netlist.reader import read_text

SAME = ("accepted", "rejected", "newton_iterations", "newton_failures")
NEEDS_NUMBA = pytest.mark.skipif(not jit.enabled() or importlib.util.find_spec("numba") is None,
                                 reason="numba is not installed or CNNPATH_JIT=0")  # (no load)


def _free_wave(monkeypatch, setting, side, tstop, level=1.2, lte_free=False):
    """The free-space wave of a side x side array from its centre: (stats, crossings)."""
    monkeypatch.setenv("CNNPATH_FRONT", "1")
    monkeypatch.setenv("CNNPATH_LATENT", setting)
    net = cnnpath.compile_map(np.ones((side, side), bool), (side // 2, side // 2), tstop=tstop)
    sim = Simulator(net)
    tran = net.tran
    res = sim.tran(tran.tstep, tran.tstop, uic=True, record=False, crossing_level=level,
                   tmax=(tran.tstop if lte_free else None))
    return res.stats, np.asarray(res.crossings)


def _same_run(on, off):
    (s_on, c_on), (s_off, c_off) = on, off
    for key in SAME:
        assert s_on[key] == s_off[key], key
    assert np.array_equal(np.isnan(c_on), np.isnan(c_off))
    assert np.isfinite(c_on).sum() > 10
    assert np.nanmax(np.abs(c_on - c_off)) <= 1e-18


def test_free_wave_as_the_full_computation(monkeypatch):
    """A 100 x 100 free wave for 0.25 us: latent points most of the run, the same points,
    iterations and crossings as the full computation (measured 1e-22 s apart)."""
    off = _free_wave(monkeypatch, "0", 100, 2.5e-7)
    on = _free_wave(monkeypatch, "1", 100, 2.5e-7)
    _same_run(on, off)
    st = on[0]
    assert "latent_points" not in off[0]
    assert st["latent_points"] > 0.5 * st["accepted"]
    # the residual was formed on far fewer rows than iterations x rows
    assert st["latent_row_work"] < 0.5 * st["newton_iterations"] * 10000


def test_switch_to_the_full_computation_and_back(monkeypatch):
    """Wide live sets hand the run to the full computation and back; nothing changes."""
    monkeypatch.setattr(latent, "LIVE_MAX", 0.08)
    monkeypatch.setattr(latent, "LIVE_BACK", 0.5)  # back at once: many switches
    monkeypatch.setattr(latent, "STAY", 3)
    off = _free_wave(monkeypatch, "0", 100, 2.5e-7)
    on = _free_wave(monkeypatch, "1", 100, 2.5e-7)
    _same_run(on, off)
    assert on[0]["latent_stints"] >= 2


def test_kept_capacitor_sets_match_their_masks(monkeypatch):
    """The capacitors with a current left, kept as a sorted list, are those of the mask at
    every accepted point (trap), and the rest test's scratch marks none between points."""
    seen = []
    accept = latent.LatentPoints.accept

    def checked(self, x):
        accept(self, x)
        seen.append(self.hot_idx.size)
        assert np.array_equal(self.hot_idx, np.flatnonzero(self.hot))
        assert not self._busy.any()
    monkeypatch.setattr(latent.LatentPoints, "accept", checked)
    monkeypatch.setenv("CNNPATH_FRONT", "1")
    monkeypatch.setenv("CNNPATH_LATENT", "1")
    net = cnnpath.compile_map(np.ones((100, 100), bool), (50, 50), tstop=1.5e-7)
    net.options["method"] = "trap"  # (compiled maps integrate by gear: no currents kept)
    Simulator(net).tran(net.tran.tstep, net.tran.tstop, uic=True, record=False)
    assert len(seen) > 50 and max(seen) > 0 and min(seen) < max(seen)


def test_changing_steps_wake_every_row(monkeypatch):
    """Without a step cap the truncation error moves the step size at most points: the rows
    come to rest only between changes, and the run still equals the full computation."""
    off = _free_wave(monkeypatch, "0", 60, 4e-7, lte_free=True)
    on = _free_wave(monkeypatch, "1", 60, 4e-7, lte_free=True)
    _same_run(on, off)
    assert on[0]["latent_full_iterations"] > 0


def test_one_wave_solve_same_path(monkeypatch):
    """A 50 x 50 map with 10 % obstacles: the same path, points and crossings."""
    rng = np.random.default_rng(5)
    free = rng.random((50, 50)) >= 0.1
    free[0, :] = free[:, 0] = free[-1, :] = free[:, -1] = True
    out = {}
    for setting in ("0", "1"):
        monkeypatch.setenv("CNNPATH_FRONT", "1")
        monkeypatch.setenv("CNNPATH_LATENT", setting)
        out[setting] = solve_one_wave(from_free(free, "t"), [(0, 0)], (49, 49))[0]
    a, b = out["1"], out["0"]
    assert a.reached and a.path == b.path
    for key in SAME:
        assert a.engine[key] == b.engine[key], key
    assert np.nanmax(np.abs(a.crossings - b.crossings)) <= 1e-18


@NEEDS_NUMBA
def test_kernels_bit_for_bit(monkeypatch):
    """The latent kernels (``residual_rows``, ``pwl_rows``) give the NumPy code's crossings
    bit for bit."""
    monkeypatch.setattr(jit, "MIN_SIZE", 0)
    monkeypatch.setattr(jit, "_KERNELS", None)  # loaded here, unloaded after the test
    kern = jit.kernels()
    monkeypatch.setattr(jit, "_KERNELS", False)
    ref = _free_wave(monkeypatch, "1", 60, 4e-7)
    monkeypatch.setattr(jit, "_KERNELS", kern)
    got = _free_wave(monkeypatch, "1", 60, 4e-7)
    assert np.array_equal(ref[1], got[1], equal_nan=True)
    assert ref[0]["accepted"] == got[0]["accepted"]


def _recorded(monkeypatch, net, setting, kernels):
    """(times, node values at every point, stats) of ``net`` with the latent rows
    ``setting``, on the NumPy code (``kernels`` None) or on the loaded kernels."""
    monkeypatch.setenv("CNNPATH_FRONT", "1")
    monkeypatch.setenv("CNNPATH_LATENT", setting)
    monkeypatch.setattr(jit, "_KERNELS", kernels if kernels is not None else False)
    tran = net.tran
    res = Simulator(net).tran(tran.tstep, tran.tstop, uic=True, record=True)
    return res.time, np.asarray(res.states), res.stats


@NEEDS_NUMBA
@pytest.mark.parametrize("setting, side, tstop", [("1", 100, 2.5e-7), ("1", 40, 6e-7),
                                                   ("0", 50, 2e-7)])
def test_fused_iteration_bit_for_bit(monkeypatch, setting, side, tstop):
    """The fused passes of a latent-rows Newton iteration (``jitkernels.live_rows``), the
    compiled front solve (its kept-set test and refreshed rows), the latent points' rest
    test, trial and accepted charges, their bounded row updates, and the compiled
    whole-array kernels give the NumPy code's node values at every point bit for bit, with
    the same points, iterations and solves: free waves with latent rows (100 x 100, latent
    most of the run; 40 x 40 until the wave has filled it, switching to the full
    computation), and one on the full computation."""
    monkeypatch.setattr(jit, "MIN_SIZE", 0)
    monkeypatch.setattr(jit, "_KERNELS", None)  # loaded here, unloaded after the test
    kern = jit.kernels()
    net = cnnpath.compile_map(np.ones((side, side), bool), (side // 2, side // 2), tstop=tstop)
    fused, calls = jit.fused(), []
    latent_only = ("live_rows", "live_sources", "scaled_rows", "settle_rows", "trial_charges",
                   "set_flags", "keep_trial", "row_ratios_bound")
    always = ("front_solve", "reach_build", "within_reach", "gathered_refresh")
    for name in latent_only + always:  # counted: the compiled passes ran
        monkeypatch.setattr(fused, name, lambda *a, f=getattr(fused, name), name=name:
                            calls.append(name) or f(*a))
    t_ref, x_ref, s_ref = _recorded(monkeypatch, net, setting, None)
    assert not calls
    t_got, x_got, s_got = _recorded(monkeypatch, net, setting, kern)
    assert set(calls) == (set(latent_only) if setting == "1" else set()) | set(always)
    assert np.array_equal(t_ref, t_got)
    assert np.array_equal(x_ref, x_got)
    for key in SAME + ("solves", "solves_skipped", "jacobi_sweeps"):
        assert s_ref[key] == s_got[key], key
    if setting == "1":
        assert s_got["latent_points"] > (0.5 * s_got["accepted"] if side == 100 else 0)
        assert s_ref["latent_row_work"] == s_got["latent_row_work"]
    assert np.ptp(x_got) > 0.5  # a wave ran


def test_not_for_other_circuits(monkeypatch):
    """Voltage sources, or B sources reading other nodes: the full computation."""
    monkeypatch.setenv("CNNPATH_FRONT", "1")
    monkeypatch.setenv("CNNPATH_LATENT", "1")
    text = """* rc chain
v1 a 0 pulse(0 1 1n 1n 1n 10n)
r1 a b 1k
c1 b 0 1p
b1 b 0 i={1e-4*v(a)}
.tran 0.1n 20n
.end
"""
    sim = Simulator(read_text(text))
    res = sim.tran(1e-10, 2e-8)
    assert "latent_points" not in res.stats


def test_hardware_waves_on_latent_rows(monkeypatch):
    """Hardware mode (warm-started waves, physical reset) with latent rows switched on: the
    warm-started wave runs on them, and the iterations equal those of the front alone (same
    winners, accepted points, rejections and Newton iterations; wave times within 1e-18 s;
    the reset and arming times, read at accepted points whose step sizes the truncation
    error sets, within 1e-11 s). Their rows share is counted: here every row stays live (the
    arming residue relaxes through the whole wave, docs/engine.md)."""
    from cnnpath.flows.controller import Chip
    from cnnpath.flows.solve import solve_hardware
    from cnnpath.netlist.couplings import bfs_distances

    waves = []  # each wave's engine statistics
    wave = Chip.wave

    def spy(self, *args):
        w = wave(self, *args)
        waves.append(w.stats)
        return w
    monkeypatch.setattr(Chip, "wave", spy)

    rng = np.random.default_rng(5)
    free = rng.random((80, 80)) >= 0.1
    free[-1, :] = free[:, -1] = True
    target = (79, 79)
    d = bfs_distances(free, target)
    start = tuple(int(v) for v in np.argwhere(d == 40)[0])
    out = {}
    for setting in ("0", "1"):
        monkeypatch.setenv("CNNPATH_FRONT", "1")
        monkeypatch.setenv("CNNPATH_LATENT", setting)
        out[setting] = solve_hardware([from_free(free, "t")], start, [target], max_iterations=2)
    a, b = out["1"], out["0"]
    assert a.path == b.path and len(a.per_iteration) == 2
    for key in SAME:
        assert a.engine[key] == b.engine[key], key
    e = a.engine
    assert "latent_points" not in b.engine and e["latent_points"] > 0
    assert 0 < e["latent_row_work"] <= e["latent_iterations"] * free.size
    assert waves[-1].get("latent_points", 0) > 0  # the second, warm-started wave used them
    for p, q in zip(a.per_iteration, b.per_iteration):
        assert p.winner == q.winner and abs(p.wave - q.wave) <= 1e-18
        assert abs(p.reset - q.reset) <= 1e-11 and abs(p.settling - q.settling) <= 1e-11
