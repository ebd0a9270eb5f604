"""The numba kernels of ``mna.jit`` (imported only through ``mna.jit.kernels()``, which
says what each does and when they are used). Compiled with ``cache=True``, no fastmath."""

import math

import numpy as np
from numba import njit


@njit(cache=True)
def dia_rows(c, offsets, data, x, out):
    """out = c + A x, A (len(c), len(x)) stored by diagonals (``kernels.DiagonalLayout``):
    each row's products added in diagonal order, as SciPy's ``dia_matvec`` adds them (the
    same sums). On 5 diagonals (a cell grid's pattern and its red-black blocks) row after
    row (``_rows5``), else diagonal after diagonal. ``c`` may be ``out`` (slower), not ``x``."""
    if offsets.shape[0] == 5:
        _rows5(c, c, False, offsets, data, x, out)
        return
    nr, nc = c.shape[0], x.shape[0]
    for i in range(nr):
        out[i] = c[i]
    for k in range(offsets.shape[0]):
        o = offsets[k]
        i0, j0 = max(0, -o), max(0, o)
        row = data[k]
        for m in range(min(nr + o, nc) - j0):
            out[i0 + m] += row[j0 + m] * x[j0 + m]


@njit(cache=True)
def _edge_rows(c, c2, two, offsets, data, x, out, start, stop):
    """``_rows5`` for the rows start..stop-1 by a loop over each row's diagonals, a
    diagonal's product where its column lies inside the matrix."""
    nc = x.shape[0]
    for i in range(start, stop):
        s = c[i] + c2[i] if two else c[i]
        for k in range(offsets.shape[0]):
            j = i + offsets[k]
            if 0 <= j < nc:
                s += data[k, j] * x[j]
        out[i] = s


@njit(cache=True)
def _rows5(c, c2, two, offsets, data, x, out):
    """``dia_rows`` on 5 diagonals, row after row: per row c (with ``two``, c + c2), then
    the 5 products in diagonal order, the sums ``dia_rows`` forms diagonal after diagonal.
    The rows whose 5 columns all lie inside the matrix run as one loop over contiguous
    slices, which the compiler vectorises across rows (each row's additions kept in order;
    ``out`` must not share memory with c, c2 or x, or it runs scalar), the others by
    ``_edge_rows``."""
    nr, nc = c.shape[0], x.shape[0]
    o0, o1, o2, o3, o4 = offsets[0], offsets[1], offsets[2], offsets[3], offsets[4]
    lo = max(0, -o0, -o1, -o2, -o3, -o4)
    hi = min(nr, nc - o0, nc - o1, nc - o2, nc - o3, nc - o4)
    if hi < lo:
        hi = lo
    if lo > nr:
        lo = hi = nr
    _edge_rows(c, c2, two, offsets, data, x, out, 0, lo)
    a0, x0 = data[0, lo + o0:hi + o0], x[lo + o0:hi + o0]
    a1, x1 = data[1, lo + o1:hi + o1], x[lo + o1:hi + o1]
    a2, x2 = data[2, lo + o2:hi + o2], x[lo + o2:hi + o2]
    a3, x3 = data[3, lo + o3:hi + o3], x[lo + o3:hi + o3]
    a4, x4 = data[4, lo + o4:hi + o4], x[lo + o4:hi + o4]
    cc, dd, oo = c[lo:hi], c2[lo:hi], out[lo:hi]
    for i in range(hi - lo):  # (``two`` is the same for every row: the loop is split on it)
        s = cc[i] + dd[i] if two else cc[i]
        s += a0[i] * x0[i]
        s += a1[i] * x1[i]
        s += a2[i] * x2[i]
        s += a3[i] * x3[i]
        s += a4[i] * x4[i]
        oo[i] = s
    _edge_rows(c, c2, two, offsets, data, x, out, hi, nr)


@njit(cache=True)
def max_change(a, b):
    """max |a - b| (0 when empty; NaN when one is NaN). The NaN test is a flag apart from
    the maximum, so that the compiler vectorises the loop."""
    d = 0.0
    nan = False
    for i in range(a.shape[0]):
        v = abs(a[i] - b[i])
        nan |= v != v
        d = v if v > d else d
    return math.nan if nan else d


@njit(cache=True)
def _log_ratio(num, den):
    """ceil(log(num) / log(den)) as an int; -1 when ``num`` is not positive (``math.log``
    refuses it: the caller's Python code then raises as before)."""
    if not num > 0.0:
        return -1
    return math.ceil(math.log(num) / math.log(den))


@njit(cache=True)
def _apriori(d, tol, g):
    """``DominantJacobian._sweep_count``: the sweeps after which the a-priori bound meets
    ``tol``; -1 when its logarithm's argument is not positive."""
    if d <= tol or g == 0.0:
        return 1
    a = _log_ratio(tol * (1.0 - g) / d, g)
    if a < 0:
        return -1
    return a if a > 1 else 1


@njit(cache=True)
def _next_check(k, d, d_first, tol, bound, g, apriori):
    """``_sweep``'s next sweep to check after a failed check at sweep ``k`` (``bound`` above
    ``tol``): from the rate the second sweep shows, never past ``apriori``; -1 when a
    logarithm's argument is not positive."""
    target = k + 1
    if k == 2 and d > 0.0:
        rate = d / d_first
        if not rate < g:  # Python's min(g, rate)
            rate = g
        more = 1
        if rate > 0.0:
            more = _log_ratio(tol / bound, rate)
            if more < 0:
                return -1
        ahead = k + more
        if apriori < ahead:
            ahead = apriori
        if ahead > target:
            target = ahead
    return target


@njit(cache=True)
def _tolerance(last, scale, eps):
    """eps max(scale, max |last|), as ``_sweep`` forms it."""
    hi = 0.0
    for i in range(last.shape[0]):
        v = abs(last[i])
        if v > hi:
            hi = v
    return eps * (hi if hi > scale else scale)  # Python's max(scale, hi)


@njit(cache=True)
def _half(gathered, c, off, data, cols, vals, x, out):
    """One half sweep, out = c + A x: by diagonals (``dia_rows``: ``off``, ``data``) or on
    gathered rows (``gathered_rows``: ``cols``, ``vals``). (A flag, not a function argument:
    numba does not cache a kernel that takes the row function as an argument.)"""
    if gathered:
        gathered_rows(c, cols, vals, x, out)
    else:
        dia_rows(c, off, data, x, out)


@njit(cache=True)
def _sweeps(gathered, c_r, c_b, off_r, data_r, off_b, data_b, cols_r, vals_r, cols_b, vals_b,
            y_old, y, red, scale, gamma, eps, max_sweeps):
    """The red-black sweeps and ``_sweep``'s stopping rule shared by ``rb_solve`` and
    ``front_solve`` (half sweeps by ``_half``), the red rows then formed from the black
    solution into ``red``. Returns (sweeps done, status, black solution): status 0 or 1 as
    those kernels return it, -1 or -2 as they do."""
    prev, last = y_old, y
    _half(gathered, c_r, off_r, data_r, cols_r, vals_r, prev, red)
    _half(gathered, c_b, off_b, data_b, cols_b, vals_b, red, last)
    d = max_change(last, prev)
    k = 1
    in_y = True  # the latest iterate is in ``y`` (else in ``y_old``)
    if d - d == 0.0 and d != 0.0:  # finite and nonzero: the bound decides
        tol = _tolerance(last, scale, eps)
        g = gamma
        d_first = d
        apriori = _apriori(d, tol, g)
        if apriori < 0:
            return k, -2, last
        target = apriori if apriori < 2 else 2
        while True:
            if k < target:
                for _ in range(target - k):
                    _half(gathered, c_r, off_r, data_r, cols_r, vals_r, last, red)
                    _half(gathered, c_b, off_b, data_b, cols_b, vals_b, red, prev)
                    last, prev = prev, last
                    in_y = not in_y
                d = max_change(last, prev)
                k = target
            bound = g / (1.0 - g) * d
            if bound <= tol:
                break
            if k >= max_sweeps:
                return k, -1, last
            target = _next_check(k, d, d_first, tol, bound, g, apriori)
            if target < 0:
                return k, -2, last
    _half(gathered, c_r, off_r, data_r, cols_r, vals_r, last, red)
    return k, 1 if in_y else 0, last


_NO_INT2 = np.zeros((0, 0), np.int64)
_NO_VAL2 = np.zeros((0, 0))
_NO_INT1 = np.zeros(0, np.int64)


@njit(cache=True)
def rb_solve(c_r, c_b, off_r, data_r, off_b, data_b, y_old, y, red, scale, gamma, eps,
             max_sweeps, red_at, black_at, out):
    """``DominantJacobian._red_black`` with ``_sweep``'s stopping rule in one call: the
    red-black sweeps (red rows from black, black from red, by ``dia_rows``) from the black
    iterate ``y_old`` (``y``, ``red``: scratch) until
    gamma / (1 - gamma) |y_k - y_k-1| <= eps max(scale, |y_k|), checked where ``_sweep``
    checks it, then the red rows from the black ones and both into ``out`` at ``red_at``,
    ``black_at``. Returns (sweeps done, status): status 0 or 1, the black solution is in
    ``y_old`` or ``y``; -1 after ``max_sweeps`` (``out`` untouched); -2 when a logarithm's
    argument is not positive (``out`` untouched: the Python code runs instead)."""
    k, status, last = _sweeps(False, c_r, c_b, off_r, data_r, off_b, data_b, _NO_INT2,
                              _NO_VAL2, _NO_INT2, _NO_VAL2, y_old, y, red, scale, gamma,
                              eps, max_sweeps)
    if status >= 0:
        for i in range(red.shape[0]):
            out[red_at[i]] = red[i]
        for i in range(last.shape[0]):
            out[black_at[i]] = last[i]
    return k, status


@njit(cache=True)
def gathered_rows(c, cols, vals, x, out):
    """out[:len(c)] = c + A[rows] x for rows gathered by diagonals (``front.GatheredRows``:
    ``vals[k, i]`` multiplies ``x[cols[k, i]]``), diagonal after diagonal, the same sums as
    its ``apply``. With five diagonals (a grid's red-black blocks) row after row, each row's
    sum held in a register: the same sums in the same order (13 000 rows: 47 us against 76 us
    diagonal after diagonal)."""
    m = c.shape[0]
    if cols.shape[0] == 0:
        out[:m] = c
        return
    if cols.shape[0] == 5:
        c0, c1, c2, c3, c4 = cols[0], cols[1], cols[2], cols[3], cols[4]
        v0, v1, v2, v3, v4 = vals[0], vals[1], vals[2], vals[3], vals[4]
        for i in range(m):
            s = c[i] + v0[i] * x[c0[i]]
            s += v1[i] * x[c1[i]]
            s += v2[i] * x[c2[i]]
            s += v3[i] * x[c3[i]]
            s += v4[i] * x[c4[i]]
            out[i] = s
        return
    ck, vk = cols[0], vals[0]
    for i in range(m):
        out[i] = c[i] + vk[i] * x[ck[i]]
    for k in range(1, cols.shape[0]):
        ck, vk = cols[k], vals[k]
        for i in range(m):
            out[i] += vk[i] * x[ck[i]]


@njit(cache=True, inline="always")
def _left_of(a, v):
    """The first position of the sorted ``a`` whose entry is not below ``v``
    (``np.searchsorted(a, v)``)."""
    lo, hi = 0, a.shape[0]
    while lo < hi:
        mid = (lo + hi) // 2
        if a[mid] < v:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(cache=True)
def gathered_refresh(rows, changed, at, flat, vals, edge):
    """``front.GatheredRows.take`` after refills: for each block row of ``changed`` that is
    one of the sorted ``rows`` (found as ``np.searchsorted`` finds it), its values again
    (``vals[k, j] = flat[at[k, j]]``), then the entries ``edge`` that read the spare column
    (flat positions of ``vals`` and ``at``, as their ``reshape(-1)``). Copies only."""
    m = rows.shape[0]
    for i in range(changed.shape[0]):
        c = changed[i]
        lo = _left_of(rows, c)
        if lo < m and rows[lo] == c:
            for k in range(at.shape[0]):
                vals[k, lo] = flat[at[k, lo]]
    for i in range(edge.shape[0]):
        e = edge[i]
        vals[e // m, e % m] = flat[at[e // m, e % m]]


@njit(cache=True)
def front_solve(c_r, c_b, cols_r, vals_r, cols_b, vals_b, y_old, y, red, scale, gamma, eps,
                max_sweeps):
    """``DominantJacobian._front_sweeps`` in one call: ``rb_solve``'s sweeps and stopping
    rule by ``gathered_rows`` (the iterates hold the active rows' values, then a zero, which
    stays), the red rows from the black solution left in ``red``. Returns (sweeps done,
    status) as ``rb_solve`` does."""
    k, status, _ = _sweeps(True, c_r, c_b, _NO_INT1, _NO_VAL2, _NO_INT1, _NO_VAL2, cols_r,
                           vals_r, cols_b, vals_b, y_old, y, red, scale, gamma, eps,
                           max_sweeps)
    return k, status


@njit(cache=True)
def scaled_rows(rhs, unknowns, pos, inv_d, out):
    """out = rhs[unknowns] * inv_d[pos] (``DominantJacobian.solve_rows``'s right-hand sides of
    the active set: unknown and solve-order position of each of its rows)."""
    for i in range(out.shape[0]):
        out[i] = rhs[unknowns[i]] * inv_d[pos[i]]


@njit(cache=True)
def pwl_keep(x, slope, icpt, lo, hi, xs, seg_slope, seg_icpt, seg_lo, seg_hi, val, new_slope):
    """Value into ``val``; True when some x left its segment [lo, hi): then the slopes are
    written into ``new_slope`` (``slope`` may be held as derivatives) and ``icpt``, ``lo``,
    ``hi`` updated in place. A moved x's segment is the count of breakpoints <= x."""
    m = x.shape[0]
    moved = False
    for i in range(m):
        if x[i] < lo[i] or x[i] >= hi[i]:
            moved = True
            break
    if moved:
        for i in range(m):
            xi = x[i]
            if xi < lo[i] or xi >= hi[i]:
                k = 0
                for v in xs:
                    if xi >= v:
                        k += 1
                new_slope[i] = seg_slope[k]
                icpt[i] = seg_icpt[k]
                lo[i] = seg_lo[k]
                hi[i] = seg_hi[k]
            else:
                new_slope[i] = slope[i]
        slope = new_slope
    for i in range(m):
        v = slope[i] * x[i]
        v += icpt[i]
        val[i] = v
    return moved


@njit(cache=True)
def residual_rows(rows, x, f0, fnl, offsets, data, out):
    """out[r] = (f0[r] + fnl[r]) + the products of row r of a square matrix stored by
    diagonals, diagonal after diagonal (a column outside the matrix reads the spare zero
    column against x[0]), for each r in ``rows`` (``mna.latent``)."""
    n = x.shape[0]
    spare = data.shape[1] - 1
    for i in range(rows.shape[0]):
        r = rows[i]
        f = f0[r] + fnl[r]
        for k in range(offsets.shape[0]):
            j = r + offsets[k]
            if 0 <= j < n:
                f += data[k, j] * x[j]
            else:
                f += data[k, spare] * x[0]
        out[r] = f


@njit(cache=True)
def pwl_rows(rows, x, xs, seg_slope, seg_icpt, sign, fnl, nld, changed):
    """One PWL law on the cells ``rows`` (each its own row and input): fnl[r] = 0 + sign
    value, nld[r] = 0 + sign slope; the rows whose slope changed go to ``changed``, their
    count is returned (``mna.latent``)."""
    m = 0
    for i in range(rows.shape[0]):
        r = rows[i]
        xi = x[r]
        k = 0
        for v in xs:
            if xi >= v:
                k += 1
        slope = seg_slope[k]
        val = slope * xi
        val += seg_icpt[k]
        a = 0.0
        d = 0.0
        if sign > 0:
            a += val
            d += slope
        else:
            a += -val
            d += -slope
        fnl[r] = a
        if d != nld[r]:
            changed[m] = r
            m += 1
        nld[r] = d
    return m


@njit(cache=True)
def newton_update(act, y, x, reltol, atol, check, moved, new):
    """Newton's update x[act] -= y with ngspice's test (``mna.latent``): returns -1 when an
    updated value is not finite (nothing applied), -2 when ``check`` and every |x_new - x|
    is within reltol max(|x_new|, |x|) + atol (nothing applied), else the count of unknowns
    moved for the first time at this point, written to ``new`` (``moved`` marks them) after
    applying the update."""
    ok = True
    for i in range(act.shape[0]):
        xa = x[act[i]]
        xn = xa - y[i]
        if not (xn - xn == 0.0):  # NaN or infinite
            return -1
        if check and ok:
            lim = max(abs(xn), abs(xa)) * reltol + atol
            if not abs(xn - xa) <= lim:
                ok = False
    if check and ok:
        return -2
    m = 0
    for i in range(act.shape[0]):
        r = act[i]
        x[r] = x[r] - y[i]
        if y[i] != 0.0 and not moved[r]:
            moved[r] = True
            new[m] = r
            m += 1
    return m


@njit(cache=True)
def reading_rows(act, y, col_ptr, col_rows, mark, token, out):
    """The rows that read an unknown of ``act`` with a nonzero update (a column's rows in
    the CSC pattern ``col_ptr``, ``col_rows``), each once (``mark`` holds ``token`` for
    those already written); returns their count, written to ``out``."""
    m = 0
    for i in range(act.shape[0]):
        if y[i] == 0.0:
            continue
        j = act[i]
        for p in range(col_ptr[j], col_ptr[j + 1]):
            r = col_rows[p]
            if mark[r] != token:
                mark[r] = token
                out[m] = r
                m += 1
    return m


@njit(cache=True, inline="always")
def _history(mode, w1, w2, qa, qb, c1, k):
    """Capacitor ``k``'s history term h (ccap = ag0 q + h) by the step formula ``mode`` (1:
    w1 q0, backward Euler; 2: w1 q0 - ccap1, trap; 3: w1 q0 + w2 q1, Gear 2; ``qa``, ``qb``,
    ``c1``: q0, q1, ccap1 per capacitor), as ``integration.step_formula`` forms it. (Inlined
    into its callers: numba does not inline a plain call, a call per row.)"""
    if mode == 1:
        return w1 * qa[k]
    if mode == 2:
        return w1 * qa[k] - c1[k]
    return w1 * qa[k] + w2 * qb[k]


@njit(cache=True)
def f0_rows(rows, stamp, point, cap_of, qa, qb, c1, mode, w1, w2, base, wave_rows, wave_vals,
            f0):
    """f0 = hist - b on the ``rows`` not yet stamped ``point`` (``mna.latent``), stamping them:
    hist from the row's capacitor (``cap_of``, -1: none, 0) by the step formula ``mode``
    (1: w1 q0, backward Euler; 2: w1 q0 - ccap1, trap; 3: w1 q0 + w2 q1, Gear 2; ``qa``,
    ``qb``, ``c1``: q0, q1, ccap1 per capacitor), b from ``base`` or, at the sorted
    ``wave_rows``, ``wave_vals``."""
    nw = wave_rows.shape[0]
    for i in range(rows.shape[0]):
        r = rows[i]
        if stamp[r] == point:
            continue
        stamp[r] = point
        k = cap_of[r]
        h = _history(mode, w1, w2, qa, qb, c1, k) if k >= 0 else 0.0
        b = base[r]
        if nw:
            lo = _left_of(wave_rows, r)
            if lo < nw and wave_rows[lo] == r:
                b = wave_vals[lo]
        f0[r] = h - b

# --------------------------------------------------------------------------- fused passes
# The latent rows' Newton iteration reads the live rows twice instead of in a dozen gathered
# passes (``mna.jit.fused``). They live in this file because numba checks a cached function
# against its own source file only: a caller in another file would keep the machine code of
# an edited kernel it calls.
#
# * ``live_rows``: on the rows to form, the cell law (``pwl_rows``), f0 (``f0_rows``) and the
#   residual (``residual_rows``), one call; then the smallest |x| over the live rows;
# * ``live_sources``: over the live rows, max |F|, max |x| and the sources of the front's
#   active set (|c| = |F / d| above tau, ``front.Reach.active_from``), in live-row order.
#
# Each does the separate kernels' (and the NumPy code's) arithmetic in the same order, so the
# results are equal bit for bit.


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


@njit(cache=True)
def settle_rows(live, cap_of, busy, keep_live, F, inv_d, pos, thr, live_mask, left):
    """``LatentPoints._settle`` over ``live``: a row whose capacitor (``cap_of``; -1 reads
    the spare last entry of ``busy``) is not ``busy``, that no source keeps live and whose
    |c| = |F * inv_d[pos]| is at most ``thr`` comes to rest (``live_mask`` False). Returns
    (rows come to rest, their largest |c|, their largest |F|, rows left live); the rows left
    live go to ``left`` in the order of ``live``."""
    m = 0
    n_left = 0
    cmax = 0.0
    fmax = 0.0
    for i in range(live.shape[0]):
        r = live[i]
        if not busy[cap_of[r]] and not keep_live[r]:
            f = F[r]
            ac = abs(f * inv_d[pos[r]])
            if ac <= thr:
                live_mask[r] = False
                m += 1
                if ac > cmax:
                    cmax = ac
                if abs(f) > fmax:
                    fmax = abs(f)
                continue
        left[n_left] = r
        n_left += 1
    return m, cmax, fmax, n_left


@njit(cache=True)
def trial_charges(parts, mark, cap_a, cap_c, x, ag0, qa, qb, c1, mode, w1, w2, caps, q0,
                  ccap0):
    """``LatentPoints.trial``: the capacitors of ``parts`` once each, in the order
    ``kernels.distinct`` gives them (``mark``: its scratch), to ``caps``, with their charges
    q0 = C x_a and currents ccap0 = ag0 q0 + h (h by ``f0_rows``' step formula ``mode``);
    returns their count."""
    for i in range(parts.shape[0]):
        mark[parts[i]] = i
    m = 0
    for i in range(parts.shape[0]):
        k = parts[i]
        if mark[k] != i:
            continue
        q = cap_c[k] * x[cap_a[k]]
        caps[m] = k
        q0[m] = q
        ccap0[m] = ag0 * q + _history(mode, w1, w2, qa, qb, c1, k)
        m += 1
    return m


@njit(cache=True)
def set_flags(idx, flags, value):
    """flags[idx] = value (``LatentPoints._settle``'s marks of the capacitors whose history
    still moves)."""
    for i in range(idx.shape[0]):
        flags[idx[i]] = value


@njit(cache=True)
def keep_trial(caps, q0, ccap0, q_row, c_row, c_old, trap, hot, hot_caps):
    """``LatentPoints.accept``'s trial into the newest rows of the charges (``q_row``) and
    currents (``c_row``) at ``caps``; with ``trap`` each one's flag ``hot`` (a current now,
    in ``ccap0``, or at the point before, in ``c_old``), the hot ones to ``hot_caps`` in the
    order of ``caps``. Returns their count."""
    for i in range(caps.shape[0]):
        k = caps[i]
        q_row[k] = q0[i]
        c_row[k] = ccap0[i]
    m = 0
    if trap:
        for i in range(caps.shape[0]):
            k = caps[i]
            h = ccap0[i] != 0.0 or c_old[k] != 0.0
            hot[k] = h
            if h:
                hot_caps[m] = k
                m += 1
    return m


@njit(cache=True)
def charges_currents(c, a, x, ag0, hist, q0, ccap0):
    """``points.FullPoints.trial`` for capacitors from a node to ground: q0 = c x[a] and
    ccap0 = ag0 q0 + hist, each capacitor in one step (``CapacitorGroup.charges`` and the
    trial's currents, the same products and sums)."""
    for k in range(c.shape[0]):
        q = c[k] * x[a[k]]
        q0[k] = q
        v = ag0 * q
        v += hist[k]
        ccap0[k] = v


@njit(cache=True)
def count_above(a, tau, limit):
    """How many entries of ``a`` exceed ``tau`` (a NaN does not), counting only until the
    count exceeds ``limit`` (``front.Reach.active``: more sources than that make no set)."""
    m = 0
    for i in range(a.shape[0]):
        if a[i] > tau:
            m += 1
            if m > limit:
                break
    return m


@njit(cache=True)
def within_reach(big, ac_big, tau, log_q, field, slack):
    """``front.Reach.active_from``'s test of the kept set, all(log(|c| / tau) / log_q <=
    field + 1) over the sources ``big``, decided where NumPy's logarithm cannot decide it
    otherwise: 1 when every source is below its bound by more than ``slack`` (relative, far
    above the few units in the last place two logarithms may differ by), 0 when one is above
    it by more, -1 when one lies within ``slack`` of it (the caller's NumPy test decides)."""
    unsure = False
    for i in range(big.shape[0]):
        v = math.log(ac_big[i] / tau) / log_q
        f = field[big[i]] + 1.0
        s = slack * (abs(f) + 1.0)
        if v > f + s:
            return 0
        if not v < f - s:  # (NaN: not sure)
            unsure = True
    return -1 if unsure else 1


@njit(cache=True)
def reach_build(by_r, r_sorted, indptr, indices, field, limit, touched):
    """``front.Reach._build``'s dilation over the graph (``indptr``, ``indices``) from the
    sources ``by_r`` with reaches ``-r_sorted`` (ascending: farthest first; ``field`` holds
    them): level by level from the farthest reach down, each unknown of field ``level``
    raises to ``level - 1`` every neighbour below that. Writes the sources, then each
    level's raised unknowns (once per level) to ``touched``; returns their count, or -1 past
    ``limit`` (every touched unknown's field reset to -1), counting as ``_build`` counts."""
    nb = by_r.shape[0]
    for i in range(nb):
        touched[i] = by_r[i]
    count = nb
    lo = 0  # the sources not yet reached by the levels
    s, e = 0, 0  # the last level's raised unknowns: touched[s:e]
    for level in range(-r_sorted[0], 0, -1):
        hi = lo
        while hi < nb and r_sorted[hi] == -level:
            hi += 1
        start = count
        for q in range(e - s + hi - lo):
            c = touched[s + q] if q < e - s else by_r[lo + q - (e - s)]
            if field[c] != level:
                continue
            for p in range(indptr[c], indptr[c + 1]):
                j = indices[p]
                if field[j] < level - 1:
                    field[j] = level - 1
                    touched[count] = j
                    count += 1
        if count > limit:
            for i in range(count):
                field[touched[i]] = -1
            return -1
        lo = hi
        s, e = start, count
    return count


@njit(cache=True)
def _nan_max(m, v):
    """max(m, v) as NumPy's reduction takes it: a NaN, once met, is kept."""
    if v > m or v != v:
        return v
    return m


@njit(cache=True)
def newton_residual(f0, fnl, offsets, data, x, out, abs_x):
    """A whole-array Newton iteration's residual and |x| (``mna.newton``): out = (f0 + fnl)
    + A x, A square and stored by diagonals, added diagonal after diagonal as SciPy's
    ``dia_matvec`` adds them (``dia_rows``); abs_x = |x|. Returns (min |x|, max |x|), both
    NaN when an x is, (0, 0) when empty."""
    n = x.shape[0]
    if offsets.shape[0] == 5:  # f0 + fnl formed in the rows' loop (``_rows5``)
        _rows5(f0, fnl, True, offsets, data, x, out)
    else:
        for i in range(n):
            out[i] = f0[i] + fnl[i]
        dia_rows(out, offsets, data, x, out)
    nan = False  # some |x| is NaN
    lo, hi = math.inf, 0.0  # every |x| is at most inf and at least 0
    for i in range(n):
        a = abs(x[i])
        abs_x[i] = a
        nan |= a != a
        lo = a if a < lo else lo
        hi = a if a > hi else hi
    if nan:
        return math.nan, math.nan
    if n == 0:
        return 0.0, 0.0
    return lo, hi


@njit(cache=True)
def diagonal_margin(d, offsum, ad):
    """``DominantJacobian.within``'s diagonal statistics: ad = |d|; returns (min(|d| -
    offsum), max |d|), each NaN when an entry it reads is (NumPy's reductions; with
    offsum >= 0 no entry is -0.0, so the order of the comparisons does not matter)."""
    margin = ad_max = 0.0
    nan_m = nan_a = False
    for i in range(d.shape[0]):
        a = abs(d[i])
        ad[i] = a
        m = a - offsum[i]
        if i == 0:
            margin, ad_max = m, a
        else:
            margin = m if m < margin else margin
            ad_max = a if a > ad_max else ad_max
        nan_m |= m != m
        nan_a |= a != a
    if nan_m:
        margin = math.nan
    if nan_a:
        ad_max = math.nan
    return margin, ad_max


@njit(cache=True)
def within_bound(F, offsum, ad, margin, ad_max, floor, ceiling, reltol, abs_x, atol, scale):
    """``DominantJacobian.within``'s test past its diagonal statistics, with the tolerances
    ``scale * (reltol |x| + atol)`` formed entry by entry (``newton.TolVec.full``): True when
    max |F| / margin <= floor, False when max |F| / ad_max > ceiling, else whether every
    (|F_i| + r_i max|F| / margin) / |d_i| is within its tolerance (stopping at the first
    that is not)."""
    n = F.shape[0]
    fmax = 0.0
    nan = False  # a flag, not a running sum: the loop then vectorises
    for i in range(n):
        a = abs(F[i])
        fmax = a if a > fmax else fmax
        nan |= a != a
    if nan:  # NumPy's maximum is then NaN
        fmax = math.nan
    if fmax / margin <= floor:
        return True
    if fmax / ad_max > ceiling:
        return False
    q = fmax / margin
    for i in range(n):
        b = offsum[i] * q
        b += abs(F[i])
        b /= ad[i]
        t = reltol * abs_x[i] + atol[i]
        if scale != 1.0:
            t = scale * t
        if not b <= t:
            return False
    return True


@njit(cache=True)
def converged(x_new, x, abs_old, reltol, atol, quick):
    """``newton.Tolerances.converged`` in one pass: every |x_new - x| within
    reltol * max(|x_new|, |x|) + atol, or their maximum within ``quick``."""
    n = x.shape[0]
    dmax = 0.0
    ok = True
    for i in range(n):
        d = abs(x_new[i] - x[i])
        dmax = d if i == 0 else _nan_max(dmax, d)
        if ok:
            t = abs(x_new[i])
            o = abs_old[i]
            if not t >= o:  # np.maximum: the larger, or a NaN
                t = o if (o > t or o != o) else t
            t *= reltol
            t += atol[i]
            if not d <= t:
                ok = False
    if n and dmax <= quick:
        return True
    return ok


@njit(cache=True)
def scaled_rhs(rhs, perm, inv_d, c, ac):
    """c = rhs[perm] * inv_d, ac = |c| (``DominantJacobian.solve``); True when every c is
    finite."""
    ok = True
    for i in range(c.shape[0]):
        v = rhs[perm[i]] * inv_d[i]
        c[i] = v
        ac[i] = abs(v)
        if not math.isfinite(v):
            ok = False
    return ok


@njit(cache=True)
def rb_solve_rhs(rhs, perm, inv_d, c, ac, front, tau, limit, n_red, off_r, data_r, off_b,
                 data_b, y_old, y, red, scale, gamma, eps, max_sweeps, red_at, black_at, out):
    """``DominantJacobian.solve`` of a whole array in one call: ``scaled_rhs`` (c, ac), then,
    with ``front`` and every c finite, the front's first test (``count_above``; status -3,
    nothing swept, when at most ``limit`` unknowns have |c| > ``tau``: the front's set may
    take the solve), else ``rb_solve`` on c's red and black parts. Returns ``rb_solve``'s
    (sweeps done, status), or (0, -3)."""
    ok = scaled_rhs(rhs, perm, inv_d, c, ac)
    if front and ok and count_above(ac, tau, limit) <= limit:
        return 0, -3
    return rb_solve(c[:n_red], c[n_red:], off_r, data_r, off_b, data_b, y_old, y, red, scale,
                    gamma, eps, max_sweeps, red_at, black_at, out)


@njit(cache=True)
def newton_step(x, y, x_new, check, abs_old, reltol, atol, quick):
    """Newton's update x_new = x - y (``mna.newton``) with ``kernels.finite``'s test and,
    with ``check``, Newton's test (``converged``) in one call: -1 when some x_new is not
    finite, 1 when ``check`` and the test passes, else 0."""
    fin = True
    for i in range(x.shape[0]):
        v = x[i] - y[i]
        x_new[i] = v
        fin &= v - v == 0.0  # False for NaN and +-inf
    if not fin:
        return -1
    if check and converged(x_new, x, abs_old, reltol, atol, quick):
        return 1
    return 0


@njit(cache=True)
def plus_zero(w, out):
    """out = 0.0 + w (``System.jacobian_nl_diag`` of one group on every row: a zero array
    plus the group's derivatives, so no -0.0); True when every entry is finite (``finite``)."""
    fin = True
    for i in range(w.shape[0]):
        v = 0.0 + w[i]
        out[i] = v
        fin &= v - v == 0.0
    return fin


@njit(cache=True)
def equal(a, b):
    """``np.array_equal(a, b)`` of two 1-d arrays (a NaN equals nothing, -0.0 equals 0.0),
    stopping at the first difference."""
    if a.shape[0] != b.shape[0]:
        return False
    for i in range(a.shape[0]):
        if a[i] != b[i]:
            return False
    return True


@njit(cache=True, inline="always")
def _dominant_rows(d, changed, offsum):
    """Whether every changed row's |d| exceeds its off-diagonal sum (NaN fails)."""
    for i in range(changed.shape[0]):
        c = changed[i]
        if not abs(d[c]) > offsum[c]:
            return False
    return True


@njit(cache=True)
def row_ratios(d, changed, offsum, pos, n_red, ratio):
    """``DominantJacobian._take_rows``'s exact update, its first half: False (nothing
    written) unless every changed row's |d| exceeds its off-diagonal sum; else each one's
    ratio r / |d| into ``ratio`` (solve order, ``pos``) and, over all rows, the largest ratio
    of the red and of the black ones (from 0)."""
    if not _dominant_rows(d, changed, offsum):
        return False, 0.0, 0.0
    m = changed.shape[0]
    for i in range(m):
        c = changed[i]
        ratio[pos[c]] = offsum[c] / abs(d[c])
    rho_r = rho_b = 0.0
    for i in range(n_red):
        rho_r = ratio[i] if ratio[i] > rho_r else rho_r
    for i in range(n_red, ratio.shape[0]):
        rho_b = ratio[i] if ratio[i] > rho_b else rho_b
    return True, rho_r, rho_b


@njit(cache=True)
def row_ratios_bound(d, changed, offsum, pos, n_red, ratio, rho_r, rho_b):
    """``DominantJacobian._take_rows``' update by bounds (``update_rows``): as ``row_ratios``
    on the changed rows, but the red and black maxima are the given ``rho_r``, ``rho_b``
    raised by the changed rows' ratios (Python's max(rho, ratios.max(initial=0.0)))."""
    if not _dominant_rows(d, changed, offsum):
        return False, 0.0, 0.0
    m = changed.shape[0]
    mr = mb = 0.0
    for i in range(m):
        c = changed[i]
        p = pos[c]
        r = offsum[c] / abs(d[c])
        ratio[p] = r
        if p < n_red:
            mr = r if r > mr else mr
        else:
            mb = r if r > mb else mb
    return True, mr if mr > rho_r else rho_r, mb if mb > rho_b else rho_b


@njit(cache=True)
def refill_rows(d, changed, pos, n_red, inv_d, off_r, ncol_r, values_r, flat_r, off_b, ncol_b,
                values_b, flat_b, red_rows, black_rows):
    """Its second half: 1/d of the changed rows into ``inv_d`` and their positions of the two
    blocks stored by diagonals (``_DiagonalBlock.refill``: value times -1/d, a column
    outside the block at the spare column), rows in the order given; the local rows of each
    block into ``red_rows``, ``black_rows``. Returns their counts."""
    nr = nb = 0
    for i in range(changed.shape[0]):
        c = changed[i]
        p = pos[c]
        inv = 1.0 / d[c]
        inv_d[p] = inv
        if p < n_red:
            _refill_row(p, -inv, off_r, ncol_r, values_r, flat_r)
            red_rows[nr] = p
            nr += 1
        else:
            _refill_row(p - n_red, -inv, off_b, ncol_b, values_b, flat_b)
            black_rows[nb] = p - n_red
            nb += 1
    return nr, nb


@njit(cache=True)
def _refill_row(r, neg, offsets, n_cols, values, flat):
    """Row ``r``'s positions of a block stored by diagonals (``flat``, width n_cols + 1):
    ``values`` there times ``neg``, diagonal after diagonal."""
    width = n_cols + 1
    for k in range(offsets.shape[0]):
        col = r + offsets[k]
        if col < 0 or col >= n_cols:
            col = n_cols
        q = k * width + col
        flat[q] = values[q] * neg


@njit(cache=True)
def lte_differences(q0, q1, q2, d0, d1, work):
    """``integration.truncation_step``'s second divided differences at order 1 into ``work``:
    ((q0 - q1) / d0 - (q1 - q2) / d1) / (d0 + d1). Returns (max, min of them, min |q0|), each
    NaN when an entry it reads is (NumPy's reductions)."""
    s = d0 + d1
    n = work.shape[0]
    for i in range(n):  # the quotients alone: a loop the compiler vectorises
        v = (q0[i] - q1[i]) / d0 - (q1[i] - q2[i]) / d1
        v /= s
        work[i] = v
    return _extremes(work, q0)


@njit(cache=True)
def lte_differences2(q0, q1, q2, q3, d0, d1, d2, work):
    """The same at order 2, the third divided differences as ``truncation_step`` writes them
    out: (((q0 - q1) / d0 - (q1 - q2) / d1) / (d1 + d0) - ((q1 - q2) / d1 - (q2 - q3) / d2)
    / (d2 + d1)) / ((d2 + d1) + d0)."""
    s10, s21 = d1 + d0, d2 + d1
    s = s21 + d0
    for i in range(work.shape[0]):
        a = (q0[i] - q1[i]) / d0
        b = (q1[i] - q2[i]) / d1
        c = (q2[i] - q3[i]) / d2
        u = (b - c) / s21
        v = (a - b) / s10 - u
        v /= s
        work[i] = v
    return _extremes(work, q0)


@njit(cache=True, inline="always")
def _extremes(work, q0):
    """(max, min of ``work``, min |q0|), each NaN when an entry it reads is (NumPy's
    reductions)."""
    n = work.shape[0]
    hi = lo = qmin = 0.0
    nan_w = nan_q = False
    for i in range(n):
        v = work[i]
        a = abs(q0[i])
        if i == 0:
            hi = lo = v
            qmin = a
        else:
            hi = v if v > hi else hi
            lo = v if v < lo else lo
            qmin = a if a < qmin else qmin
        nan_w = nan_w or v != v
        nan_q = nan_q or a != a
    if nan_w:
        hi = lo = math.nan
    if nan_q:
        qmin = math.nan
    return hi, lo, qmin


@njit(cache=True)
def _np_maximum(a, b):
    """np.maximum of two floats: a NaN if either is one, else the larger."""
    if a != a:
        return a
    if b != b:
        return b
    return a if a >= b else b


@njit(cache=True)
def lte_steps(work, q0, q1, i0, i1, reltol, abstol, chgtol, trtol, delta, factor):
    """The rest of ``truncation_step`` in one pass: per capacitor trtol max(abstol + reltol
    max(|i0|, |i1|), reltol max(|q0|, |q1|, chgtol) / delta) / max(factor |dd|, abstol) (dd:
    ``work``), and the first smallest (a NaN, the first one): (its value, its index)."""
    best, k = 0.0, 0
    for i in range(work.shape[0]):
        t = _np_maximum(abs(i0[i]), abs(i1[i]))
        t *= reltol
        t += abstol
        q = _np_maximum(abs(q0[i]), abs(q1[i]))
        q = _np_maximum(q, chgtol)
        q *= reltol
        q /= delta
        t = _np_maximum(t, q)
        w = abs(work[i])
        w *= factor
        w = _np_maximum(w, abstol)
        t *= trtol
        t /= w
        if t != t:
            return t, i
        if i == 0 or t < best:
            best, k = t, i
    return best, k


# the kernels ``law_residual`` runs, by names of their own (a test may wrap the public ones)
_pwl_keep, _plus_zero, _newton_residual = pwl_keep, plus_zero, newton_residual


@njit(cache=True)
def law_residual(x, slope, icpt, lo, hi, xs, seg_slope, seg_icpt, seg_lo, seg_hi, val,
                 new_slope, diag, x_copy, f0, offsets, data, out, abs_x):
    """A whole-array Newton iteration's B sources and residual in one call, where one PWL
    law feeds every row from its own unknown (``System.law_residual``): ``pwl_keep`` (val,
    the slopes), when some x left its segment ``plus_zero`` of the new slopes into ``diag``
    (the B sources' Jacobian diagonal), x_copy = x (the evaluation's memo), then
    ``newton_residual`` with val as the B sources' part. Returns (status, min |x|, max |x|):
    status 0 when no x left its segment (``diag`` untouched), else 1 when every entry of
    ``diag`` is finite, 2 when one is not."""
    status = 0
    if _pwl_keep(x, slope, icpt, lo, hi, xs, seg_slope, seg_icpt, seg_lo, seg_hi, val,
                 new_slope):
        status = 1 if _plus_zero(new_slope, diag) else 2
    for i in range(x.shape[0]):
        x_copy[i] = x[i]
    lo_x, hi_x = _newton_residual(f0, val, offsets, data, x, out, abs_x)
    return status, lo_x, hi_x
