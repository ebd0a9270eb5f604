"""The numba kernels of the MOS Jacobian's stamping (imported only when the compiled MOS load is
in use, ``nl_stamps.compiled``): ``np.bincount``'s scatter of a group's Jacobian entries and
the dominant solver's setup (off-diagonal take, ratios, blocks), each in the NumPy code's
order. ``cache=True``, no fastmath."""

from numba import njit


@njit(cache=True)
def scatter(out, slots, der, take, npos):
    """out[slots[j]] += der[take[j]] * sign_j for j in order, sign_j = 1 for j < ``npos`` and
    -1 after: ``np.bincount(slots, der[take] * sign)`` into ``out`` (zeros), the same sums bit
    for bit (x * 1.0 is x)."""
    for j in range(npos):
        out[slots[j]] += der[take[j]]
    for j in range(npos, slots.shape[0]):
        out[slots[j]] += der[take[j]] * -1.0


@njit(cache=True)
def take_offdiag(data, nl, off_slots, off_rows, offsum, s0, p0, v0, s1, p1, v1):
    """``DominantJacobian._take_offdiag`` for two blocks stored by diagonals: ``offsum`` (zeros)
    += |J[off_slots]| by rows in order (``np.bincount``'s sums), and each block's values
    ``v[p] = J[s]``, J being ``data``, or ``data + nl`` when ``nl`` is not empty (each entry
    summed where it is read: the same numbers as the sum's array)."""
    two = nl.shape[0] > 0
    for j in range(off_slots.shape[0]):
        k = off_slots[j]
        offsum[off_rows[j]] += abs(data[k] + nl[k] if two else data[k])
    for j in range(s0.shape[0]):
        k = s0[j]
        v0[p0[j]] = data[k] + nl[k] if two else data[k]
    for j in range(s1.shape[0]):
        k = s1[j]
        v1[p1[j]] = data[k] + nl[k] if two else data[k]


@njit(cache=True)
def take_offdiag_once(data, nl, off_slots, off_rows, offsum, dest, v0, v1):
    """``take_offdiag`` where the two blocks' entries are the off-diagonal slots, each once:
    ``dest[j]`` is slot j's position in ``v0``, or ``len(v0)`` + its position in ``v1``.
    Each entry is read and summed once for its row sum and its block value, the same
    numbers."""
    two = nl.shape[0] > 0
    n0 = v0.shape[0]
    for j in range(off_slots.shape[0]):
        k = off_slots[j]
        v = data[k] + nl[k] if two else data[k]
        offsum[off_rows[j]] += abs(v)
        q = dest[j]
        if q < n0:
            v0[q] = v
        else:
            v1[q - n0] = v


@njit(cache=True)
def diagonal_ratios(d, perm, offsum_perm, n_red, ratio, inv_d):
    """``DominantJacobian.setup``'s full path over the rows in solve order: False when a row
    is not strictly dominant, else True with the largest ratio of the red and of the black
    rows (``max(initial=0.0)``), the ratios r_i / |d_i| and 1 / d_i written into ``ratio``,
    ``inv_d``."""
    m = perm.shape[0]
    for i in range(m):
        if not abs(d[perm[i]]) > offsum_perm[i]:
            return False, 0.0, 0.0
    rho_r = 0.0
    rho_b = 0.0
    for i in range(m):
        dp = d[perm[i]]
        r = offsum_perm[i] / abs(dp)
        ratio[i] = r
        if i < n_red:
            rho_r = max(rho_r, r)
        else:
            rho_b = max(rho_b, r)
        inv_d[i] = 1.0 / dp
    return True, rho_r, rho_b


@njit(cache=True)
def fill_diagonals(values, data, offsets, n_rows, n_cols, inv_d):
    """``_DiagonalBlock.fill`` with -1/d = -``inv_d``: data[k, c] = values[k, c] * -inv_d[c - o]
    on the columns each diagonal o reads."""
    for k in range(offsets.shape[0]):
        o = offsets[k]
        for c in range(max(0, o), min(n_rows + o, n_cols)):
            data[k, c] = values[k, c] * -inv_d[c - o]


@njit(cache=True)
def setup_offdiag(data, nl, off_slots, off_rows, offsum, offsum_perm, s0, p0, v0, s1, p1, v1,
                  d, perm, n_red, ratio, inv_d, rho_max, off0, rows0, cols0, data0, off1,
                  rows1, cols1, data1, dest):
    """``DominantJacobian.setup``'s full path for a Jacobian with nonlinear off-diagonal
    entries in one call: ``take_offdiag`` (``take_offdiag_once`` with ``dest`` as long as
    the slots; empty: not known), ``offsum_perm = offsum[perm]``,
    ``diagonal_ratios`` and, when every row is dominant and the red and the black rows'
    largest ratios are at most ``rho_max``, ``fill_diagonals`` of both blocks. Returns
    ``diagonal_ratios``' (ok, rho_r, rho_b)."""
    if dest.shape[0] == off_slots.shape[0]:
        take_offdiag_once(data, nl, off_slots, off_rows, offsum, dest, v0, v1)
    else:
        take_offdiag(data, nl, off_slots, off_rows, offsum, s0, p0, v0, s1, p1, v1)
    for i in range(perm.shape[0]):
        offsum_perm[i] = offsum[perm[i]]
    ok, rho_r, rho_b = diagonal_ratios(d, perm, offsum_perm, n_red, ratio, inv_d)
    if ok and max(rho_r, rho_b) <= rho_max:
        fill_diagonals(v0.reshape(data0.shape), data0, off0, rows0, cols0, inv_d[:n_red])
        fill_diagonals(v1.reshape(data1.shape), data1, off1, rows1, cols1, inv_d[n_red:])
    return ok, rho_r, rho_b


@njit(cache=True)
def add_distinct(out, idx, w):
    """out[idx[j]] += 0.0 + w[j] for distinct positions ``idx``: ``out += np.bincount(idx, w,
    minlength=len(out))`` where ``out`` holds no -0.0 (the bincount's sums are 0.0 + w[j]
    there and +0.0 elsewhere, which then changes nothing)."""
    for j in range(idx.shape[0]):
        out[idx[j]] += 0.0 + w[j]
