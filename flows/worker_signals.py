"""Ctrl-C and a local Dask cluster: the parent alone handles SIGINT.

A terminal's Ctrl-C sends SIGINT to the whole foreground process group, the worker processes
of a local cluster included. A worker that took it would die and its nanny would start it
again. Instead each local worker ignores it, set by its Dask preload (``dask_setup``, which
``sweep_run.run_tasks`` names). The parent holds a SIGINT back while the cluster starts
(``held_sigint``), so that it comes once the cluster exists and can be closed; the parent
then keeps the rows already recorded, closes the cluster (which ends the workers) and exits
130. A worker still starting when the signal comes, before its preload ran, may die of it;
the cluster is closed all the same.
"""

import contextlib
import signal
import threading

PRELOAD = __name__  # the module a local worker loads (``dask_setup`` below)


def dask_setup(worker=None):
    """Ignore SIGINT in this worker process (signals are set from its main thread only)."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


@contextlib.contextmanager
def held_sigint():
    """For the duration, a SIGINT is only noted; on leaving the previous handler comes back
    and a noted one is raised as KeyboardInterrupt."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    noted = []
    handler = signal.signal(signal.SIGINT, lambda sig, frame: noted.append(sig))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, handler)
    if noted:
        raise KeyboardInterrupt
