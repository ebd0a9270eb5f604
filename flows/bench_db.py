"""Bench results in SQLite: table ``instances``, one row per scenario instance, plain values.

Built on the sweep's results database (``sweep_db.ResultsDB``): a ``meta`` table names the
chip options the rows belong to (their digest), a ``runs`` table records each ``bench run``.
``meta`` also keeps the options as JSON (``options``), the software planner's name
(``planner``) and each map's file (``map:NAME``), for the report.
"""

import json

from .sweep_db import RUN_UNITS, ResultsDB, quoted, read_query

INSTANCE_COLUMNS = (
    ("scen", "TEXT"), ("map", "TEXT"), ("index", "INTEGER"), ("bucket", "INTEGER"),
    ("start_row", "INTEGER"), ("start_col", "INTEGER"), ("target_row", "INTEGER"),
    ("target_col", "INTEGER"), ("height", "INTEGER"), ("width", "INTEGER"),
    ("optimal", "REAL"), ("scen_optimal", "REAL"), ("length", "REAL"), ("steps", "INTEGER"),
    ("excess", "REAL"), ("reached", "INTEGER"), ("outcome", "TEXT"), ("chip_time", "REAL"),
    ("planner_time", "REAL"), ("wall_time", "REAL"), ("error", "TEXT"), ("path", "TEXT"),
    ("version", "TEXT"))
INSTANCE_UNITS = tuple(("instances",) + u for u in (  # (column, unit, meaning)
    ("scen", "", "scenario file, as given"), ("map", "", "map file, as the scenario names it"),
    ("index", "", "the instance's zero-based position in the scenario file"),
    ("bucket", "", "the scenario's bucket"),
    ("start_row", "cell", "start row (zero-based; the scenario's start y)"),
    ("start_col", "cell", "start column (zero-based; the scenario's start x)"),
    ("target_row", "cell", "goal row (zero-based; the scenario's goal y)"),
    ("target_col", "cell", "goal column (zero-based; the scenario's goal x)"),
    ("height", "cells", "map height"), ("width", "cells", "map width"),
    ("optimal", "cells", "optimal length: the scenario's (8 neighbours) or BFS's (4)"),
    ("scen_optimal", "cells", "the scenario's optimal length (octile)"),
    ("length", "cells", "the chip's path length (diagonal steps sqrt 2)"),
    ("steps", "steps", "cells the chip's path moved"),
    ("excess", "1", "length / optimal - 1 (0.01 = 1 %)"),
    ("reached", "0/1", "1 when the chip reached the goal"),
    ("outcome", "", "what the chip did, one word (docs/bench.md)"),
    ("chip_time", "s", "simulated chip time of the solve"),
    ("planner_time", "s", "software planner's wall time on this machine"),
    ("wall_time", "s", "wall time of the instance"),
    ("error", "", "why the instance failed"),
    ("path", "", "the chip's path as JSON [[row, col], ...]"),
    ("version", "", "cnnpath version that ran the instance")))
NAMES = tuple(n for n, _ in INSTANCE_COLUMNS)
KEYS = ("scen", "index")


class BenchDB(ResultsDB):
    """An open bench results file for one set of chip options (created when missing)."""

    TABLE = "instances"
    SCHEMA = INSTANCE_COLUMNS
    KEYS = KEYS
    FOREIGN = ("this results file holds instances run with other chip options "
               "(give a new -o FILE)")
    UNITS = INSTANCE_UNITS + RUN_UNITS

    def set_meta(self, items):
        """Store ``{key: text}`` in the meta table (replacing earlier values)."""
        with self.conn:
            self.conn.executemany("INSERT OR REPLACE INTO meta VALUES (?, ?)", items.items())

    def forget_too_large(self):
        """Delete the rows of instances not run for their map's size."""
        with self.conn:
            self.conn.execute("DELETE FROM instances WHERE outcome = 'too-large'")


def read_instances(path):
    """Every instance row of a bench results file as dicts, by scenario and index."""
    return read_query(path, f"SELECT {quoted(NAMES)} FROM instances ORDER BY scen, \"index\"",
                      NAMES, "bench")


def read_meta(path):
    """The meta table of a bench results file as a dict (``options`` decoded from JSON)."""
    meta = {r["key"]: r["value"] for r in read_query(path, "SELECT key, value FROM meta",
                                                      ("key", "value"), "bench")}
    if "options" in meta:
        meta["options"] = json.loads(meta["options"])
    return meta
