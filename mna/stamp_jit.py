"""The numba kernels of the MOS Jacobian's stamping (imported only when the compiled MOS load is
in use, ``nl_stamps.compiled``): ``np.bincount``'s scatter of a group's Jacobian entries and the
dominant solver's off-diagonal take, each in the NumPy code's order. ``cache=True``, no
fastmath."""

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
def take_offdiag(data, off_slots, off_rows, offsum, s0, p0, v0, s1, p1, v1):
    """``DominantJacobian._take_offdiag`` for two blocks stored by diagonals: ``offsum`` (zeros)
    += |data[off_slots]| by rows in order (``np.bincount``'s sums), and each block's values
    ``v[p] = data[s]``."""
    for j in range(off_slots.shape[0]):
        offsum[off_rows[j]] += abs(data[off_slots[j]])
    for j in range(s0.shape[0]):
        v0[p0[j]] = data[s0[j]]
    for j in range(s1.shape[0]):
        v1[p1[j]] = data[s1[j]]
