"""The B sources' residual and Jacobian summed in one pass (mna/nl_sums.py) against the
group-by-group sums they replace: the same arrays bit for bit, signed zeros included, and the
plain sums kept where the order of the additions would differ."""

import copy
import subprocess
import sys

import numpy as np
import pytest

from cnnpath.mna import Simulator
from cnnpath.netlist.reader import read_text

# three templates on their own rows (V-type too), as the Roessler oscillators have them
SEPARATE = """separate rows
c1 x 0 1
c2 y 0 1
c3 z 0 1
c4 w 0 1
bx 0 x I=-v(y)-v(z)
by y 0 I=v(x)+0.2*v(y)
bz 0 z I=0.2+v(z)*(v(x)-3)
bw d 0 V=1.8/(1+exp((v(w)-0.9)/0.05))
rw d w 1k
r1 x y 1k
.tran 1m 10m uic
.end
"""

# two groups feed node a, and one group has two entries on a slot (b1 and b3 both on a, a)
SHARED = """shared rows
c1 a 0 1
c2 b 0 1
b1 0 a I=v(a)*v(b)
b3 0 a I=v(a)*v(b)
b2 a b I=exp(v(a))
r1 a b 1k
.tran 1m 10m uic
.end
"""


def _system(text):
    return Simulator(read_text(text)).system


def _plain(system):
    """The same system summing group by group."""
    other = copy.copy(system)
    other._nl_rows = other._nl_sums = None
    return other


def _same(a, b):
    return a.shape == b.shape and np.array_equal(a.view(np.int64), b.view(np.int64))


def _inputs(n):
    rng = np.random.default_rng(5)
    yield np.zeros(n)
    yield -np.zeros(n)  # -0.0 everywhere: -v(y)-v(z) is +0.0, -(+0.0) rows are -0.0
    for scale in (1e-3, 1.0, 50.0):
        yield rng.normal(0.0, scale, n)
    x = rng.normal(0.0, 1.0, n)
    x[::2] = -0.0
    yield x


# one group: its values written as they are, -0.0 kept as the group's own part keeps it
SINGLE = """one group
c1 x 0 1
c2 y 0 1
bx 0 x I=-v(y)
by 0 y I=-v(x)
r1 x 0 1k
.tran 1m 10m uic
.end
"""


@pytest.mark.parametrize("text, sums", [(SEPARATE, True), (SINGLE, False)])
def test_one_pass_is_the_group_sums_bit_for_bit(text, sums):
    s = _system(text)
    assert s._nl_rows is not None and (s._nl_sums is not None) is sums
    if not sums:  # bx, by feed the consecutive rows x, y: written as one slice
        assert any(isinstance(rows[0], slice) for _, *plan in s._nl_rows.plans
                   for rows in plan if rows is not None)
    p = _plain(s)
    for x in _inputs(s.n):
        x_ext = np.append(x, 0.0) if s.nl_reads_ground else x
        f, ders = s._evaluate_nonlinear(x_ext)
        g, ders_p = p._evaluate_nonlinear(x_ext)
        assert _same(f, g)
        assert all(_same(u, v) for u, v in zip(ders, ders_p))
        assert _same(s.jacobian_nl(ders), p.jacobian_nl(ders))


def test_shared_rows_and_slots_keep_the_group_sums():
    s = _system(SHARED)
    assert s._nl_rows is None  # node a is fed by two groups
    assert s._nl_sums is None  # b1 and b3 put two entries on one slot


def test_whole_run_is_the_same():
    """A transient over the one-pass sums gives the plain sums' points bit for bit."""
    runs = []
    for plain in (False, True):
        sim = Simulator(read_text(SEPARATE))
        if plain:
            sim.system._nl_rows = sim.system._nl_sums = None
        res = sim.tran(1e-3, 10e-3, uic=True)
        runs.append((res.time, res.states))
    (t0, x0), (t1, x1) = runs
    assert len(t0) > 10 and _same(t0, t1) and _same(x0, x1)




def test_setting_them_up_leaves_numpy_ma_unloaded():
    """np.unique imports numpy.ma (15 ms) on first use: the setup of the sums does not."""
    code = ("import sys\nfrom cnnpath.mna import Simulator\nfrom cnnpath.netlist.reader import "
            f"read_text\nsim = Simulator(read_text({SEPARATE!r}))\n"
            "assert sim.system._nl_rows is not None\nprint('numpy.ma' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False"
