"""A sweep resumed from a partial results file runs exactly the cases missing from it: the
rows already there stay as they were, and the second ``runs`` row counts only the new ones."""

import sqlite3

import pytest

from cnnpath.flows.sweep_db import read_rows, read_runs
from cnnpath.flows.sweep_run import OVERHEADS, run_sweep
from cnnpath.flows.sweep_spec import KEY_COLUMNS, read_spec
from cnnpath.netlist.maps import load_map

pytest.importorskip("distributed")
TIMES = ("wall_time", *OVERHEADS)  # the columns that differ from run to run

MAP = """\
.....#...
.##..#...
.#...#.#.
.#.###.#.
...#.....
"""
SPEC = """\
seed = 3
samples = 2
mode = "one-wave"

[[maps]]
path = "m.txt"
pairs = [[4, 0, 0, 0], [0, 8, 4, 8]]

[grid]
ib = [21e-6]
sigma_j = [0, 0.03]
"""
CASES = 2 * 2 * 2


def _key(row):
    return tuple(row[k] for k in KEY_COLUMNS)


@pytest.mark.parametrize("batch", [1, 4])
def test_a_resumed_sweep_runs_only_the_missing_cases(tmp_path, batch):
    """With batches too: a group with a missing case is solved whole again, beside the same
    chips, and only the missing rows are added."""
    (tmp_path / "m.txt").write_text(MAP)
    (tmp_path / "spec.toml").write_text(f"batch = {batch}\n" + SPEC)
    spec = read_spec(tmp_path / "spec.toml", load_map)
    db = tmp_path / "r.sqlite"
    assert run_sweep(spec, db, load_map, workers=1, say=lambda s: None) == (CASES, CASES)
    full = {_key(r): r for r in read_rows(db)}
    assert len(full) == CASES
    # a partial file: three of the cases removed
    gone = sorted(full)[1:4]
    with sqlite3.connect(db) as c:
        for key in gone:
            c.execute(f"DELETE FROM cases WHERE {' AND '.join(k + ' = ?' for k in KEY_COLUMNS)}",
                      key)
    c.close()
    kept = {k: r for k, r in full.items() if k not in gone}
    assert run_sweep(spec, db, load_map, workers=1, say=lambda s: None) == (len(gone), CASES)
    after = {_key(r): r for r in read_rows(db)}
    assert sorted(after) == sorted(full)
    for k, r in kept.items():  # untouched, wall time included
        assert after[k] == r
    for k in gone:  # run again: the same results (only the wall time may differ)
        assert {c: v for c, v in after[k].items() if c not in TIMES} == \
            {c: v for c, v in full[k].items() if c not in TIMES}
    first, second = read_runs(db)
    assert (first["cases"], first["interrupted"]) == (CASES, 0)
    assert (second["cases"], second["interrupted"]) == (len(gone), 0)
    assert second["busy_time"] == pytest.approx(sum(after[k]["wall_time"] for k in gone))
