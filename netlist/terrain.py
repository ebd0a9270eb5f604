"""Weighted terrain: a cost map sets each cell's capacitance so that the wave's local travel
time grows with the cost (docs/terrain.md).

A cost map is an image or ``.npy`` array of the map's shape with values in [0, 1] (0 = free,
1 = costliest); obstacles still come from the map. Cell p of cost c_p gets the capacitance
``f_p C_I``, ``f_p = 1 + alpha c_p`` (``COST_ALPHA`` = 1: cost 1 doubles the time); its bias,
its law and every gate stay as they are. Where the cost is uniform every cell's equation is
the nominal one with time stretched by f, so every front there (axial, diagonal, curved,
with 4 or 8 neighbours, resistor or MOS gates) takes f times as long, at any bias the wave
travels at. A coupling law cannot do that: a plane front along an axis is the 1-D chain of
coupling G, along a diagonal the chain of 2 G (each cell pulled by two neighbours), and no
single G(c) gives both chains the same factor (docs/terrain.md).

The cost of a path is the sum over its steps of ``1 + alpha (c_p + c_q) / 2`` times the step's
length (1, or sqrt 2 for a diagonal step): its travel time in units of t_p(G0).
``optimum_cost`` is Dijkstra's minimum of the same sum over free cells (4 neighbours, or 8
without corner cutting).

The t_p(G) relation of the 1-D chain (``cnnpath speed --tp-table``, shipped as
devices/tp_coupling.json) is kept here for that comparison (benchmarks/terrain.py).
"""

import functools
import json
from dataclasses import dataclass

import numpy as np

from cnnpath.devices.cell import DEFAULT_PARAMS

from .couplings import diagonal_edges, free_edges
from .errors import MapError
from .maps import pixel_values, read_values

COST_ALPHA = 1.0  # f = 1 + alpha * cost: cost 1 doubles the travel time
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
    """The travel-time factor 1 + alpha * (c_p + c_q) / 2 of a unit step between cells of
    costs ``cost_p`` and ``cost_q``: what path costs sum (times the step's length)."""
    return 1.0 + alpha * (0.5 * (cost_p + cost_q))


def cell_factors(cost, alpha=COST_ALPHA):
    """Each cell's capacitance factor 1 + alpha * c (H, W): its time stretch."""
    return 1.0 + alpha * np.asarray(cost, dtype=np.float64)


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
    """A cost map resolved for one chip: ``alpha`` and each cell's capacitance factor
    ``factor`` (H, W), 1 + alpha * cost."""

    cost: CostMap
    alpha: float
    factor: np.ndarray

    @property
    def max_factor(self):
        """The largest time stretch of any cell."""
        return float(self.factor.max(initial=1.0))


def resolve_terrain(cost, shape, alpha=COST_ALPHA):
    """The Terrain of ``cost`` for a map of ``shape``; MapError for a bad cost map or a
    negative ``alpha``. Nothing is refused for the bias: the stretch holds wherever a wave
    travels at all."""
    cost = as_cost(cost, shape)
    if not alpha >= 0:
        raise MapError(f"cost alpha must not be negative, got {alpha:g}")
    factor = cell_factors(cost.values, alpha)
    factor.flags.writeable = False
    return Terrain(cost, float(alpha), factor)


def max_factor(terrain):
    """The largest time stretch of any cell (1 without terrain)."""
    return 1.0 if terrain is None else terrain.max_factor


# ----------------------------------------------------------------------------- path costs

def step_costs(cost, path, alpha=COST_ALPHA):
    """Each step's cost along ``path`` (cells (r, c), 4- or 8-adjacent): its travel-time
    factor times its length (1 along an axis, sqrt 2 along a diagonal)."""
    c = np.asarray(cost, dtype=np.float64)
    p = np.asarray(path, dtype=np.int64).reshape(-1, 2)
    if len(p) < 2:
        return np.zeros(0)
    length = np.hypot(*np.diff(p, axis=0).T)
    return length * travel_factor(c[p[:-1, 0], p[:-1, 1]], c[p[1:, 0], p[1:, 1]], alpha)


def path_cost(cost, path, alpha=COST_ALPHA):
    """The cost of ``path``: the sum of its steps' costs (``step_costs``)."""
    return float(step_costs(cost, path, alpha).sum())


def optimum_cost(free, cost, start, target, alpha=COST_ALPHA, neighbours=4):
    """Dijkstra's least path cost from ``start`` to ``target`` over free cells (the costs
    ``path_cost`` sums), with 4 neighbours or with 8 (no corner cutting,
    ``couplings.diagonal_edges``); None when no free path joins them."""
    from scipy.sparse import coo_matrix  # a terrain's report only: solve imports this module
    from scipy.sparse.csgraph import dijkstra

    free = np.asarray(free, dtype=bool)
    h, w = free.shape
    flat = np.asarray(cost, dtype=np.float64).ravel()
    i, j = free_edges(free)
    weights = travel_factor(flat[i], flat[j], alpha)
    if neighbours == 8:
        di, dj = diagonal_edges(free)
        i, j = np.concatenate((i, di)), np.concatenate((j, dj))
        weights = np.concatenate((weights, np.sqrt(2.0) * travel_factor(flat[di], flat[dj],
                                                                       alpha)))
    graph = coo_matrix((weights, (i, j)), shape=(h * w, h * w)).tocsr()
    d = dijkstra(graph, directed=False, indices=start[0] * w + start[1])
    v = float(d[target[0] * w + target[1]])
    return v if np.isfinite(v) else None


def cost_report(cost, free, path, start, target, reached, alpha=COST_ALPHA, neighbours=4):
    """``{"cost", "cost_optimum"}`` for a solve's JSON (``cost`` None unless reached; the
    optimum over ``neighbours``); ``{}`` when ``cost`` (a CostMap or array) is None."""
    if cost is None:
        return {}
    c = as_cost(cost, np.shape(free)).values
    return {"cost": path_cost(c, path, alpha) if reached else None,
            "cost_optimum": optimum_cost(free, c, start, target, alpha, neighbours)}
