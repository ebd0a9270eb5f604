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
from cnnpath.netlist.couplings import bfs_distances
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
    row = _row(case, mode, t_import)
    try:
        res = solve([mapdata], (case["start_row"], case["start_col"]),
                    [(case["target_row"], case["target_col"])], mode=mode, ib=case["ib"],
                    timing=Timing(scan_period=case["scan_period"]), mismatch=_mismatch(case))
        _record(row, res)
    except CnnpathError as e:
        row["error"] = str(e)
    except Exception as e:  # noqa: BLE001 - one failing case must not stop the sweep
        row["error"] = f"{type(e).__name__}: {e}"
    row["jit_time"] = jit.LOAD_TIME[0] - jit0
    row["wall_time"] = time.perf_counter() - t0
    return row


def run_cases(cases, mapdata, mode=None, keep=None):
    """The result rows of several cases on one map (as ``run_case`` gives them, in order;
    ``keep``: the positions of those returned, None: all): the one-wave ones advanced
    together as one system (``batch.solve_batch``), the others one at a time. Each row's
    times are its share of the batch; a batch that raises anything but a chip's own error
    is run again one case at a time."""
    rows = _case_rows(cases, mapdata, mode)
    return rows if keep is None else [rows[i] for i in keep]


def _case_rows(cases, mapdata, mode):
    t0 = time.perf_counter()
    from cnnpath.mna import jit

    from .batch import solve_batch
    from .controller import Timing

    t_import, jit0 = time.perf_counter() - t0, jit.LOAD_TIME[0]
    together = [c for c in cases if c.get("mode", mode) == "one-wave"]
    if len(together) < 2:
        return [run_case(c, mapdata, mode) for c in cases]
    problems = [dict(mapdata=mapdata, starts=[(c["start_row"], c["start_col"])],
                     target=(c["target_row"], c["target_col"]), ib=c["ib"],
                     timing=Timing(scan_period=c["scan_period"]), mismatch=_mismatch(c))
                for c in together]
    try:
        results = solve_batch(problems)
    except Exception:  # noqa: BLE001 - the cases alone say which of them fails, and how
        return [run_case(c, mapdata, mode) for c in cases]
    n = len(together)
    t_jit = (jit.LOAD_TIME[0] - jit0) / n
    rows = {}
    for c, res in zip(together, results):
        row = _row(c, "one-wave", t_import / n)
        if isinstance(res, CnnpathError):
            row["error"] = str(res)
        else:
            _record(row, res[0])
            row["wall_time"] = res[0].wall_time + t_import / n
        row["jit_time"] = t_jit
        row.setdefault("wall_time", (time.perf_counter() - t0) / n)
        rows[id(c)] = row
    return [rows[id(c)] if id(c) in rows else run_case(c, mapdata, mode) for c in cases]


def _row(case, mode, t_import):
    """A case's row before its solve (an error row until ``_record`` fills it)."""
    return dict(case, mode=mode, reached=0, steps=None, bfs_optimum=None, excess=None,
                chip_time=None, error=None, version=__version__, outcome="error",
                import_time=t_import, compile_time=None, build_time=None, jit_time=None)


def _mismatch(case):
    return Mismatch(sigma_j=case["sigma_j"], sigma_v=case["sigma_v"], sigma_g=case["sigma_g"],
                    sigma_ib=case["sigma_ib"], seed=case["seed"])


def _record(row, res):
    """Fill ``row`` from the solve's result."""
    row.update(reached=int(res.reached), steps=res.steps, bfs_optimum=res.bfs_optimum,
               chip_time=float(res.hardware_time["total"]), error=res.reason,
               outcome=res.outcome, compile_time=res.engine.get("compile_time"),
               build_time=res.engine.get("build_time"))
    if res.reached and res.bfs_optimum is not None and res.bfs_optimum >= 0:
        row["excess"] = res.steps - res.bfs_optimum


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
        keys = {tuple(c[k] for k in KEY_COLUMNS) for c in todo}
        task, jobs = case_tasks(spec.cases(), maps, spec.mode, spec.batch,
                                lambda c: tuple(c[k] for k in KEY_COLUMNS) in keys)
        ran = run_tasks(task, jobs, db, workers, scheduler, client, progress, say,
                        cases=len(todo))
        return ran, len(spec.cases())
    finally:
        db.close()


# what the chips of one batch share: the map, the mode, the pair and what sets the waves'
# pace (chips whose waves last alike; one far slower runs apart, ``batch.DEFER``)
BATCH_KEYS = ("map", "mode", "start_row", "start_col", "target_row", "target_col", "ib",
              "scan_period")


def case_groups(cases, mode, size):
    """``cases`` cut into groups of up to ``size`` consecutive cases that agree on
    ``BATCH_KEYS`` (a spec's order keeps a pair and a grid point's chips together)."""
    groups, key = [], None
    for c in cases:
        k = tuple(c.get(n, mode) if n == "mode" else c[n] for n in BATCH_KEYS)
        if not groups or k != key or len(groups[-1]) == size:
            groups.append([])
        groups[-1].append(c)
        key = k
    return groups


def case_tasks(cases, maps, mode, batch=1, wanted=None):
    """(task, jobs) for ``run_tasks`` of the ``cases`` for which ``wanted(case)`` is true
    (None: all; ``maps``: name -> MapData): with ``batch`` 1 one ``run_case`` per case, else
    ``run_cases`` of each group of ``case_groups(cases, mode, batch)``. A group is run whole
    when any of its cases is wanted, and returns the wanted ones' rows: each chip is always
    solved beside the same others (a resumed sweep gives the same numbers). The jobs come
    dearest first (``case_cost``; ties in spec order): the last to finish are the cheap ones,
    and the workers end close together."""
    wanted = wanted or (lambda c: True)
    if batch <= 1:
        jobs = [((c, maps[c["map"]], mode), [c]) for c in cases if wanted(c)]
        task = run_case
    else:
        jobs, task = [], run_cases
        for g in case_groups(cases, mode, batch):
            keep = tuple(i for i, c in enumerate(g) if wanted(c))
            if keep:
                jobs.append(((g, maps[g[0]["map"]], mode, None if len(keep) == len(g) else keep),
                             g))
    jobs.sort(key=lambda job: -sum(case_cost(c, maps[c["map"]], mode) for c in job[1]))
    return task, [args for args, _ in jobs]


def case_cost(case, mapdata, mode=None):
    """A case's expected cost, in cell-steps: the array's cells times the waves' travel,
    (BFS distance + 1) steps for one wave, that squared in hardware mode (a wave per step)."""
    d = int(bfs_distances(mapdata.free, (case["target_row"], case["target_col"]))[
        case["start_row"], case["start_col"]])
    steps = max(d, 0) + 1
    return mapdata.free.size * steps * (steps if case.get("mode", mode) == "hardware" else 1)


def run_tasks(task, jobs, db, workers=None, scheduler=None, client=None, progress=None,
              say=print, cases=None):
    """Run ``task(*args)`` for every ``args`` of ``jobs`` as Dask tasks, add each batch of
    result rows (dicts with a ``wall_time``; a task may return a list of them) to ``db`` as
    it completes and record the run in its ``runs`` table; return the number of rows added.

    On ``client`` (a Dask Client, left open), else on the ``scheduler`` address (which the
    caller has passed through ``check_scheduler``), else on a local cluster of ``workers``
    processes (its profiler off and its monitors slowed, ``QUIET_CLUSTER``).
    ``progress(done, total)`` after each batch (``cases``: the rows expected in all, by
    default one per job); ``say(text)`` prints the dashboard address."""
    try:
        import dask
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise CnnpathError("cnnpath sweep and bench run on Dask distributed: pip install "
                           "'cnnpath[sweep]'") from None
    cluster = None
    own = client is None
    started, t0 = datetime.datetime.now(datetime.timezone.utc), time.perf_counter()
    finished, busy, nworkers, complete, startup = 0, 0.0, 0, False, None
    total = len(jobs) if cases is None else cases
    try:
        if own and scheduler:  # its address was checked before the results file was made
            try:
                client = Client(scheduler, timeout=f"{CONNECT_TIMEOUT}s")
            except (OSError, TimeoutError) as e:
                raise CnnpathError(f"cannot reach the Dask scheduler {scheduler} ({e})") from None
        elif own:
            # a Ctrl-C meanwhile comes once there is a cluster to close
            with held_sigint(), dask.config.set(QUIET_CLUSTER):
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
        # run in the order given (the first job first; Dask's higher priority runs first)
        futures = [client.submit(task, *args, pure=False, priority=len(jobs) - i)
                   for i, args in enumerate(jobs)]
        for batch in as_completed(futures).batches():
            rows = []
            for f in batch:
                got = f.result()
                rows.extend(got if isinstance(got, list) else [got])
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


# the local cluster's own bookkeeping, done less often: at Dask's defaults (each worker's
# profiler sampling every 10 ms, event-loop ticks every 20 ms, the system and memory monitors
# every 0.5 and 0.1 s) an idle cluster of 2 workers used 15 % of a core, with these 2 %
QUIET_CLUSTER = {"distributed.worker.profile.enabled": False,
                 "distributed.admin.tick.interval": "1s",
                 "distributed.admin.system-monitor.interval": "5s",
                 "distributed.worker.memory.monitor-interval": "1s"}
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
