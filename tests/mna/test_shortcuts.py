"""Shortcuts that decide without the per-unknown arrays: the truncation-error cap
(mna/integration.py, orders 1 and 2) and Newton's convergence test (mna/newton.py). Each must give what the
full computation gives, bit for bit, and must be taken often enough to matter."""

import numpy as np
import pytest

from cnnpath.mna import integration
from cnnpath.mna.newton import Tolerances


@pytest.mark.parametrize("method, order", [("gear", 1), ("trap", 2), ("gear", 2)])
def test_the_lte_cap_never_changes_the_step_taken(method, order):
    """truncation_step with ``cap`` skips the per-capacitor quotients (returns (cap, -1)) only
    when every one is provably at least cap: min(cap, result) is then the full computation's,
    bit for bit."""
    rng = np.random.default_rng(11)
    shortcuts = 0
    for trial in range(300):
        n = 40
        q3 = 5e-13 * rng.uniform(0.2, 3.0, n)
        q2 = q3 + 1e-14 * rng.standard_normal(n)
        q1 = q2 + 1e-14 * rng.standard_normal(n) * rng.random()
        q0 = q1 + 1e-14 * rng.standard_normal(n) * 10.0 ** rng.uniform(-5, 0)
        qs = [q0, q1, q2, q3]
        ccap0, ccap1 = 1e-5 * rng.standard_normal(n), 1e-5 * rng.standard_normal(n)
        deltas = [1e-9 * rng.uniform(0.5, 2) for _ in range(3)]
        tols = (1e-3, 1e-12, 1e-14, 7.0)
        d, k = integration.truncation_step(method, order, qs, ccap0, ccap1, deltas, *tols)
        cap = d * rng.choice([0.01, 0.3, 0.999, 1.0, 1.001, 2.0])
        dc, kc = integration.truncation_step(method, order, qs, ccap0, ccap1, deltas, *tols,
                                             cap=cap)
        if kc == -1:
            shortcuts += 1
            assert dc == cap and d >= cap
        else:
            assert (dc, kc) == (d, k)
        assert min(cap, dc) == min(cap, d)
    assert 30 < shortcuts < 250


def test_no_error_and_abstol_zero_takes_the_full_quotients():
    """abstol 0 and equal charges: the bound has no divisor, the quotients decide (inf)."""
    q = np.full(5, 1e-13)
    with np.errstate(divide="ignore"):
        d, k = integration.truncation_step("trap", 2, [q] * 4, np.zeros(5), np.zeros(5),
                                           [1e-9] * 3, 1e-3, 0.0, 1e-14, 7.0, cap=2e-9)
    assert k >= 0


class _S:
    is_voltage = np.array([True] * 30 + [False] * 10)


def _full(tol, x_new, x_old):
    t = tol.reltol * np.maximum(np.abs(x_new), np.abs(x_old)) + tol.atol
    return bool((np.abs(x_new - x_old) <= t).all())


def test_convergence_shortcut_is_the_full_test():
    tol = Tolerances(_S(), reltol=1e-3, vntol=1e-6, abstol=1e-12)
    rng = np.random.default_rng(3)
    passed = shortcuts = 0
    for trial in range(2000):
        x_old = rng.normal(0, 1, 40) * 10.0 ** rng.uniform(-9, 1, 40)
        step = 10.0 ** rng.uniform(-16, -4)
        x_new = x_old + step * rng.standard_normal(40)
        if trial % 5 == 0:
            x_new[rng.integers(40)] = x_old[0] + 1.0  # one far outside
        want = _full(tol, x_new, x_old)
        abs_old = np.abs(x_old)
        assert tol.converged(x_new, x_old) is want
        assert tol.converged(x_new, x_old, abs_old, float(abs_old.min())) is want
        passed += want
        shortcuts += bool(np.abs(x_new - x_old).max() <= tol.reltol * abs_old.min() + 1e-12)
    assert 200 < passed < 1800 and shortcuts > 100
