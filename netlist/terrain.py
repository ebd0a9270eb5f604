"""Weighted terrain: a cost map sets each pass gate's conductance so that the wave's local
travel time grows with the cost (docs/terrain.md).

A cost map is an image or ``.npy`` array of the map's shape with values in [0, 1] (0 = free,
1 = costliest); obstacles still come from the map. The gate between 4-neighbours p and q has
the edge cost ``c = (c_p + c_q) / 2`` and the travel-time factor ``f = 1 + alpha c``
(``COST_ALPHA`` = 1: cost 1 doubles the time). Its on-conductance is the G whose 1-D chain
transition time is ``f t_p(G0)``, G0 = 1/R_on, read from the measured t_p(G) relation
(``cnnpath speed --tp-table``, shipped as devices/tp_coupling.json) by log-log
interpolation. The grey-level term of the template image method adds in series:
``R = 1/G + k |I_p - I_q|``; device mismatch scales G as it scales 1/R_on.

No coupling may fall below ``(1 + PIN_MARGIN) G_min``, G_min the pinning coupling of
``speed --sweep-g``: a cost map (or ``alpha``) that needs one is refused with a MapError.

The cost of a path is the sum of ``f`` over its steps (its travel time in units of
t_p(G0)); ``optimum_cost`` is Dijkstra's minimum of the same sum over free cells.
"""

import functools
import json
from dataclasses import dataclass

import numpy as np
from scipy.sparse.csgraph import dijkstra

from cnnpath.devices.cell import DEFAULT_PARAMS

from .couplings import free_edges, free_graph
from .errors import MapError
from .maps import pixel_values, read_values

COST_ALPHA = 1.0  # f = 1 + alpha * cost: cost 1 doubles the travel time
# Couplings stay above (1 + PIN_MARGIN) * G_min. G_min is the straight front's threshold; a
# front from a point source or around a corner is curved and needs more, gate mismatch moves
# every G, and t_p(G) is steep there (3x t_p(G0) at 1.25 G_min at 21 uA, docs/terrain.md).
PIN_MARGIN = 0.25
TABLE = DEFAULT_PARAMS.with_name("tp_coupling.json")  # beside the shipped cell model


@dataclass(frozen=True, eq=False)
class CostMap:
    """A cost map: values (H, W) in [0, 1], read-only, and where they came from."""

    values: np.ndarray
    source: str = "<array>"


def as_cost(cost, shape, source=None):
    """``cost`` (a CostMap or an array) as a checked CostMap of ``shape``; MapError when it is
    not 2-D, has another shape, or has values outside [0, 1]."""
    if isinstance(cost, CostMap):
        cost, source = cost.values, cost.source
    source = source or "<array>"
    a = pixel_values(cost)  # uint8 as g / 255, as an 8-bit image
    if a.shape != tuple(shape):
        got = "x".join(str(n) for n in a.shape) if a.ndim else "a scalar"
        raise MapError(f"cost map is {got}, the map is {shape[0]}x{shape[1]}", file=source)
    if not np.all(np.isfinite(a)) or a.min() < 0.0 or a.max() > 1.0:
        bad = a[~(np.isfinite(a) & (a >= 0.0) & (a <= 1.0))]
        raise MapError(f"cost map values must lie in [0, 1] (0 = free, 1 = costliest); "
                       f"{bad.size} do not, e.g. {bad.flat[0]:g}", file=source)
    a.flags.writeable = False
    return CostMap(a, source)


def load_cost(path, shape):
    """Read a cost map (an image or a ``.npy`` array; 8-bit g as g / 255, other numbers as
    stored: ``maps.pixel_values``) and check it against the map's ``shape``."""
    return as_cost(read_values(path), shape, str(path))


def travel_factor(cost_p, cost_q, alpha=COST_ALPHA):
    """The travel-time factor 1 + alpha * (c_p + c_q) / 2 of the gates (or steps) between
    cells of costs ``cost_p`` and ``cost_q``: the one law the gates are set by and path costs
    sum."""
    return 1.0 + alpha * (0.5 * (cost_p + cost_q))


def time_factors(cost, alpha=COST_ALPHA):
    """(fh, fv): each gate's travel-time factor, shapes (H, W-1) and (H-1, W)."""
    c = np.asarray(cost, dtype=np.float64)
    return (travel_factor(c[:, 1:], c[:, :-1], alpha), travel_factor(c[1:, :], c[:-1, :], alpha))


@dataclass(frozen=True, eq=False)
class Relation:
    """t_p(G) at one bias: couplings ``g`` (S, increasing), ``tp`` (s, decreasing), G_min."""

    ib: float
    g: np.ndarray
    tp: np.ndarray
    g_min: float

    def tp_at(self, g):
        """t_p (s) at coupling ``g`` (log-log interpolation inside the table)."""
        return np.exp(np.interp(np.log(g), np.log(self.g), np.log(self.tp)))

    def g_for(self, tp):
        """The coupling (S) whose t_p is ``tp`` (the inverse of ``tp_at``)."""
        return np.exp(np.interp(np.log(tp), np.log(self.tp[::-1]), np.log(self.g[::-1])))


def _from_doc(doc, ib):
    for t in doc["tables"]:
        if np.isclose(t["ib"], ib, rtol=1e-9, atol=0.0):
            return Relation(float(t["ib"]), np.array(t["g"]), np.array(t["tp"]),
                            float(t["g_min"]))
    return None


class MissingRelation(MapError):
    """No t_p(G) table for this cell model and bias: one must be measured (a flows-level
    job, ``flows.speed.with_tp_tables``) and given to ``keep_tables``."""

    def __init__(self, params, ib):
        super().__init__(f"no t_p(G) table for this cell model at I_B = {ib:g} A "
                         "(measure one: cnnpath speed --tp-table)")
        self.params, self.ib = params, ib


_KEPT = []  # table documents measured in this process (``keep_tables``)


def table_key(params):
    """The cell-model numbers a t_p(G) table depends on (J's breakpoints, C_I, V_W)."""
    return {"j_v": [float(v) for v in params.j_v], "j_i": [float(i) for i in params.j_i],
            "c_i": float(params.c_i), "vw": float(params.vw)}


def keep_tables(doc):
    """Use the tables of ``doc`` (what ``cnnpath speed --tp-table`` writes) for the rest of
    the process."""
    _KEPT.append(doc)
    relation.cache_clear()


@functools.lru_cache(maxsize=16)
def relation(params, ib):
    """The t_p(G) relation of ``params`` at bias ``ib``: the shipped table when it was
    measured for this cell model and bias, else one given to ``keep_tables``; raises
    MissingRelation when there is none (nothing here runs a simulation)."""
    try:
        doc = json.loads(TABLE.read_text())
    except (OSError, ValueError):
        doc = None
    key = table_key(params)
    for d in ([doc] if doc else []) + _KEPT:
        rel = _from_doc(d, ib) if d.get("params") == key else None
        if rel is not None:
            return rel
    raise MissingRelation(params, ib)


@dataclass(frozen=True, eq=False)
class Terrain:
    """A cost map resolved for one chip: the gates' conductance factors G/G0 ``scale``
    ((H, W-1), (H-1, W)), ``alpha`` and the relation used."""

    cost: CostMap
    alpha: float
    scale: tuple
    relation: Relation
    g0: float

    @property
    def g_range(self):
        """(weakest, strongest) coupling set (S)."""
        s = np.concatenate([a.ravel() for a in self.scale])
        return (self.g0 * float(s.min()), self.g0 * float(s.max())) if s.size else (self.g0,) * 2


def resolve_terrain(cost, shape, params, ib, ron, alpha=COST_ALPHA, free=None):
    """The Terrain of ``cost`` for a chip of ``params`` at ``ib`` with nominal gates ``ron``.

    MapError when G0 = 1/ron lies outside the measured relation or a gate would need a
    coupling below (1 + PIN_MARGIN) G_min; with ``free`` (the map's free cells) only gates
    between two free cells count (the others are open)."""
    cost = as_cost(cost, shape)
    if not alpha >= 0:
        raise MapError(f"cost alpha must not be negative, got {alpha:g}")
    rel = relation(params, ib)
    g0 = 1.0 / ron
    if not rel.g[0] <= g0 <= rel.g[-1]:
        raise MapError(f"--cost: the nominal coupling 1/R_on = {g0 * 1e6:.4g} uS is outside "
                       f"the measured t_p(G) relation ({rel.g[0] * 1e6:.4g} .. "
                       f"{rel.g[-1] * 1e6:.4g} uS)")
    tp0 = rel.tp_at(g0)
    factors = time_factors(cost.values, alpha)
    scale = tuple(np.where(f == 1.0, 1.0, rel.g_for(tp0 * f) / g0) for f in factors)
    floor = (1.0 + PIN_MARGIN) * rel.g_min
    if free is not None:
        fr = np.asarray(free, dtype=bool)
        used = (fr[:, 1:] & fr[:, :-1], fr[1:, :] & fr[:-1, :])
        f_max = max(float(f[u].max(initial=1.0)) for f, u in zip(factors, used))
    else:
        f_max = max(float(f.max(initial=1.0)) for f in factors)
    g_need = rel.g_for(tp0 * f_max)
    if f_max > 1.0 and (g_need < floor or tp0 * f_max > rel.tp[0]):
        raise MapError(f"cost map needs travel-time factor {f_max:.3g} (coupling "
                       f"{g_need * 1e6:.3g} uS), below {1 + PIN_MARGIN:g} x the pinning "
                       f"coupling {rel.g_min * 1e6:.3g} uS at I_B = {ib * 1e6:g} uA: the wave "
                       "would fail (lower the costs or raise I_B)", file=cost.source)
    return Terrain(cost, float(alpha), scale, rel, g0)


def max_factor(terrain):
    """The largest travel-time factor of any gate (1 without terrain)."""
    if terrain is None:
        return 1.0
    return max(float(f.max(initial=1.0)) for f in time_factors(terrain.cost.values,
                                                                terrain.alpha))


def combine_scale(a, b):
    """Product of two (sh, sv) conductance-factor pairs, either None (= all 1)."""
    if a is None or b is None:
        return b if a is None else a
    return (a[0] * b[0], a[1] * b[1])


# ----------------------------------------------------------------------------- path costs

def step_factors(cost, path, alpha=COST_ALPHA):
    """Travel-time factor of each step of ``path`` (cells (r, c), 4-adjacent)."""
    c = np.asarray(cost, dtype=np.float64)
    p = np.asarray(path, dtype=np.int64).reshape(-1, 2)
    if len(p) < 2:
        return np.zeros(0)
    return travel_factor(c[p[:-1, 0], p[:-1, 1]], c[p[1:, 0], p[1:, 1]], alpha)


def path_cost(cost, path, alpha=COST_ALPHA):
    """The cost of ``path``: the sum of its steps' travel-time factors."""
    return float(step_factors(cost, path, alpha).sum())


def optimum_cost(free, cost, start, target, alpha=COST_ALPHA):
    """Dijkstra's least path cost from ``start`` to ``target`` over free 4-neighbours (the
    weights ``path_cost`` sums); None when no free path joins them."""
    free = np.asarray(free, dtype=bool)
    w = free.shape[1]
    i, j = free_edges(free)
    flat = np.asarray(cost, dtype=np.float64).ravel()
    weights = travel_factor(flat[i], flat[j], alpha)
    d = dijkstra(free_graph(free, weights), directed=False, indices=start[0] * w + start[1])
    v = float(d[target[0] * w + target[1]])
    return v if np.isfinite(v) else None


def cost_report(cost, free, path, start, target, reached, alpha=COST_ALPHA):
    """``{"cost", "cost_optimum"}`` for a solve's JSON (``cost`` None unless reached);
    ``{}`` when ``cost`` (a CostMap or array) is None."""
    if cost is None:
        return {}
    c = as_cost(cost, np.shape(free)).values
    return {"cost": path_cost(c, path, alpha) if reached else None,
            "cost_optimum": optimum_cost(free, c, start, target, alpha)}
