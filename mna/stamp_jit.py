"""The numba kernel of ``nl_stamps.GroupStamps`` (imported only when the compiled MOS load is in
use): ``np.bincount``'s scatter of a group's Jacobian entries, in its order. ``cache=True``, no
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
