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
