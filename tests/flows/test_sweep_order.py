"""A sweep's jobs go to the workers dearest first (``sweep_run.case_cost``), so the last to
finish are the cheap ones; the order changes which chips run when, never beside which."""

import time

import pytest

from cnnpath.flows.sweep_run import case_cost, case_groups, case_tasks, run_tasks
from cnnpath.flows.sweep_spec import read_spec
from cnnpath.netlist.couplings import bfs_distances
from cnnpath.netlist.maps import load_map
from literal_maps import ROOMLET

SPEC = """\
seed = 5
samples = 3
mode = "one-wave"
batch = 2

[[maps]]
path = "roomlet.txt"
pairs = [[1, 0, 0, 0], [8, 0, 0, 0], [4, 8, 0, 0]]

[grid]
ib = [21e-6, 22e-6]
"""


@pytest.fixture
def spec(tmp_path):
    (tmp_path / "roomlet.txt").write_text(ROOMLET)
    (tmp_path / "s.toml").write_text(SPEC)
    return read_spec(tmp_path / "s.toml", load_map)


def _maps(spec):
    return {m.name: load_map(m.path) for m in spec.maps}


def test_a_case_costs_its_cells_times_its_wave_steps(spec):
    m = _maps(spec)["roomlet.txt"]
    d = bfs_distances(m.free, (0, 0))
    for c in spec.cases():
        steps = d[c["start_row"], c["start_col"]] + 1
        assert case_cost(c, m) == m.free.size * steps
        assert case_cost(dict(c, mode="hardware"), m) == m.free.size * steps * steps
    assert len({case_cost(c, m) for c in spec.cases()}) == 3  # the pairs' three distances


@pytest.mark.parametrize("batch", [1, 2])
def test_jobs_come_dearest_first_and_hold_every_wanted_case_once_beside_the_same_chips(
        spec, batch):
    maps = _maps(spec)
    cases = spec.cases()
    task, jobs = case_tasks(cases, maps, spec.mode, batch)
    groups = [job[0] if batch > 1 else [job[0]] for job in jobs]
    cost = [sum(case_cost(c, maps[c["map"]]) for c in g) for g in groups]
    assert cost == sorted(cost, reverse=True) and cost[0] > cost[-1]
    spec_order = case_groups(cases, spec.mode, batch) if batch > 1 else [[c] for c in cases]
    assert sorted(map(repr, groups)) == sorted(map(repr, spec_order))  # the same groups
    # equal costs keep the spec's order (a stable sort)
    for value in set(cost):
        tied = [g for g, v in zip(groups, cost) if v == value]
        assert tied == [g for g in spec_order if g in tied]


class _Rows:
    """The results file's two calls, kept in memory."""

    def __init__(self):
        self.rows, self.runs = [], []

    def add(self, rows):
        self.rows.extend(rows)

    def add_run(self, run):
        self.runs.append(run)


def _started(name):
    time.sleep(0.05)
    return {"name": name, "started": time.perf_counter(), "wall_time": 0.05}


def test_the_workers_take_the_jobs_in_the_order_given():
    """One worker thread: the jobs start in the order of the list, not as Dask likes."""
    pytest.importorskip("distributed")
    from distributed import Client, LocalCluster

    names = [f"job{i}" for i in range(12)]
    db = _Rows()
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        assert run_tasks(_started, [(n,) for n in names], db, client=client) == len(names)
    assert [r["name"] for r in sorted(db.rows, key=lambda r: r["started"])] == names


def _worker_settings(_):
    import dask

    from cnnpath.flows.sweep_run import QUIET_CLUSTER

    return {"settings": {k: dask.config.get(k) for k in QUIET_CLUSTER}, "wall_time": 0.0}


def test_the_own_cluster_s_workers_run_without_the_profiler_and_with_slow_monitors():
    """The settings reach the worker processes (each is started with the parent's config)."""
    pytest.importorskip("distributed")
    from cnnpath.flows.sweep_run import QUIET_CLUSTER

    db = _Rows()
    assert run_tasks(_worker_settings, [(0,)], db, workers=1, say=lambda s: None) == 1
    assert db.rows[0]["settings"] == QUIET_CLUSTER
    assert QUIET_CLUSTER["distributed.worker.profile.enabled"] is False
