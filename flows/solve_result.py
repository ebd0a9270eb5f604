"""A path solve's result (``SolveResult``) and its iterations: plain data, cheap to import.

``flows.solve`` makes them; ``cnnpath.SolveResult`` is this class.
"""

import math
from dataclasses import dataclass, field

import numpy as np

PHASES = ("programming", "settling", "wave", "detection", "reset")


@dataclass
class Iteration:
    """One pass of Fig. 3: where the robot was, what won, and the chip time spent (s)."""

    rc: tuple
    target: tuple
    winner: tuple | None
    rows_written: int = 0
    programming: float = 0.0
    settling: float = 0.0
    wave: float = 0.0
    detection: float = 0.0
    reset: float = 0.0

    def to_json(self):
        d = {"rc": list(self.rc), "target": list(self.target),
             "winner": list(self.winner) if self.winner else None,
             "rows_written": self.rows_written}
        d.update({p: getattr(self, p) for p in PHASES})
        return d


@dataclass
class SolveResult:
    """The outcome of a solve: the path, the iterations and their simulated chip time.

    Every key of ``to_json()`` is also an attribute of the same meaning (``iterations`` the
    count; ``cost``, ``cost_optimum``, ``closed_gates`` and ``loop`` None when the JSON has
    none);
    ``per_iteration`` holds the ``Iteration`` records."""

    reached: bool
    path: list
    per_iteration: list
    mode: str
    reset: str
    tp: float
    bfs_optimum: int | None
    reason: str | None = None
    wall_time: float = 0.0
    source: str = ""
    extra: dict = field(default_factory=dict)
    engine: dict = field(default_factory=dict)  # summed engine statistics (not in the JSON)
    mapdata: object = field(default=None, repr=False)  # the last iteration's map (not in the JSON)
    target: tuple | None = None  # the target of the last iteration (not in the JSON)
    # one-wave mode: the wave's first V_W crossing per cell, (H, W), nan = not crossed before
    # the wave stopped (not in the JSON)
    crossings: np.ndarray | None = field(default=None, repr=False)
    neighbours: int = 4
    optimum_8: float | None = None  # 8 neighbours: the shortest length (``optimum_8``)
    # steps whose winner had crossed V_W before the target's stimulus began (a wave from a
    # cell other than the target: flows/outcomes.py)
    spurious_steps: int = 0

    @property
    def outcome(self):
        """What the chip did, one word of ``flows.outcomes.OUTCOMES`` (the JSON's
        ``outcome``): the path's length against the optimum (BFS steps, with 8 neighbours
        ``optimum_8``), a spurious wave, no path or the iteration limit."""
        from .outcomes import outcome

        optimal = self.optimum_8 if self.neighbours == 8 else self.bfs_optimum
        return outcome(self.reached, self.reason, self.length, optimal,
                       spurious=self.spurious_steps > 0)

    @property
    def iterations(self):
        """Iterations run (the JSON's ``iterations``; ``per_iteration`` has them)."""
        return len(self.per_iteration)

    @property
    def cost(self):
        """The path's cost with a cost map (None without one, or when not reached)."""
        return self.extra.get("cost")

    @property
    def cost_optimum(self):
        """Dijkstra's optimum cost with a cost map (None without one)."""
        return self.extra.get("cost_optimum")

    @property
    def closed_gates(self):
        """The gates grey levels raised on a BFS path the chip did not take (None when the
        solve reached the target or BFS finds no path either)."""
        return self.extra.get("closed_gates")

    @property
    def loop(self):
        """Where the walk came back to a cell in the same controller state (``reason``
        "loop"): ``cell``, and the path indices ``first`` and ``again`` of the two visits
        (None otherwise)."""
        return self.extra.get("loop")

    @property
    def steps(self):
        """Path length: cells moved (len(path) - 1)."""
        return len(self.path) - 1

    @property
    def length(self):
        """Euclidean path length: axis steps count 1, diagonal steps sqrt(2)."""
        return path_length(self.path)

    @property
    def map(self):
        """The map's source (file name or ``<array>``), the JSON's ``map``."""
        return self.source

    @property
    def hardware_time(self):
        """Simulated chip time per phase summed over the iterations, the total (s), and
        ``per_iteration`` (each iteration's record, as in the JSON)."""
        d = {p: float(sum(getattr(it, p) for it in self.per_iteration)) for p in PHASES}
        d["total"] = float(sum(d.values()))
        d["per_iteration"] = [it.to_json() for it in self.per_iteration]
        return d

    @property
    def estimate_eq5(self):
        """Eq. (5) for this path's steps at ``tp`` (s)."""
        from .estimate import eq5

        return eq5(self.steps, self.tp)

    def to_json(self):
        """The result as the JSON document ``cnnpath solve --json`` writes."""
        hw = self.hardware_time
        doc = {"reached": self.reached, "outcome": self.outcome,
               "spurious_steps": self.spurious_steps, "path": [list(p) for p in self.path],
               "steps": self.steps, "iterations": self.iterations,
               "hardware_time": hw, "estimate_eq5": self.estimate_eq5,
               "bfs_optimum": self.bfs_optimum, "mode": self.mode, "reset": self.reset,
               "tp": self.tp, "reason": self.reason, "wall_time": self.wall_time,
               "map": self.source}
        if self.neighbours == 8:
            doc.update({"neighbours": 8, "length": self.length, "optimum_8": self.optimum_8})
        doc.update(self.extra)
        return doc

    to_dict = to_json


# ----------------------------------------------------------------------------- checks

def path_length(path):
    """Axis steps + sqrt(2) diagonal steps of a path of (r, c) cells."""
    p = np.asarray(path, dtype=np.int64).reshape(-1, 2)
    diag = int((np.abs(np.diff(p, axis=0)).sum(axis=1) == 2).sum())
    return float((len(p) - 1 - diag) + math.sqrt(2) * diag)
