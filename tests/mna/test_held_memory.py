"""What the engine keeps per unknown for a compiled cell array (docs/scale.md, "Big sizes").

The index arrays it keeps for a run are int32 and the stamps' signs int8, the LU path's
pattern arrays are built only when a Jacobian is factorised: on a 40 x 40 array the system
held 348 B per unknown and the solver 290 before, 197 and 231 after. C kept on its own
slots, the resistors' and capacitors' stamps kept as the slots past their diagonal ones (no
signs nor elements), the linear part held as G off the diagonal: 146 and 145.
"""

import numpy as np

from cnnpath.flows.controller import Chip
from cnnpath.netlist.maps import from_free


def held(obj, seen, depth=0):
    """Bytes of the NumPy arrays ``obj`` holds (attributes, and lists, tuples and dicts two
    levels down), each base array counted once over ``seen``."""
    total = 0
    if isinstance(obj, dict):
        values = obj.values()
    elif isinstance(obj, (list, tuple)):
        values = obj
    else:
        values = vars(obj).values() if hasattr(obj, "__dict__") else ()
    for v in values:
        if isinstance(v, np.ndarray):
            base = v
            while isinstance(base.base, np.ndarray):
                base = base.base
            if id(base) not in seen:
                seen.add(id(base))
                total += base.nbytes
        elif depth < 2 and isinstance(v, (list, tuple, dict)):
            total += held(v, seen, depth + 1)
    return total


def test_a_cell_arrays_system_and_solver_stay_small_per_unknown():
    chip = Chip(from_free(np.ones((40, 40), bool), "held"), [(20, 20)], reset="ideal")
    chip.arm()
    s = chip.sim.system
    seen = set()
    assert held(s, seen) / s.n < 160
    wave = chip.flood((20, 20), [(0, 0)])
    assert np.isfinite(wave.crossings).all()
    solver = chip.sim._solver
    assert solver.mode == "dominant" and solver.factorizations == 0
    assert (held(solver, seen) + held(solver.dominant, seen)) / s.n < 160
    res = s._lin[0]  # the resistors' stamps: their off-diagonal slots only, int32
    assert res.coef is None and res.elem is None and res.head
    assert res.tail.dtype == np.int32 and len(res.tail) == 2 * len(s.res.g)
    assert s.c_diag is not None and len(s.c_vals) == s.n  # C: one value per cell
