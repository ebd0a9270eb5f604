"""The fused numba kernels of a latent-rows Newton iteration (``mna.latent``), imported only
through ``mna.jit.kernels()`` (module ``jitkernels`` takes them up). Compiled with
``cache=True``, no fastmath.

Per iteration the live rows are read twice instead of in a dozen gathered passes:

* ``live_rows``: on the rows to form, the cell law (``jitkernels.pwl_rows``), f0
  (``jitkernels.f0_rows``) and the residual (``jitkernels.residual_rows``), one call; then
  the smallest |x| over the live rows;
* ``live_sources``: over the live rows, max |F|, max |x| and the sources of the front's
  active set (|c| = |F / d| above tau, ``front.Reach.active_from``), in live-row order.

Each does the separate kernels' (and the NumPy code's) arithmetic in the same order, so the
results are equal bit for bit.
"""

from numba import njit

from .jitkernels import f0_rows, pwl_rows, residual_rows


@njit(cache=True)
def live_rows(rows, live, x, xs, seg_slope, seg_icpt, sign, fnl, nld, changed, stamp, point,
              cap_of, qa, qb, c1, mode, w1, w2, base, wave_rows, wave_vals, f0, offsets, data,
              F, xmin):
    """Law, f0 and residual on ``rows`` by ``jitkernels.pwl_rows``, ``f0_rows`` and
    ``residual_rows`` (the rows whose slope changed go to ``changed``), then min(xmin, |x|
    over ``live``) (NaN when one is NaN). Returns (count of changed rows, the new xmin)."""
    m = pwl_rows(rows, x, xs, seg_slope, seg_icpt, sign, fnl, nld, changed)
    f0_rows(rows, stamp, point, cap_of, qa, qb, c1, mode, w1, w2, base, wave_rows, wave_vals,
            f0)
    residual_rows(rows, x, f0, fnl, offsets, data, F)
    lo = xmin
    for i in range(live.shape[0]):
        v = abs(x[live[i]])
        if v < lo or v != v:
            lo = v
    return m, lo


@njit(cache=True)
def live_sources(live, F, x, inv_d, pos, tau, big, ac_big):
    """Over ``live``: (max |F|, max |x|, count of sources); each row with
    |c| = |F * inv_d[pos]| > tau writes its solve-order position to ``big`` and its |c| to
    ``ac_big``, in the order of ``live`` (maxima NaN when a value is NaN; 0 when empty)."""
    fmax = 0.0
    hi = 0.0
    m = 0
    for i in range(live.shape[0]):
        r = live[i]
        f = F[r]
        v = abs(f)
        if v > fmax or v != v:
            fmax = v
        v = abs(x[r])
        if v > hi or v != v:
            hi = v
        p = pos[r]
        ac = abs(f * inv_d[p])
        if ac > tau:
            big[m] = p
            ac_big[m] = ac
            m += 1
    return fmax, hi, m
