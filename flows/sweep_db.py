"""Sweep results in SQLite: table ``cases``, one row per case, plain values only.

The database never holds pickles: opening one from elsewhere runs no code. A ``meta`` table
names the spec (its digest) the rows belong to, so a second spec cannot mix into them, and
keeps the spec's text and the cnnpath version that created the file; a ``units`` table gives
each column's unit and meaning, so the file explains itself without the spec. Rows
are inserted one transaction per batch; the case's key columns are the primary key, so a
resumed sweep never duplicates a case. A ``runs`` table keeps one row per ``sweep run`` that
ran cases: when it started, its wall time, workers, cases run, the time spent inside them and
whether it was interrupted.

Files written before a column existed stay readable: a column a file lacks reads as NULL
(None), and resuming such a file adds the column (``outcome`` came after the first studies).
"""

import sqlite3
from pathlib import Path

from .sweep_spec import GRID_KEYS, KEY_COLUMNS, SpecError

PARAM_COLUMNS = (("map", "TEXT"), ("start_row", "INTEGER"), ("start_col", "INTEGER"),
                 ("target_row", "INTEGER"), ("target_col", "INTEGER"),
                 *((k, "REAL") for k in GRID_KEYS), ("sample", "INTEGER"), ("seed", "INTEGER"))
RESULT_COLUMNS = (("mode", "TEXT"), ("reached", "INTEGER"), ("steps", "INTEGER"),
                  ("bfs_optimum", "INTEGER"), ("excess", "INTEGER"), ("chip_time", "REAL"),
                  ("wall_time", "REAL"), ("error", "TEXT"), ("version", "TEXT"),
                  ("outcome", "TEXT"), ("import_time", "REAL"), ("compile_time", "REAL"),
                  ("build_time", "REAL"), ("jit_time", "REAL"))
COLUMNS = tuple(name for name, _ in PARAM_COLUMNS + RESULT_COLUMNS)
RUN_COLUMNS = (("started", "TEXT"), ("wall_time", "REAL"), ("workers", "INTEGER"),
               ("cases", "INTEGER"), ("busy_time", "REAL"), ("interrupted", "INTEGER"),
               ("version", "TEXT"), ("startup_time", "REAL"))


CASE_UNITS = (  # (table, column, unit, meaning)
    ("cases", "map", "", "map file, as the spec names it"),
    ("cases", "start_row", "cell", "start row (zero-based)"),
    ("cases", "start_col", "cell", "start column (zero-based)"),
    ("cases", "target_row", "cell", "target row (zero-based)"),
    ("cases", "target_col", "cell", "target column (zero-based)"),
    ("cases", "ib", "A", "bias current I_B"),
    ("cases", "sigma_j", "1", "relative spread of the cells' J scale (0.02 = 2 %)"),
    ("cases", "sigma_v", "V", "spread of the cells' kink voltages"),
    ("cases", "sigma_g", "1", "relative spread of the gates' on-conductance"),
    ("cases", "sigma_ib", "1", "relative spread of the cells' bias"),
    ("cases", "scan_period", "s", "winner scan period"),
    ("cases", "sample", "", "Monte-Carlo chip index at this grid point"),
    ("cases", "seed", "", "seed of the chip's mismatch draws"),
    ("cases", "mode", "", "solve mode (one-wave or hardware)"),
    ("cases", "reached", "0/1", "1 when the path reached the target"),
    ("cases", "steps", "steps", "path length"),
    ("cases", "bfs_optimum", "steps", "shortest 4-neighbour path (BFS)"),
    ("cases", "excess", "steps", "steps - bfs_optimum, when reached"),
    ("cases", "chip_time", "s", "simulated chip time of the solve"),
    ("cases", "wall_time", "s", "wall time of the case"),
    ("cases", "error", "", "why the case failed or did not reach the target"),
    ("cases", "version", "", "cnnpath version that ran the case"),
    ("cases", "outcome", "", "what the chip did, one word (docs/controller.md; NULL: "
                             "recorded before outcomes were)"),
    ("cases", "import_time", "s", "wall time the case spent importing the solve (a worker's "
                                  "first case)"),
    ("cases", "compile_time", "s", "wall time compiling the chip (map to circuit)"),
    ("cases", "build_time", "s", "wall time building the chip's system of equations"),
    ("cases", "jit_time", "s", "wall time loading the compiled kernels (numba)"),
)
RUN_UNITS = (
    ("runs", "started", "UTC", "when the sweep run started (ISO 8601)"),
    ("runs", "wall_time", "s", "wall time of the sweep run"),
    ("runs", "workers", "", "Dask workers"),
    ("runs", "cases", "", "cases run"),
    ("runs", "busy_time", "s", "time spent inside the cases"),
    ("runs", "interrupted", "0/1", "1 when the run was interrupted"),
    ("runs", "version", "", "cnnpath version of the run"),
    ("runs", "startup_time", "s", "wall time until the scheduler and workers were up"),
)


class ResultsDB:
    """An open results database for one spec (created when missing).

    ``TABLE``, ``SCHEMA`` ((name, SQL type) pairs) and ``KEYS`` (the primary key) name the
    rows' table; a subclass sets its own (flows/bench_db.py), and ``UNITS`` its columns'
    units. ``spec_text`` and ``version`` are kept in ``meta`` when the file is created."""

    TABLE = "cases"
    SCHEMA = PARAM_COLUMNS + RESULT_COLUMNS
    KEYS = KEY_COLUMNS
    FOREIGN = "this results file holds the cases of another spec (give a new -o FILE)"
    UNITS = CASE_UNITS + RUN_UNITS

    def __init__(self, path, spec_digest, spec_text=None, version=None):
        self.path = Path(path)
        self.conn = sqlite3.connect(self.path)
        cols = ", ".join(f'"{n}" {t}' for n, t in self.SCHEMA)
        with self.conn:
            self.conn.execute("CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT)")
            self.conn.execute(f"CREATE TABLE IF NOT EXISTS {self.TABLE} ({cols}, "
                              f"PRIMARY KEY ({quoted(self.KEYS)}))")
            self.conn.execute("CREATE TABLE IF NOT EXISTS runs "
                              f"({', '.join(f'{n} {t}' for n, t in RUN_COLUMNS)})")
            self.conn.execute("CREATE TABLE IF NOT EXISTS units (\"table\" TEXT, \"column\" TEXT, "
                              "unit TEXT, meaning TEXT, PRIMARY KEY (\"table\", \"column\"))")
            self.conn.executemany("INSERT OR IGNORE INTO units VALUES (?, ?, ?, ?)",
                                  self.UNITS)
            for table, schema in ((self.TABLE, self.SCHEMA), ("runs", RUN_COLUMNS)):
                have = table_columns(self.conn, table)
                for name, kind in schema:
                    if name not in have:  # a file from before the column: NULL in old rows
                        self.conn.execute(f'ALTER TABLE {table} ADD COLUMN "{name}" {kind}')
            row = self.conn.execute("SELECT value FROM meta WHERE key = 'spec'").fetchone()
            if row is None:
                self.conn.execute("INSERT INTO meta VALUES ('spec', ?)", (spec_digest,))
                extra = {"spec_text": spec_text, "version": version}
                self.conn.executemany("INSERT INTO meta VALUES (?, ?)",
                                      [(k, v) for k, v in extra.items() if v is not None])
        if row is not None and row[0] != spec_digest:
            self.conn.close()
            raise SpecError(self.FOREIGN, file=str(path))

    def done(self):
        """Key tuples of the cases already recorded."""
        return {tuple(r) for r in self.conn.execute(
            f"SELECT {quoted(self.KEYS)} FROM {self.TABLE}")}

    def add(self, rows):
        """Insert result rows (dicts with every column) in one transaction."""
        if rows:
            names = [n for n, _ in self.SCHEMA]
            with self.conn:
                self.conn.executemany(f"INSERT OR IGNORE INTO {self.TABLE} ({quoted(names)}) "
                                      f"VALUES ({', '.join('?' * len(names))})",
                                      [tuple(r[c] for c in names) for r in rows])

    def add_run(self, run):
        """Record one ``sweep run`` (a dict with every ``RUN_COLUMNS`` name)."""
        with self.conn:
            names = [n for n, _ in RUN_COLUMNS]
            self.conn.execute(f"INSERT INTO runs ({quoted(names)}) "
                              f"VALUES ({', '.join('?' * len(names))})",
                              tuple(run[n] for n in names))

    def close(self):
        self.conn.close()


def quoted(names):
    """SQL list of column names, each quoted (a column may be named ``index``)."""
    return ", ".join(f'"{n}"' for n in names)


def table_columns(conn, table):
    """The column names of ``table`` in the open database ``conn`` (empty when missing)."""
    return {r[1] for r in conn.execute(f"PRAGMA table_info({table})")}


def read_rows(path):
    """Every row of a results file as dicts, in key order (a column the file lacks: None);
    raise SpecError when unreadable."""
    return read_table(path, "cases", COLUMNS, quoted(KEY_COLUMNS))


def read_table(path, table, columns, order, what="sweep"):
    """The rows of ``table`` as dicts of ``columns`` (None for a column the file lacks),
    ordered by the SQL ``order``; SpecError when the file has no such table."""
    have = read_query(path, f"PRAGMA table_info({table})", ("cid", "name"), what)
    names = {r["name"] for r in have}
    if not names:
        raise SpecError(f"not a {what} results file (no such table: {table})", file=str(path))
    cols = ", ".join(f'"{c}"' if c in names else f'NULL AS "{c}"' for c in columns)
    return read_query(path, f"SELECT {cols} FROM {table} ORDER BY {order}", columns, what)


def read_runs(path, what="sweep"):
    """The file's ``sweep run`` records as dicts, oldest first (none in a file made before
    runs were recorded)."""
    names = tuple(n for n, _ in RUN_COLUMNS)
    try:
        return read_table(path, "runs", names, "rowid", what)
    except SpecError as e:
        if "no such table: runs" in str(e):
            return []
        raise


def read_query(path, query, names, what="sweep"):
    """The rows of ``query`` as dicts of ``names``; SpecError when the file is missing or not
    a ``what`` results file."""
    path = Path(path)
    if not path.is_file():
        raise SpecError("no such results file", file=str(path))
    try:
        conn = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
        try:
            return [dict(zip(names, r)) for r in conn.execute(query)]
        finally:
            conn.close()
    except sqlite3.DatabaseError as e:
        raise SpecError(f"not a {what} results file ({e})", file=str(path)) from None


def read_meta(path):
    """The file's ``meta`` table as a dict (``spec``: the digest, ``spec_text``, ``version``)."""
    return {r["key"]: r["value"] for r in read_query(path, "SELECT key, value FROM meta",
                                                ("key", "value"))}
