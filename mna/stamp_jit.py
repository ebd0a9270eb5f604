"""The numba kernel of ``nl_stamps.GroupStamps`` (imported only when the compiled MOS load is in
use): ``np.bincount``'s scatter of a group's Jacobian entries, in its order. ``cache=True``, no
fastmath."""

from numba import njit


@njit(cache=True)
def scatter(out, slots, der, take, sign):
    """out[slots[j]] += der[take[j]] * sign[j] for j in order: ``np.bincount(slots,
    der[take] * sign)`` into ``out`` (zeros), the same sums bit for bit."""
    for j in range(slots.shape[0]):
        out[slots[j]] += der[take[j]] * sign[j]
