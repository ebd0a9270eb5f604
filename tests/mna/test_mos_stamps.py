"""The MOS-gated array's Jacobian stamping (mna/nl_stamps.py, mna/stamp_jit.py, the pinned
program lines of mna/dominant.py) and the early compiled load of a long MOS run: the numbers
of the full computation bit for bit, signed zeros included."""

import copy
import importlib.util

import numpy as np
import pytest

from cnnpath.devices import mos_kernels
from cnnpath.devices.mosfet import MosGroup
from cnnpath.mna import Simulator
from cnnpath.mna.dominant import DominantJacobian
from cnnpath.mna.system import System
from cnnpath.netlist.compile_map import compile_map
from cnnpath.netlist.maps import from_ascii
from cnnpath.netlist.mos_gates import DEFAULT_VGATE
from cnnpath.netlist.reader import read_text

HAVE_NUMBA = importlib.util.find_spec("numba") is not None
ROOM8 = "........\n..##....\n..##....\n........\n....#...\n....#...\n........\n........\n"
NMOS = ".model nch nmos (level=1 vto=0.45 kp=120u gamma=0.4 phi=0.7 lambda=0.05)\n"


def array_system():
    return System(compile_map(from_ascii(ROOM8), (0, 0), gates="mos"))


def bulk_chain(k=6, tstop="40n"):
    """Pass transistors whose bulk is a node (not ground): every structural zero has a slot."""
    lines = ["chain", "vg g 0 3", "vb b 0 -0.5", "i1 0 n0 10u", "c0 n0 0 2p"]
    for j in range(k):
        lines += [f"m{j} n{j} g n{j + 1} b nch w=1u l=1u", f"cc{j} n{j + 1} 0 2p"]
    return "\n".join(lines) + "\n" + NMOS + f".tran 1n {tstop}\n.end\n"


def random_ders(system, rng):
    """Derivative arrays of the system's groups with random entries (-0.0 among them) where
    they may be nonzero and exact zeros where a group declares structural ones."""
    out = []
    for g, *_ in system.nonlinear_stamps:
        d = rng.standard_normal((len(g.pos), g.vin.shape[1])) * 1e-4
        d[rng.random(d.shape) < 0.1] = -0.0
        zero = getattr(g, "structural_zeros", None)
        if zero is not None:
            d[zero()] = 0.0
        out.append(d)
    return out


def full_jacobian(system, ders):
    """The Jacobian data the system formed before: every stamp, structural zeros included."""
    out = np.zeros(system.nnz)
    for (g, slots, sel_p, sel_n), der, (take, sign) in zip(system.nonlinear_stamps, ders,
                                                           system._nl_take):
        d = der.ravel()
        w = -d[take] if sign is None else d[take] * sign
        out += np.bincount(slots, w, minlength=system.nnz)
    return out


def same_bits(a, b):
    return np.array_equal(a, b) and np.array_equal(np.signbit(a), np.signbit(b))


@pytest.mark.parametrize("make", [array_system, lambda: System(read_text(bulk_chain()))])
@pytest.mark.parametrize("compiled", [False, True])
def test_scatter_without_structural_zeros_is_the_full_scatter(make, compiled, monkeypatch):
    if compiled and not HAVE_NUMBA:
        pytest.skip("numba is not installed")
    system = make()
    assert any(s is not None for s in system._nl_whole)
    monkeypatch.setattr(mos_kernels, "_KERNEL", None if compiled else False)
    system.mos.use_kernel(lambda loads, ahead=0.0: mos_kernels.load_kernel(
        loads, True if compiled else False))
    rng = np.random.default_rng(3)
    for _ in range(5):
        ders = random_ders(system, rng)
        assert same_bits(system.jacobian_nl(ders), full_jacobian(system, ders))


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba is not installed")
def test_a_loads_jacobian_formed_again_is_the_same():
    """The MOS room's Jacobian data of one compiled load (the load's own stamps, the cells'
    B-source entries added to them in place) formed twice from the same derivative arrays,
    and from copies of them (scattered anew): the same bits, in new arrays."""
    system = array_system()
    system.mos.use_kernel(lambda loads, ahead=0.0: mos_kernels.load_kernel(loads, True))
    assert system.mos._stamps is not None  # the load forms its stamps
    rng = np.random.default_rng(8)
    for spread in (0.05, 1.0):
        x_ext = np.append(rng.normal(0.97, spread, system.n), 0.0)
        _, ders = system._evaluate_nonlinear(x_ext)
        first, again = system.jacobian_nl(ders), system.jacobian_nl(ders)
        fresh = system.jacobian_nl([d.copy() for d in ders])
        assert first is not again
        assert same_bits(first, again) and same_bits(first, fresh)
        assert same_bits(first, full_jacobian(system, ders))


def test_structural_zeros_are_zero_at_every_load():
    """The entries ``MosGroup.structural_zeros`` marks are exact zeros of the NumPy load, in
    both modes, cut off and on, and those it leaves are not all zero."""
    c = read_text(bulk_chain())
    grp = Simulator(c).system.mos
    zero = grp.structural_zeros()
    rng = np.random.default_rng(4)
    for _ in range(20):
        a = copy.deepcopy(grp)
        a.use_kernel(None)
        x = np.append(rng.normal(1.0, 2.0, grp.d.max() + 2), 0.0)
        _, der = a.eval(x)
        assert np.all(der[zero] == 0.0) and not np.signbit(der[zero]).any()
        assert np.any(der[~zero] != 0.0)


def pinned_setup(system, rng, lo=0.9, hi=1.8):
    """(solver set up, Jacobian data) at unknowns drawn from [lo, hi], the lines at their
    values, backward Euler at 1 ns."""
    dom = DominantJacobian(system)
    x = np.append(rng.uniform(lo, hi, system.n), 0.0)
    x[system.node_index["gon"]], x[system.node_index["goff"]] = DEFAULT_VGATE, 0.0
    system.start_transient(x[:-1])
    _, ders = system.nonlinear(x)
    jnl = system.nl_jacobian(ders)
    jl = system.g_data + 1e9 * system.c_data
    assert dom.setup(jl, jl[system.diag_slots] + jnl.diag, jnl, "k", system.nl_offdiag) \
        is not None
    return dom, jl + jnl.data


def test_pinned_rhs_with_the_lines_at_their_values_is_the_full_product():
    """y_P = 0 (+0 and -0): F_R - J_RP y_P formed in full equals F itself, bit for bit."""
    system = array_system()
    rng = np.random.default_rng(5)
    dom, data = pinned_setup(system, rng)
    pin = dom._pin
    for signs in ((1.0, 1.0), (-1.0, 1.0)):
        F = rng.standard_normal(system.n) * 1e-6
        F[rng.random(system.n) < 0.05] = -0.0
        F[pin.branches] = np.array(signs)[:len(pin.branches)] * 0.0
        y_p, got = pin.rhs(F)
        y = np.zeros(system.n)
        y[pin.nodes] = y_p
        ref = F - np.bincount(pin.rp_rows, data[pin.rp_slots] * y[pin.rp_cols],
                              minlength=system.n)
        assert same_bits(got, ref)
    F[pin.branches] = 1e-3  # a line away from its value: the product is formed
    y_p, got = pin.rhs(F)
    assert not np.array_equal(got, F)


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba is not installed")
def test_compiled_setup_is_the_numpy_setup(monkeypatch):
    """Row sums, block values, ratios, 1/d, gamma and rho of a MOS array's setup."""
    system = array_system()
    out = {}
    for compiled in (False, True):
        monkeypatch.setattr(mos_kernels, "_KERNEL", None)
        system.mos.use_kernel(lambda loads, ahead=0.0, c=compiled: mos_kernels.load_kernel(
            loads, c))
        dom, _ = pinned_setup(copy.deepcopy(system), np.random.default_rng(6))
        assert (dom._stamp_kernel() is not None) == compiled
        out[compiled] = (dom.offsum.copy(), [b.stored.copy() for b in dom._blocks],
                         dom.inv_d.copy(), (dom.gamma, dom.rho), dom._ratio.copy())
    a, b = out[False], out[True]
    assert same_bits(a[0], b[0]) and same_bits(a[2], b[2]) and a[3] == b[3]
    assert same_bits(a[4], b[4])
    assert all(same_bits(u, v) for u, v in zip(a[1], b[1]))


def count_numpy_loads(monkeypatch):
    calls = []
    real = MosGroup._inputs  # each NumPy load but a junction start's
    monkeypatch.setattr(MosGroup, "_inputs",
                        lambda self, vx, init: calls.append(1) or real(self, vx, init))
    return calls


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba is not installed")
def test_a_long_mos_run_takes_the_compiled_load_from_its_start(monkeypatch):
    """Two loads a point over at least TSTOP / maxstep points reach START_LOADS: the
    transient's loads are all compiled (unset switch); with a stop condition the count of
    loads done decides, as before; the points are the same either way."""
    monkeypatch.delenv("CNNPATH_JIT", raising=False)
    # 200 transistors: a load counts 1.1; 499 points at least: 1098 before the first load
    c = read_text(bulk_chain(200, "500n"))
    runs = {}
    for stop in (None, lambda t, x: False):
        monkeypatch.setattr(mos_kernels, "_KERNEL", None)
        monkeypatch.setattr(mos_kernels, "_loads", 0)
        calls = count_numpy_loads(monkeypatch)
        res = Simulator(c).tran(c.tran.tstep, c.tran.tstop, uic=True, stop=stop)
        runs[stop is None] = (len(calls), res)
    early, late = runs[True], runs[False]
    assert early[0] == 0  # UIC: the start's load is MOS1getic's, not a NumPy load
    assert late[0] > 100
    assert early[1].stats["points"] == late[1].stats["points"]
    assert early[1].stats["newton_iterations"] == late[1].stats["newton_iterations"]
    # this chain takes the LU path, whose kept pivot order (with the compiled load,
    # ``mna.refactor``) now starts at the first load: the same iterates to rounding
    np.testing.assert_allclose(early[1].states, late[1].states, rtol=0, atol=1e-9)


def test_a_short_mos_run_keeps_the_numpy_load(monkeypatch):
    monkeypatch.delenv("CNNPATH_JIT", raising=False)
    monkeypatch.setattr(mos_kernels, "_KERNEL", None)
    monkeypatch.setattr(mos_kernels, "_loads", 0)
    c = read_text(bulk_chain())
    calls = count_numpy_loads(monkeypatch)
    Simulator(c).tran(c.tran.tstep, c.tran.tstop, uic=True)
    assert len(calls) > 40 and mos_kernels._KERNEL is None
