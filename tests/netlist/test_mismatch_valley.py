"""The bistability check of a mismatched chip on its valley side: a cell whose J scale is so
large that the bias over it falls below J's valley current has one stable state only (V_H is
gone), and is named, as one above the peak is (tests/netlist/test_mismatch.py)."""

import numpy as np
import pytest

from cnnpath.devices.cell import load_params
from cnnpath.netlist.compile_map import compile_map
from cnnpath.netlist.errors import CnnpathError
from cnnpath.netlist.maps import from_free
from cnnpath.netlist.mismatch import Mismatch


def test_a_scale_below_the_valley_is_named():
    p = load_params()
    jv, jp = p.valley[1], p.peak[1]
    scale = np.ones((2, 3))
    scale[1, 2] = 1.5 * p.ib / jv  # bias over scale: 2/3 of the valley current
    with pytest.raises(CnnpathError, match=r"cell 1,2 is not bistable.*outside"):
        p.stable_states_of(p.ib, scale=scale)
    scale[1, 2] = 0.99 * p.ib / jv  # just above the valley: bistable
    vl, vh = p.stable_states_of(p.ib, scale=scale)
    assert np.all(vl < p.peak[0]) and np.all(vh > p.valley[0])
    assert jv < p.ib < jp


def test_a_mismatch_draw_below_the_valley_is_refused_as_bistable_and_compiled():
    """sigma_j = 30 with seed 10 on a 9 x 9 map: 15 cells below the valley, none above the
    peak (checked here), so only the valley side of the check can refuse it; the chip
    compiles (such a cell has no high state: its only state, V_L, serves as both)."""
    p = load_params()
    m = Mismatch(sigma_j=30.0, seed=10)
    scale = m.draw((9, 9)).j_scale
    y = p.ib / scale
    assert (y <= p.valley[1]).sum() > 0 and not (y >= p.peak[1]).any()
    with pytest.raises(CnnpathError, match=r"cell \d+,\d+ is not bistable"):
        p.stable_states_of(p.ib, scale)
    vl, vh = p.rest_states_of(p.ib, scale)
    assert np.isnan(vh[y <= p.valley[1]]).all() and np.isfinite(vl).all()
    compile_map(from_free(np.ones((9, 9), bool), "free"), (0, 0), mismatch=m)
