"""The numba kernels of ``mna.jit`` (imported only through ``mna.jit.kernels()``, which
says what each does and when they are used). Compiled with ``cache=True``, no fastmath."""

from numba import njit


@njit(cache=True)
def dia_rows(c, offsets, data, x, out):
    """out = c + A x, A (len(c), len(x)) stored by diagonals (``kernels.DiagonalLayout``):
    diagonal after diagonal, as SciPy's ``dia_matvec`` adds them (the same sums)."""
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
def rb_sweeps(n, c_r, c_b, off_r, data_r, off_b, data_b, src, dst, red):
    """``n`` red-black sweeps, the first from ``src`` into ``dst``, each next one from the
    last result into the other array (so after an odd ``n`` the latest is in ``dst``, after
    an even one in ``src``); returns max |latest - previous| (NaN when one is NaN)."""
    a, b = src, dst
    for _ in range(n):
        dia_rows(c_r, off_r, data_r, a, red)
        dia_rows(c_b, off_b, data_b, red, b)
        a, b = b, a
    return max_change(a, b)


@njit(cache=True)
def max_change(a, b):
    """max |a - b| (0 when empty; NaN when one is NaN)."""
    d = 0.0
    for i in range(a.shape[0]):
        v = abs(a[i] - b[i])
        if v > d or v != v:
            d = v
    return d


@njit(cache=True)
def gathered_rows(c, cols, vals, x, out):
    """out[:len(c)] = c + A[rows] x for rows gathered by diagonals (``front.GatheredRows``:
    ``vals[k, i]`` multiplies ``x[cols[k, i]]``), diagonal after diagonal, the same sums as
    its ``apply``."""
    m = c.shape[0]
    if cols.shape[0] == 0:
        out[:m] = c
        return
    ck, vk = cols[0], vals[0]
    for i in range(m):
        out[i] = c[i] + vk[i] * x[ck[i]]
    for k in range(1, cols.shape[0]):
        ck, vk = cols[k], vals[k]
        for i in range(m):
            out[i] += vk[i] * x[ck[i]]


@njit(cache=True)
def front_sweeps(n, c_r, c_b, cols_r, vals_r, cols_b, vals_b, src, dst, red):
    """``rb_sweeps`` over gathered rows (``gathered_rows``): the iterates ``src``, ``dst`` and
    ``red`` hold the active rows' values and then a zero, which stays."""
    a, b = src, dst
    for _ in range(n):
        gathered_rows(c_r, cols_r, vals_r, a, red)
        gathered_rows(c_b, cols_b, vals_b, red, b)
        a, b = b, a
    return max_change(a, b)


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
