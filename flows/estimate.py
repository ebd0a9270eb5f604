"""The paper's solution-time model: eq. (5) for a path of P steps, eq. (6) for an N x M array.

    T_S    = P (P - 1) t_p / 2             (5)
    T_Smax = N M (N M / 2 - 1) t_p / 4     (6)

t_p defaults to the calibrated cell model's transition time at the chosen I_B
(``netlist.compile_map.estimate_tp``: a straight front on a 1D chain).
"""

from cnnpath.devices.cell import CellParams, load_params
from cnnpath.netlist.compile_map import estimate_tp


def eq5(steps, tp):
    """Total solution time (s) of a path with ``steps`` steps, eq. (5)."""
    p = int(steps)
    return p * (p - 1) * float(tp) / 2.0


def eq6(rows, cols, tp):
    """Worst-case solution time (s) of a ``rows`` x ``cols`` array, eq. (6)."""
    nm = int(rows) * int(cols)
    return nm * (nm / 2.0 - 1.0) * float(tp) / 4.0


def default_tp(ib=None, params=None):
    """t_p (s) of the cell model (``params``: CellParams, a file or None) at ``ib``."""
    p = params if isinstance(params, CellParams) else load_params(params)
    return estimate_tp(p, p.ib if ib is None else float(ib))


TP_RANGE = (1e-12, 1e-3)
"""Plausible t_p (s): a cell switching faster than 1 ps or slower than 1 ms is a unit slip
(the model's t_p is a few ns; a value of 16.92 meant as ns reads as 16.92 s)."""


def check_tp(tp, name="tp"):
    """``tp`` as a float; CnnpathError (naming ``name``) when it is not positive or lies
    outside ``TP_RANGE``, with the suffixed value it most likely meant."""
    from cnnpath.netlist.errors import CnnpathError

    tp = float(tp)
    if not tp > 0:
        raise CnnpathError(f"{name} must be positive, got {tp:g}")
    low, high = TP_RANGE
    if not low <= tp <= high:
        hint = f"; did you mean {tp:g}n ({tp:g} ns)?" if tp > high else ""
        raise CnnpathError(f"{name} = {tp:g} s is not a plausible transition time (1 ps .. "
                           f"1 ms; give seconds, SPICE suffixes allowed){hint}")
    return tp


def estimate_doc(steps=None, array=None, tp=None, ib=None, params=None):
    """The ``cnnpath estimate --json`` document: ``{"T_S", "steps", "tp"}`` for ``steps``
    (eq. 5) or ``{"T_S_max", "array", "tp"}`` for ``array`` = (rows, cols) (eq. 6).

    ``tp`` defaults to the cell model's t_p at ``ib``; CnnpathError for a missing or doubled
    choice, negative steps, an array that is not two positive integers, a t_p that is not
    positive or not plausible (``check_tp``).
    """
    from numbers import Integral

    from cnnpath.netlist.errors import CnnpathError

    def whole(x, least):
        return isinstance(x, Integral) and not isinstance(x, bool) and x >= least

    if (steps is None) == (array is None):
        raise CnnpathError("give exactly one of steps (eq. 5) and array (eq. 6)")
    if steps is not None and not whole(steps, 0):
        raise CnnpathError(f"steps must be a non-negative integer, got {steps!r}")
    if array is not None:
        try:
            n, m = array
            ok = whole(n, 1) and whole(m, 1)
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise CnnpathError(f"array must be (rows, cols), two positive integers, got {array!r}")
    tp = default_tp(ib, params) if tp is None else check_tp(tp)
    if steps is not None:
        return {"T_S": eq5(steps, tp), "steps": int(steps), "tp": float(tp)}
    return {"T_S_max": eq6(n, m, tp), "array": [int(n), int(m)], "tp": float(tp)}
