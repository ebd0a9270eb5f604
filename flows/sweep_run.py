"""Run a sweep's cases as independent Dask tasks and record each result as it completes.

``run_case`` is the task (one path solve of one Monte-Carlo chip); ``run_sweep`` submits the
cases not yet in the results database through ``run_tasks`` (which ``cnnpath bench`` uses
too) to a Dask ``LocalCluster`` on this machine (scheduler, workers and dashboard bound to
127.0.0.1) or to an existing scheduler, and writes the rows in batches. A case that raises
is recorded with its error; a worker that dies has its case run again by Dask. An interrupt
(Ctrl-C: SIGINT to the whole process group) keeps every row written: the local workers ignore
it (``worker_signals``), the parent records the run as interrupted, closes the cluster and
lets the ``KeyboardInterrupt`` through (``cnnpath`` exits 130); a rerun resumes.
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
from .worker_signals import PRELOAD, held_sigint


def run_case(case, mapdata, mode=None):
    """One case's result row (the case's columns plus the results; ``outcome`` the solve's,
    "error" when it raised; ``OVERHEADS``: wall time spent importing the solve, compiling the
    chip, building its system and loading the compiled kernels)."""
    t0 = time.perf_counter()
    from cnnpath.mna import jit

    from .controller import Timing
    from .solve import solve

    t_import, jit0 = time.perf_counter() - t0, jit.LOAD_TIME[0]
    mode = case.get("mode", mode)
    row = dict(case, mode=mode, reached=0, steps=None, bfs_optimum=None, excess=None,
               chip_time=None, error=None, version=__version__, outcome="error",
               import_time=t_import, compile_time=None, build_time=None, jit_time=None)
    try:
        mismatch = Mismatch(sigma_j=case["sigma_j"], sigma_v=case["sigma_v"],
                            sigma_g=case["sigma_g"], sigma_ib=case["sigma_ib"], seed=case["seed"])
        res = solve([mapdata], (case["start_row"], case["start_col"]),
                    [(case["target_row"], case["target_col"])], mode=mode, ib=case["ib"],
                    timing=Timing(scan_period=case["scan_period"]), mismatch=mismatch)
        row.update(reached=int(res.reached), steps=res.steps, bfs_optimum=res.bfs_optimum,
                   chip_time=float(res.hardware_time["total"]), error=res.reason,
                   outcome=res.outcome, compile_time=res.engine.get("compile_time"),
                   build_time=res.engine.get("build_time"))
        if res.reached and res.bfs_optimum is not None and res.bfs_optimum >= 0:
            row["excess"] = res.steps - res.bfs_optimum
    except CnnpathError as e:
        row["error"] = str(e)
    except Exception as e:  # noqa: BLE001 - one failing case must not stop the sweep
        row["error"] = f"{type(e).__name__}: {e}"
    row["jit_time"] = jit.LOAD_TIME[0] - jit0
    row["wall_time"] = time.perf_counter() - t0
    return row


OVERHEADS = ("import_time", "compile_time", "build_time", "jit_time")


def pending(spec, db):
    """The spec's cases not yet recorded in ``db``, in spec order."""
    done = db.done()
    return [c for c in spec.cases() if tuple(c[k] for k in KEY_COLUMNS) not in done]


def run_sweep(spec, db_path, load_map, workers=None, scheduler=None, client=None,
              progress=None, say=print):
    """Run every pending case of ``spec`` into the results file; return (run, total) counts.

    Where and how: ``run_tasks``. A bad ``scheduler`` is refused before the file is made."""
    if client is None and scheduler:
        check_scheduler(scheduler)
    db = ResultsDB(db_path, spec.digest, spec.text, __version__)
    try:
        todo = pending(spec, db)
        if not todo:
            return 0, len(spec.cases())
        # each task carries its map (kilobytes): a task re-run after its worker died needs
        # nothing that died with it
        maps = {m.name: load_map(m.path) for m in spec.maps}
        ran = run_tasks(run_case, [(c, maps[c["map"]], spec.mode) for c in todo], db,
                        workers, scheduler, client, progress, say)
        return ran, len(spec.cases())
    finally:
        db.close()


def run_tasks(task, jobs, db, workers=None, scheduler=None, client=None, progress=None,
              say=print):
    """Run ``task(*args)`` for every ``args`` of ``jobs`` as Dask tasks, add each batch of
    result rows (dicts with a ``wall_time``) to ``db`` as it completes and record the run in
    its ``runs`` table; return the number of rows added.

    On ``client`` (a Dask Client, left open), else on the ``scheduler`` address (which the
    caller has passed through ``check_scheduler``), else on a local cluster of ``workers``
    processes. ``progress(done, total)`` after each batch; ``say(text)`` prints the dashboard
    address."""
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise CnnpathError("cnnpath sweep and bench run on Dask distributed: pip install "
                           "'cnnpath[sweep]'") from None
    cluster = None
    own = client is None
    started, t0 = datetime.datetime.now(datetime.timezone.utc), time.perf_counter()
    finished, busy, nworkers, complete, startup = 0, 0.0, 0, False, None
    total = len(jobs)
    try:
        if own and scheduler:  # its address was checked before the results file was made
            try:
                client = Client(scheduler, timeout=f"{CONNECT_TIMEOUT}s")
            except (OSError, TimeoutError) as e:
                raise CnnpathError(f"cannot reach the Dask scheduler {scheduler} ({e})") from None
        elif own:
            with held_sigint():  # a Ctrl-C meanwhile comes once there is a cluster to close
                cluster = LocalCluster(n_workers=local_workers(workers), threads_per_worker=1,
                                       processes=True, host="127.0.0.1",
                                       dashboard_address="127.0.0.1:8787",
                                       silence_logs=logging.ERROR, preload=[PRELOAD])
            client = Client(cluster)
        nworkers = len(client.scheduler_info().get("workers", {}))
        startup = time.perf_counter() - t0  # scheduler and worker processes up
        link = _dashboard(client)
        if link:
            say(f"Dask dashboard: {link}")
        futures = [client.submit(task, *args, pure=False) for args in jobs]
        for batch in as_completed(futures).batches():
            rows = [f.result() for f in batch]
            db.add(rows)
            finished += len(rows)
            busy += sum(r["wall_time"] for r in rows)
            if progress is not None:
                progress(finished, total)
        complete = True
        return finished
    finally:
        if finished:
            db.add_run(dict(started=started.isoformat(timespec="seconds"),
                            wall_time=time.perf_counter() - t0, workers=nworkers,
                            cases=finished, busy_time=busy, interrupted=int(not complete),
                            version=__version__, startup_time=startup))
        if own and client is not None:
            close(client)
        if cluster is not None:
            close(cluster)


def close(what):
    """Close a Dask client or cluster, waiting at most ``CLOSE_TIMEOUT``; one that does not
    close in time is left to the interpreter's exit (its worker processes are daemons)."""
    try:
        what.close(timeout=CLOSE_TIMEOUT)
    except TimeoutError:
        pass


CONNECT_TIMEOUT = 10  # s: Dask's own wait for a scheduler that answers the TCP connect
CLOSE_TIMEOUT = 10  # s: the longest wait for the client and the local cluster to close
SCHEMES = ("tcp", "tls", "inproc", "ucx", "ws", "wss")


def check_scheduler(address):
    """Raise CnnpathError in one line when ``address`` is malformed or, for a TCP-based
    scheme, when nothing listens there (a refused connect fails at once, not after Dask's
    timeout)."""
    import socket

    from distributed.comm.addressing import parse_address, parse_host_port

    try:
        scheme, loc = parse_address(address)
        if scheme not in SCHEMES:
            raise ValueError(f"unknown scheme {scheme!r}")
        if scheme in ("tcp", "tls", "ws", "wss"):
            host, port = parse_host_port(loc)
    except ValueError as e:
        raise CnnpathError(f"--scheduler {address!r} is not a scheduler address ({e}; "
                           "expected tcp://HOST:PORT)") from None
    if scheme not in ("tcp", "tls", "ws", "wss"):
        return
    try:
        socket.create_connection((host, port), timeout=CONNECT_TIMEOUT).close()
    except OSError as e:
        reason = e.strerror or str(e) or type(e).__name__
        raise CnnpathError(f"cannot reach the Dask scheduler {address}: {reason}") from None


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
