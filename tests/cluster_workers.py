"""The Dask worker processes of the cluster tests, forked from one forkserver per test
process that has imported Dask and the modules the tasks run (the sweep's and the
multi-start identification's) once, instead of one fresh interpreter per worker that
imports them again (``spawn``, Dask's default). Each worker is still a process of its own
that gets its tasks and robots pickled, as with ``spawn``; the forkserver forks it before
any task has run, so no state of the test process reaches it."""

from __future__ import annotations

import contextlib
import multiprocessing

#: The modules the forkserver imports before it forks a worker.
PRELOAD = ["distributed", "ccrobot.bench.sweep", "ccrobot.identify.multistart"]


@contextlib.contextmanager
def forked_workers():
    """Dask's workers started by the forkserver while in the block (its preload set once,
    before the forkserver starts: later calls find it running)."""
    import dask
    from distributed import utils

    with dask.config.set({"distributed.worker.multiprocessing-method": "forkserver"}):
        utils.get_mp_context()  # Dask's own preload first, then ours replaces it
        multiprocessing.get_context("forkserver").set_forkserver_preload(PRELOAD)
        yield
