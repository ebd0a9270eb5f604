"""Bench results in SQLite: table ``instances``, one row per scenario instance, plain values.

Built on the sweep's results database (``sweep_db.ResultsDB``): a ``meta`` table names the
chip options the rows belong to (their digest), a ``runs`` table records each ``bench run``.
``meta`` also keeps the options as JSON (``options``), the software planner's name
(``planner``) and each map's file (``map:NAME``), for the report.
"""

import json

from .sweep_db import ResultsDB, quoted, read_query

INSTANCE_COLUMNS = (
    ("scen", "TEXT"), ("map", "TEXT"), ("index", "INTEGER"), ("bucket", "INTEGER"),
    ("start_row", "INTEGER"), ("start_col", "INTEGER"), ("target_row", "INTEGER"),
    ("target_col", "INTEGER"), ("height", "INTEGER"), ("width", "INTEGER"),
    ("optimal", "REAL"), ("scen_optimal", "REAL"), ("length", "REAL"), ("steps", "INTEGER"),
    ("excess", "REAL"), ("reached", "INTEGER"), ("outcome", "TEXT"), ("chip_time", "REAL"),
    ("planner_time", "REAL"), ("wall_time", "REAL"), ("error", "TEXT"), ("path", "TEXT"),
    ("version", "TEXT"))
NAMES = tuple(n for n, _ in INSTANCE_COLUMNS)
KEYS = ("scen", "index")


class BenchDB(ResultsDB):
    """An open bench results file for one set of chip options (created when missing)."""

    TABLE = "instances"
    SCHEMA = INSTANCE_COLUMNS
    KEYS = KEYS
    FOREIGN = ("this results file holds instances run with other chip options "
               "(give a new -o FILE)")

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
