"""The compiled MOSFET load (devices/mos_kernels.py) against the NumPy code it stands in for:
the same row currents, derivatives, states and limiting flags bit for bit, and so the same
accepted points of whole runs."""

import copy
import importlib.util
import subprocess
import sys

import numpy as np
import pytest

from cnnpath.devices import mos_kernels
from cnnpath.mna import Simulator, sparse_lu
from cnnpath.netlist.reader import read_text

# find numba without importing it: collecting the suite must not load it (test_collection_state)
pytestmark = pytest.mark.skipif(importlib.util.find_spec("numba") is None,
                                reason="numba is not installed (the compiled MOS load)")

MODELS = """.model nch nmos (level=1 vto=0.45 kp=120u gamma=0.4 phi=0.7 lambda=0.05 ld=0.02u)
.model pch pmos (level=1 vto=-0.45 kp=40u gamma=0.4 phi=0.7 lambda=0.06 ld=0.02u)
"""


def ring(stages=5):
    lines = [f"ring of {stages}", "vdd vdd 0 1.8"]
    for k in range(stages):
        a, y = f"r{k}", f"r{(k + 1) % stages}"
        lines += [f"mp{k} {y} {a} vdd vdd pch w=2u l=0.18u", f"mn{k} {y} {a} 0 0 nch w=1u l=0.18u",
                  f"c{k} {y} 0 {3 + k}f"]
    return "\n".join(lines) + "\n" + MODELS + ".ic v(r0)=0\n.tran 10p 3n uic\n.end\n"


def kernel():
    from cnnpath.devices import mos_jit
    return mos_jit.load


@pytest.mark.parametrize("init", [None, ("jct",), ("pred", 0.7)])
def test_load_is_the_numpy_load_bit_for_bit(init, monkeypatch):
    """Random iterates and histories far and near (limiting of every kind, both modes,
    cutoff, forward junctions): every output equal, signed zeros included."""
    rng = np.random.default_rng(5)
    grp = Simulator(read_text(ring(40))).system.mos
    k = len(grp)
    same = 0
    for trial in range(60):
        spread = [0.05, 1.0, 6.0][trial % 3]
        a = copy.deepcopy(grp)
        for st in (a.state0, a.state1, a.state2):
            for name in ("vbs", "vgs", "vds", "von"):
                st[name] = rng.normal(0.0, spread, k)
        a.init = init
        x_ext = np.append(rng.normal(0.9, spread, grp.d.max() + 1), 0.0)
        b = copy.deepcopy(a)
        monkeypatch.setattr(mos_kernels, "_KERNEL", False)
        val0, der0 = a.eval(x_ext)
        val1, der1 = b._eval_compiled(kernel(), x_ext)
        for u, v in [(val0, val1), (der0, der1), (a.limited, b.limited)] + \
                [(a.state0[n], b.state0[n]) for n in ("vbs", "vgs", "vds", "von")]:
            assert u.shape == v.shape
            assert np.array_equal(u, v, equal_nan=True)
            assert np.array_equal(np.signbit(u), np.signbit(v))
        same += int(a.limited.any())
    assert same > 10  # the limiting was exercised


def run(text):
    c = read_text(text)
    return Simulator(c).tran(c.tran.tstep, c.tran.tstop, uic=c.tran.uic)


def test_whole_runs_give_the_same_points(monkeypatch):
    """The compiled load gives the NumPy load's run bit for bit under the same LU (its kept
    pivot order, ``mna.refactor``, rounds differently: tests/devices/test_mos_refactor.py)."""
    text = ring(7)
    monkeypatch.setattr(sparse_lu, "_refactor_kernels", lambda system: None)
    monkeypatch.setattr(mos_kernels, "_KERNEL", False)
    ref = run(text)
    monkeypatch.setattr(mos_kernels, "_KERNEL", kernel())
    got = run(text)
    assert ref.stats["points"] == got.stats["points"] > 100
    assert ref.stats["newton_iterations"] == got.stats["newton_iterations"]
    assert np.array_equal(ref.time, got.time)
    assert np.array_equal(ref.states, got.states)


def test_switch_setting_and_start(monkeypatch):
    """CNNPATH_JIT=0: never; unset: only after START_LOADS loads; 1: at once (the engine's
    loader reads the switch through mna.accel)."""
    from cnnpath.mna import jit

    monkeypatch.setattr(mos_kernels, "_KERNEL", None)
    monkeypatch.setattr(mos_kernels, "_loads", 0)
    monkeypatch.setenv("CNNPATH_JIT", "0")
    assert jit.mos_kernel(10 ** 6) is None
    monkeypatch.delenv("CNNPATH_JIT")
    assert jit.mos_kernel(mos_kernels.START_LOADS - 1) is None
    assert jit.mos_kernel(1) is not None
    monkeypatch.setattr(mos_kernels, "_KERNEL", None)
    monkeypatch.setattr(mos_kernels, "_loads", 0)
    monkeypatch.setenv("CNNPATH_JIT", "1")
    assert jit.mos_kernel(0) is not None
    monkeypatch.setattr(mos_kernels, "_KERNEL", None)
    from cnnpath.mna.accel import Accel, using
    with using(Accel(jit=False)):
        assert jit.mos_kernel(10 ** 6) is None


def test_the_engine_hands_the_group_its_loader():
    from cnnpath.mna import jit
    from cnnpath.mna.system import System

    c = read_text(ring(3))
    assert System(c).mos.kernel_loader is jit.mos_kernel


def test_a_short_mos_run_does_not_import_numba():
    code = ("import sys; from cnnpath.mna import Simulator; from cnnpath.netlist.reader "
            f"import read_text; c = read_text({ring(3)!r}); "
            "Simulator(c).tran(c.tran.tstep, 2e-10, uic=True); print('numba' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env={"PATH": "/usr/bin:/bin"})
    assert out.stdout.strip() == "False"


def _with_gates(stages):
    """An inverter ring whose nodes also feed NMOS pass gates (bulk at ground) and B sources:
    rows fed by many transistors, ground terminals, a drain on its source, two nonlinear
    groups."""
    lines = ring(stages).splitlines()[:-3]
    for k in range(stages):
        a, y = f"r{k}", f"r{(k + 2) % stages}"
        lines += [f"mg{k} {a} vdd {y} 0 nch w=1u l=2u", f"b{k} {a} 0 I=1u*V({a})*abs(V({a}))"]
    lines.append("mx r0 r1 r0 0 nch w=1u l=1u")
    return "\n".join(lines) + "\n" + MODELS + ".tran 10p 1n\n.end\n"


@pytest.mark.parametrize("text", [ring(40), _with_gates(30)], ids=["ring", "gates"])
def test_fused_stamps_are_the_separate_ones_bit_for_bit(text):
    """The compiled load that also forms the rows' residual and Jacobian data (one call,
    ``mos_jit.load_stamp``) gives the residual and Jacobian of the separate load, product
    and scatter, bit for bit, in every kind of load (a PMOS bulk on its source and a drain
    on its source feed one node both ways: merged incidence entries)."""
    system = Simulator(read_text(text)).system
    grp = system.mos
    grp.use_kernel(lambda loads, ahead=0.0: mos_kernels.load_kernel(loads, True))
    assert grp._stamps is not None  # the system let the load form them
    rng = np.random.default_rng(11)
    k = len(grp)
    for trial in range(30):
        spread = [0.05, 1.0, 6.0][trial % 3]
        states = [{n: rng.normal(0.0, spread, k) for n in ("vbs", "vgs", "vds", "von")}
                  for _ in range(3)]
        init = [None, ("jct",), ("pred", 0.7)][trial % 3]
        x_ext = np.append(rng.normal(0.9, spread, system.n), 0.0)
        got = []
        for fused in (True, False):
            grp.state0, grp.state1, grp.state2 = (dict(s) for s in states)
            grp.init = init
            keep, grp._stamps = grp._stamps, grp._stamps if fused else None
            f, ders = system._evaluate_nonlinear(x_ext)
            got.append((f, system.jacobian_nl(ders)))
            assert (grp._fused is not None) == fused
            grp._stamps = keep
        for u, v in zip(*got):
            assert np.array_equal(u, v, equal_nan=True)
            assert np.array_equal(np.signbit(u), np.signbit(v))

