"""The nonlinear Jacobian by one CSR product per group sums as the per-group scatter does."""

import numpy as np
import pytest

from cnnpath.mna.system import System
from cnnpath.netlist.reader import read_text

MODELS = (".model nch nmos (level=1 vto=0.45 kp=120u lambda=0.05)\n"
          ".model pch pmos (level=1 vto=-0.45 kp=40u lambda=0.06)\n")
CIRCUITS = {
    # three B groups whose rows share slots (each node gets one source of each group)
    "roessler": "r\n" + "".join(
        f"cx{k} x{k} 0 1\ncy{k} y{k} 0 1\ncz{k} z{k} 0 1\n"
        f"bx{k} 0 x{k} I=-v(y{k})-v(z{k})\nby{k} 0 y{k} I=v(x{k})+0.2*v(y{k})\n"
        f"bz{k} 0 z{k} I=0.2+v(z{k})*(v(x{k})-3)\nbw{k} x{k} y{k} I=v(x{k})*v(z{k})\n"
        f"rc{k} x{k} x{(k + 1) % 4} 37\n" for k in range(4)),
    # MOSFETs (three rows each, shared slots) with a V-type B source beside them
    "mos": "m\nvdd vdd 0 1.8\nvin a 0 PULSE(0 1.8 0 1n 1n 5n 10n)\n"
           "mp1 b a vdd vdd pch w=2u l=0.18u\nmn1 b a 0 0 nch w=1u l=0.18u\n"
           "mp2 c b vdd vdd pch w=2u l=0.18u\nmn2 c b 0 0 nch w=1u l=0.18u\n"
           "bv1 d 0 V=v(c)*v(b)\nrd d 0 1k\ncb b 0 1f\ncc c 0 1f\n" + MODELS,
}


@pytest.mark.parametrize("name", sorted(CIRCUITS))
def test_products_equal_the_scatter_bit_for_bit(name):
    s = System(read_text(CIRCUITS[name] + ".tran 1n 10n\n.end\n"))
    assert len(s.nonlinear_stamps) > 1
    rng = np.random.default_rng(3)
    for _ in range(20):
        ders = []
        for g, _, _, _ in s.nonlinear_stamps:
            d = rng.standard_normal(g.vin.shape) * 10.0 ** rng.integers(-15, 3, g.vin.shape)
            d[rng.random(g.vin.shape) < 0.2] = 0.0
            ders.append(d)
        want = s._scatter(s._nl_weights(ders), s.nnz)
        got = s.jacobian_nl(ders)
        assert got.tobytes() == want.tobytes()
