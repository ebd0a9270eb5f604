"""Cost maps with MOS pass gates: each gate sized for the slow-down the terrain law asks.

The terrain law (netlist/terrain.py) sets a resistor gate's coupling G so that the 1-D chain
of resistor couplings G has the travel time the cost asks. A MOS gate sized for that G at
V_L slows the front more than the resistor does (it couples less than G above V_L, and the
slower front is the more sensitive to it: docs/compose.md). So a MOS gate of a cost map is
sized for the coupling G' whose chain of MOS gates is slowed as much: the resistor gate's
factor f = t_p(G) / t_p(G0) on the resistor relation, then t_p,MOS(G') = f t_p,MOS(G0) on the
MOS chain's relation (G0 = 1/R_on). The MOS relation of the default gate is shipped as
devices/tp_coupling_mos.json; others are measured at flows level
(``flows.speed.with_tp_tables``) and given to ``keep_tables``: nothing here simulates.
"""

import functools
import json
from dataclasses import replace

import numpy as np

from . import terrain
from .errors import MapError
from .mos_gates import W_GATE, design, model_card

TABLE = terrain.TABLE.with_name("tp_coupling_mos.json")
_KEPT = []  # MOS table documents measured in this process


def gate_key(d):
    """What a MOS t_p(G) table depends on besides the cell model: the gate (a GateDesign)."""
    return {"model": model_card(d.model), "vgate": float(d.vgate), "w": W_GATE,
            "v_size": float(d.v_size)}


class MissingMosRelation(terrain.MissingRelation):
    """No MOS t_p(G) table for this cell model, bias and gate: one must be measured."""

    def __init__(self, params, ib, gate):
        MapError.__init__(self, f"no MOS t_p(G) table for these gates at I_B = {ib:g} A")
        self.params, self.ib, self.design = params, ib, gate


def keep_tables(doc):
    """Use the MOS tables of ``doc`` (``flows.speed.mos_tp_table``) for the rest of the process."""
    _KEPT.append(doc)
    relation.cache_clear()


@functools.lru_cache(maxsize=16)
def relation(params, ib, gate):
    """The MOS chain's t_p(G) (a ``terrain.Relation``, G_min unknown: nan) for ``params`` at
    ``ib`` with gates ``gate``; raises MissingMosRelation when no table holds it."""
    try:
        doc = json.loads(TABLE.read_text())
    except (OSError, ValueError):
        doc = None
    key = (terrain.table_key(params), gate_key(gate))
    for d in ([doc] if doc else []) + _KEPT:
        if (d.get("params"), d.get("gates")) != key:
            continue
        for t in d["tables"]:
            if np.isclose(t["ib"], ib, rtol=1e-9, atol=0.0):
                return terrain.Relation(float(t["ib"]), np.array(t["g"]), np.array(t["tp"]),
                                        float("nan"))
    raise MissingMosRelation(params, ib, gate)


def mos_scale(scale, res, mos, g0):
    """MOS gates' conductance factors G'/G0 for resistor gates' factors ``scale`` (arrays):
    the same chain slow-down on the MOS relation ``mos`` as on the resistor one ``res``
    (1 stays 1 exactly). MapError when a factor lies beyond the measured MOS relation."""
    if not mos.g[0] <= g0 <= mos.g[-1]:
        raise MapError(f"--cost with MOS gates: 1/R_on = {g0 * 1e6:.4g} uS is outside the "
                       f"measured MOS t_p(G) relation ({mos.g[0] * 1e6:.4g} .. "
                       f"{mos.g[-1] * 1e6:.4g} uS)")
    out = []
    for s in scale:
        f = res.tp_at(g0 * s) / res.tp_at(g0)
        tp = mos.tp_at(g0) * f
        if tp.size and tp.max() > mos.tp[0] * (1 + 1e-9):
            raise MapError(f"--cost with MOS gates: travel-time factor {float(f.max()):.3g} is "
                           f"beyond the measured MOS t_p(G) relation (at most "
                           f"{mos.tp[0] / mos.tp_at(g0):.3g}): lower the costs or raise I_B")
        out.append(np.where(s == 1.0, 1.0, mos.g_for(tp) / g0))
    return tuple(out)


def sized_terrain(spec):
    """``spec.terrain`` with each gate's factor for MOS gates (``mos_scale``)."""
    t = spec.terrain
    mos = relation(spec.params, spec.ib, design(spec))
    return replace(t, scale=mos_scale(t.scale, t.relation, mos, t.g0))
