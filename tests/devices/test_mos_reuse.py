"""A MOS load keeps the results of the transistors whose inputs are the bits of their last
evaluation (devices/mosfet.py, devices/mos_jit.py): a transistor with one input moved (by
an ulp) is evaluated again, and every output (state, limiting flags, derivatives, the system's
residual and Jacobian data) is that of a load that keeps nothing, on the NumPy and the
compiled path and across them."""

import importlib.util

import numpy as np
import pytest

from cnnpath.devices import mos_kernels
from cnnpath.mna import Simulator
from cnnpath.netlist.reader import read_text

from test_mos_kernels import ring

HAVE_NUMBA = importlib.util.find_spec("numba") is not None
STATES = ("state0", "state1", "state2")
NAMES = ("vbs", "vgs", "vds", "von")
PATHS = ["numpy"] + (["compiled"] if HAVE_NUMBA else [])


def use(grp, path):
    grp.use_kernel(None if path == "numpy" else
                   lambda loads, ahead=0.0: mos_kernels.load_kernel(loads, True))


def load(system, path, states, init, x_ext):
    """Copies of one load's outputs: the system's residual and Jacobian data, the group's
    derivatives, state and limiting flags."""
    grp = system.mos
    use(grp, path)
    for w in STATES:
        setattr(grp, w, {n: a.copy() for n, a in states[w].items()})
    grp.init = init
    f, ders = system._evaluate_nonlinear(x_ext)
    return [a.copy() for a in (f, system.jacobian_nl(ders), ders[0])] + \
        [grp.state0[n].copy() for n in NAMES] + [grp.limited.copy()]


def moves(system, init, i):
    """(what, change): each moves one input of transistor ``i`` (its drain's iterate
    voltage, a state it reads) by an ulp, the accepted states a prediction extrapolates by
    1e-9 of their value (an ulp of one may round away in the extrapolation), or the
    prediction's factor by an ulp."""
    def up(a, j):
        a[j] = np.nextafter(a[j], np.inf) if init is None else a[j] * (1 + 1e-9)

    def state(w, n):
        return f"{w} {n}", lambda states, x: up(states[w][n], i)

    if init is None:
        return [("drain voltage", lambda states, x: up(x, int(system.mos.d[i])))] + \
            [state("state0", n) for n in NAMES]
    return [state(w, n) for w in ("state1", "state2") for n in NAMES[:3]] + \
        [state("state0", "von"), ("xfact", None)]


@pytest.mark.parametrize("first", PATHS)
@pytest.mark.parametrize("second", PATHS)
@pytest.mark.parametrize("init", [None, ("pred", 0.7)], ids=["iterate", "prediction"])
def test_a_moved_input_is_evaluated_again_and_the_rest_kept(first, second, init):
    text = read_text(ring(40))
    keeping, fresh = Simulator(text).system, Simulator(text).system
    grp = keeping.mos
    k = len(grp)
    rng = np.random.default_rng(3)
    i = int(rng.integers(k))
    for trial, (what, change) in enumerate(moves(keeping, init, i) * 3):
        spread = [0.05, 1.0, 6.0][trial % 3]
        states = {w: {n: rng.normal(0.0, spread, k) for n in NAMES} for w in STATES}
        x_ext = np.append(rng.normal(0.9, spread, keeping.n), 0.0)
        load(keeping, first, states, init, x_ext)
        moved, x_moved, init_moved = {w: {n: a.copy() for n, a in s.items()}
                                      for w, s in states.items()}, x_ext.copy(), init
        if change is None:
            init_moved = ("pred", np.nextafter(init[1], np.inf))
        else:
            change(moved, x_moved)
        before = grp.reused
        got = load(keeping, second, moved, init_moved, x_moved)
        kept = grp.reused - before
        fresh.mos._kept = None  # keeps nothing
        ref = load(fresh, second, moved, init_moved, x_moved)
        assert fresh.mos.reused == 0
        for u, v in zip(got, ref):
            assert u.tobytes() == v.tobytes(), what
        if change is None:
            assert kept < k // 2  # the factor moves (nearly) every extrapolation
        else:
            assert 0 < kept < k, what  # the others kept their results, transistor i not


@pytest.mark.parametrize("path", PATHS)
def test_a_junction_start_keeps_nothing_for_the_next_load(path):
    """After an operating point's first load (not a function of the inputs compared) the
    next load evaluates every transistor, as one that keeps nothing."""
    text = read_text(ring(40))
    keeping, fresh = Simulator(text).system, Simulator(text).system
    rng = np.random.default_rng(4)
    k = len(keeping.mos)
    states = {w: {n: rng.normal(0.0, 1.0, k) for n in NAMES} for w in STATES}
    x_ext = np.append(rng.normal(0.9, 1.0, keeping.n), 0.0)
    load(keeping, path, states, None, x_ext)
    load(keeping, path, states, ("jct",), x_ext)
    before = keeping.mos.reused
    got = load(keeping, path, states, None, x_ext)
    assert keeping.mos.reused == before
    ref = load(fresh, path, states, None, x_ext)
    assert all(u.tobytes() == v.tobytes() for u, v in zip(got, ref))
