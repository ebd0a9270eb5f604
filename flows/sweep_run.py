"""Run a sweep's cases as independent Dask tasks and record each result as it completes.

``run_case`` is the task (one path solve of one Monte-Carlo chip); ``run_sweep`` submits the
cases not yet in the results database to a Dask ``LocalCluster`` on this machine (scheduler,
workers and dashboard bound to 127.0.0.1) or to an existing scheduler, and writes the rows in
batches. A case that raises is recorded with its error; a worker that dies has its case run
again by Dask; an interrupt keeps every row written.
"""

import datetime
import logging
import os
import time

from cnnpath.version import __version__
from cnnpath.netlist.errors import CnnpathError
from cnnpath.netlist.mismatch import Mismatch

from .sweep_db import ResultsDB
from .sweep_spec import KEY_COLUMNS


def run_case(case, mapdata, mode):
    """One case's result row (the case's columns plus the results)."""
    from .controller import Timing
    from .solve import solve

    t0 = time.perf_counter()
    row = dict(case, mode=mode, reached=0, steps=None, bfs_optimum=None, excess=None,
               chip_time=None, error=None, version=__version__)
    try:
        mismatch = Mismatch(sigma_j=case["sigma_j"], sigma_v=case["sigma_v"],
                            sigma_g=case["sigma_g"], sigma_ib=case["sigma_ib"], seed=case["seed"])
        res = solve([mapdata], (case["start_row"], case["start_col"]),
                    [(case["target_row"], case["target_col"])], mode=mode, ib=case["ib"],
                    timing=Timing(scan_period=case["scan_period"]), mismatch=mismatch)
        row.update(reached=int(res.reached), steps=res.steps, bfs_optimum=res.bfs_optimum,
                   chip_time=float(res.hardware_time["total"]), error=res.reason)
        if res.reached and res.bfs_optimum is not None and res.bfs_optimum >= 0:
            row["excess"] = res.steps - res.bfs_optimum
    except CnnpathError as e:
        row["error"] = str(e)
    except Exception as e:  # noqa: BLE001 - one failing case must not stop the sweep
        row["error"] = f"{type(e).__name__}: {e}"
    row["wall_time"] = time.perf_counter() - t0
    return row


def pending(spec, db):
    """The spec's cases not yet recorded in ``db``, in spec order."""
    done = db.done()
    return [c for c in spec.cases() if tuple(c[k] for k in KEY_COLUMNS) not in done]


def run_sweep(spec, db_path, load_map, workers=None, scheduler=None, client=None,
              progress=None, say=print):
    """Run every pending case of ``spec`` into the results file; return (run, total) counts.

    On ``client`` (a Dask Client, left open), else on the ``scheduler`` address, else on a
    local cluster of ``workers`` processes. ``progress(done, total)`` after each batch;
    ``say(text)`` prints the dashboard address."""
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise CnnpathError("cnnpath sweep runs on Dask distributed: pip install "
                           "'cnnpath[sweep]'") from None
    db = ResultsDB(db_path, spec.digest)
    cluster = None
    own = client is None
    started, t0 = datetime.datetime.now(datetime.timezone.utc), time.perf_counter()
    finished, busy, nworkers, complete = 0, 0.0, 0, False
    try:
        todo = pending(spec, db)
        total = len(todo)
        if not todo:
            return 0, len(spec.cases())
        if own and scheduler:
            client = Client(scheduler, timeout="30s")
        elif own:
            cluster = LocalCluster(n_workers=local_workers(workers), threads_per_worker=1,
                                   processes=True, host="127.0.0.1",
                                   dashboard_address="127.0.0.1:8787",
                                   silence_logs=logging.ERROR)
            client = Client(cluster)
        nworkers = len(client.scheduler_info().get("workers", {}))
        link = _dashboard(client)
        if link:
            say(f"Dask dashboard: {link}")
        # each task carries its map (kilobytes): a task re-run after its worker died needs
        # nothing that died with it
        maps = {m.name: load_map(m.path) for m in spec.maps}
        futures = [client.submit(run_case, c, maps[c["map"]], spec.mode, pure=False)
                   for c in todo]
        for batch in as_completed(futures).batches():
            rows = [f.result() for f in batch]
            db.add(rows)
            finished += len(rows)
            busy += sum(r["wall_time"] for r in rows)
            if progress is not None:
                progress(finished, total)
        complete = True
        return finished, len(spec.cases())
    finally:
        if finished:
            db.add_run(dict(started=started.isoformat(timespec="seconds"),
                            wall_time=time.perf_counter() - t0, workers=nworkers,
                            cases=finished, busy_time=busy, interrupted=int(not complete),
                            version=__version__))
        if own and client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
        db.close()


def local_workers(workers=None):
    """Worker processes of a local cluster: ``workers``, by default one per core."""
    return workers or os.cpu_count() or 1


def _dashboard(client):
    """The dashboard's address when the scheduler serves one, else None."""
    try:
        if "dashboard" in client.scheduler_info().get("services", {}):
            return client.dashboard_link
    except Exception:  # noqa: BLE001 - an external scheduler may not say
        return None
    return None
